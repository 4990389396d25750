#include "osmesa_context.h"

#include <dlfcn.h>

// Only for the types and constants; nothing is linked (calls go through dlsym'd pointers).
#include <GL/osmesa.h>

#include <mutex>
#include <stdexcept>

namespace thinkhead::osmesa {
namespace {

struct Library {
  void* handle = nullptr;
  std::string name, error;
  decltype(&OSMesaCreateContextAttribs) create_attribs = nullptr;
  decltype(&OSMesaDestroyContext) destroy = nullptr;
  decltype(&OSMesaMakeCurrent) make_current = nullptr;
  decltype(&OSMesaGetCurrentContext) current = nullptr;
  decltype(&OSMesaGetProcAddress) proc = nullptr;
};

Library& lib() {
  static Library L;
  static std::once_flag once;
  std::call_once(once, [] {
    for (const char* name : {"libOSMesa.so.8", "libOSMesa.so", "libOSMesa.so.6"}) {
      L.handle = dlopen(name, RTLD_NOW | RTLD_LOCAL);
      if (L.handle) {
        L.name = name;
        break;
      }
      const char* e = dlerror();
      if (L.error.empty() && e) L.error = e;
    }
    if (!L.handle) return;
    L.error.clear();
    auto sym = [&](const char* s) {
      void* p = dlsym(L.handle, s);
      if (!p && L.error.empty()) L.error = std::string(L.name) + " has no " + s;
      return p;
    };
    L.create_attribs = reinterpret_cast<decltype(L.create_attribs)>(sym("OSMesaCreateContextAttribs"));
    L.destroy = reinterpret_cast<decltype(L.destroy)>(sym("OSMesaDestroyContext"));
    L.make_current = reinterpret_cast<decltype(L.make_current)>(sym("OSMesaMakeCurrent"));
    L.current = reinterpret_cast<decltype(L.current)>(sym("OSMesaGetCurrentContext"));
    L.proc = reinterpret_cast<decltype(L.proc)>(sym("OSMesaGetProcAddress"));
  });
  return L;
}

Library& need() {
  Library& L = lib();
  if (!L.error.empty()) throw std::runtime_error("cannot load libOSMesa: " + L.error);
  return L;
}

}  // namespace

std::string load_error() { return lib().error; }
std::string library_name() { return lib().name; }

Context::Context(int width, int height) : width_(width), height_(height) {
  if (width < 1 || height < 1) throw std::invalid_argument("OSMesa context size must be positive");
  Library& L = need();
  struct Try {
    int profile, major, minor;
    const char* label;
  };
  // llvmpipe gives a 4.5 core profile; 3.3 is all the renderer needs.
  for (const Try& t : {Try{OSMESA_CORE_PROFILE, 3, 3, "core"}, Try{OSMESA_COMPAT_PROFILE, 3, 3, "compat"},
                       Try{OSMESA_COMPAT_PROFILE, 3, 0, "compat"}}) {
    const int attribs[] = {OSMESA_FORMAT,
                           OSMESA_RGBA,
                           OSMESA_DEPTH_BITS,
                           0,
                           OSMESA_STENCIL_BITS,
                           0,
                           OSMESA_PROFILE,
                           t.profile,
                           OSMESA_CONTEXT_MAJOR_VERSION,
                           t.major,
                           OSMESA_CONTEXT_MINOR_VERSION,
                           t.minor,
                           0};
    ctx_ = L.create_attribs(attribs, nullptr);
    if (ctx_) {
      profile_ = t.label;
      break;
    }
  }
  if (!ctx_) throw std::runtime_error("OSMesaCreateContextAttribs refused an OpenGL 3.3 context");
  buffer_.assign(static_cast<std::size_t>(width) * height * 4, 0);
  make_current();
}

Context::~Context() {
  if (ctx_) {
    Library& L = lib();
    if (L.current && L.current() == static_cast<OSMesaContext>(ctx_)) L.make_current(nullptr, nullptr, 0, 0, 0);
    L.destroy(static_cast<OSMesaContext>(ctx_));
  }
}

void Context::make_current() {
  Library& L = need();
  if (!L.make_current(static_cast<OSMesaContext>(ctx_), buffer_.data(), GL_UNSIGNED_BYTE, width_, height_))
    throw std::runtime_error("OSMesaMakeCurrent failed");
}

bool Context::is_current() const { return lib().current && lib().current() == static_cast<OSMesaContext>(ctx_); }

void* Context::proc_address(const char* name) const { return reinterpret_cast<void*>(need().proc(name)); }

}  // namespace thinkhead::osmesa
