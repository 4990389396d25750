// What both renderers (the mask's FaceRenderer and the HeadRenderer) need from GL besides their
// own drawing: linking a shader program and the offscreen framebuffers they draw into.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "gl_table.h"

namespace thinkhead::render {

// The lights both renderers shade with, as GLSL constants (view space: key above left, fill right
// below, ambient): KEY_DIR, FILL_DIR, KEY, FILL, AMBIENT.
extern const char* const kLightsGlsl;

// A program from vertex and fragment sources; throws std::runtime_error with the driver's log.
GLuint link_program(const gl::Table& gl, const std::string& vs, const std::string& fs);

// The offscreen target: an RGBA8 colour + 24-bit depth framebuffer `fbo`; with samples > 1
// (clamped to GL_MAX_SAMPLES) frames are drawn into the multisampled `fbo_ms` and resolved into
// `fbo`, which then has no depth buffer.
struct Framebuffers {
  GLuint fbo_ms = 0, rb_ms_color = 0, rb_ms_depth = 0;
  GLuint fbo = 0, rb_color = 0, rb_depth = 0;
  int samples = 0;
  mutable std::vector<std::uint8_t> rgba;  // read's buffer, kept between frames

  // Throws std::runtime_error when a framebuffer is incomplete. stencil: `fbo`'s depth is
  // GL_DEPTH24_STENCIL8 (read back as GL_UNSIGNED_INT_24_8, which llvmpipe copies row by row).
  void create(const gl::Table& gl, int width, int height, int samples_wanted, bool stencil = false);
  // The resolved image, rows bottom first as GL keeps them, into out (width * height * 3 bytes).
  // Read as RGBA (the framebuffer's own format: llvmpipe copies it row by row instead of
  // converting pixel by pixel) into a reused buffer, then packed to RGB.
  void read(const gl::Table& gl, int width, int height, std::uint8_t* out) const;
  // The resolved image onto the window's back buffer, flipped (the image is stored top row first).
  void present(const gl::Table& gl, int width, int height, int fb_width, int fb_height) const;
  void release(const gl::Table& gl);
};

// An RGB image (rows of width * 3 bytes) as I420: BT.601 limited range (what ffmpeg's rgb24 to
// yuv420p conversion gives by default), the Y plane (width * height bytes), then U and V
// (width/2 * height/2 bytes each), each chroma sample the mean of its 2x2 pixels. width and
// height must be even. Y = 16 + 219 (0.299 R + 0.587 G + 0.114 B) / 255, U and V = 128 + 224
// (B - Y') / (1.772 * 255) and (R - Y') / (1.402 * 255), rounded, in 16-bit fixed point.
void rgb_to_i420(const std::uint8_t* rgb, int width, int height, std::uint8_t* out);

}  // namespace thinkhead::render
