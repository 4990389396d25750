#include "gl_table.h"

#include <cstdio>
#include <stdexcept>

namespace thinkhead::gl {

void Table::load(GetProcAddress get, void* user) {
#define THINKHEAD_GL_LOAD(type, name)                      \
  name = reinterpret_cast<type>(get("gl" #name, user));    \
  if (!name)                                               \
    throw std::runtime_error("OpenGL entry point gl" #name \
                             " is not available in "       \
                             "the current context (needs OpenGL 3.3)");
  THINKHEAD_GL_FUNCTIONS(THINKHEAD_GL_LOAD)
#undef THINKHEAD_GL_LOAD
}

void Table::check(const char* where) const {
  const GLenum err = GetError();
  if (err != GL_NO_ERROR) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "0x%04x", static_cast<unsigned>(err));
    // Drain further errors so the next check starts clean.
    for (int i = 0; i < 16 && GetError() != GL_NO_ERROR; ++i) {
    }
    throw std::runtime_error(std::string(where) + ": OpenGL error " + buf);
  }
}

std::string Table::string(GLenum name) const {
  const auto* s = reinterpret_cast<const char*>(GetString(name));
  return s ? std::string(s) : std::string();
}

}  // namespace thinkhead::gl
