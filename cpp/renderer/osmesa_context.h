// An offscreen OSMesa (software, llvmpipe) OpenGL context, libOSMesa opened at run time.
//
// The library is dlopen()ed on first use, so importing the module never needs it, and a
// machine without it gets a clear error instead of an import failure.
#pragma once

#include <string>
#include <vector>

namespace thinkhead::osmesa {

// Opens libOSMesa (once); returns "" on success, else why it failed (dlerror text).
std::string load_error();

// The library that was opened ("" if none).
std::string library_name();

class Context {
 public:
  // An OpenGL 3.3 core-profile context (compatibility profile if core is refused).
  // Rendering goes to framebuffer objects; the context's own buffer is width x height RGBA.
  Context(int width = 1, int height = 1);
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  void make_current();
  bool is_current() const;
  // Address of a GL function (OSMesaGetProcAddress); nullptr if unknown.
  void* proc_address(const char* name) const;
  const std::string& profile() const { return profile_; }

 private:
  void* ctx_ = nullptr;
  int width_, height_;
  std::vector<unsigned char> buffer_;
  std::string profile_;
};

}  // namespace thinkhead::osmesa
