#include "offscreen.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

namespace thinkhead::render {

const char* const kLightsGlsl = R"(
const vec3 KEY_DIR = normalize(vec3(-0.45, 0.55, 1.0));
const vec3 FILL_DIR = normalize(vec3(0.7, -0.15, 0.8));
const vec3 KEY = vec3(0.78, 0.76, 0.72);
const vec3 FILL = vec3(0.26, 0.28, 0.33);
const vec3 AMBIENT = vec3(0.20, 0.20, 0.22);
)";

namespace {

GLuint compile(const gl::Table& gl, GLenum type, const std::string& src) {
  const GLuint s = gl.CreateShader(type);
  const char* text = src.c_str();
  gl.ShaderSource(s, 1, &text, nullptr);
  gl.CompileShader(s);
  GLint ok = 0;
  gl.GetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048] = {0};
    gl.GetShaderInfoLog(s, sizeof log, nullptr, log);
    gl.DeleteShader(s);
    throw std::runtime_error(std::string("shader compilation failed: ") + log);
  }
  return s;
}

#if defined(__x86_64__) && defined(__GNUC__)
// RGBA to RGB sixteen pixels at a time with SSSE3's byte shuffle (every x86-64 CPU of the last 15
// years; checked at run time): about ten times the 32-bit word loop below. Returns the pixels done.
__attribute__((target("ssse3"))) std::size_t rgba_to_rgb_ssse3(const std::uint8_t* s, std::uint8_t* out,
                                                               std::size_t n) {
  const __m128i pick = _mm_setr_epi8(0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1);
  std::size_t i = 0;
  for (; i + 16 <= n; i += 16, s += 64, out += 48) {
    const __m128i a = _mm_shuffle_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(s)), pick);
    const __m128i b = _mm_shuffle_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(s + 16)), pick);
    const __m128i c = _mm_shuffle_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(s + 32)), pick);
    const __m128i d = _mm_shuffle_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(s + 48)), pick);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out), _mm_or_si128(a, _mm_slli_si128(b, 12)));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + 16), _mm_or_si128(_mm_srli_si128(b, 4), _mm_slli_si128(c, 8)));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + 32), _mm_or_si128(_mm_srli_si128(c, 8), _mm_slli_si128(d, 4)));
  }
  return i;
}
#endif

}  // namespace

GLuint link_program(const gl::Table& gl, const std::string& vs, const std::string& fs) {
  const GLuint v = compile(gl, GL_VERTEX_SHADER, vs), f = compile(gl, GL_FRAGMENT_SHADER, fs);
  const GLuint p = gl.CreateProgram();
  gl.AttachShader(p, v);
  gl.AttachShader(p, f);
  gl.LinkProgram(p);
  gl.DeleteShader(v);
  gl.DeleteShader(f);
  GLint ok = 0;
  gl.GetProgramiv(p, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[2048] = {0};
    gl.GetProgramInfoLog(p, sizeof log, nullptr, log);
    gl.DeleteProgram(p);
    throw std::runtime_error(std::string("shader link failed: ") + log);
  }
  return p;
}

void Framebuffers::create(const gl::Table& gl, int w, int h, int samples_wanted, bool stencil) {
  GLint max_samples = 0;
  gl.GetIntegerv(GL_MAX_SAMPLES, &max_samples);
  gl.GetError();
  samples = std::min(samples_wanted, static_cast<int>(max_samples));
  if (samples <= 1) samples = 0;
  auto make = [&](GLuint& fb, GLuint& color, GLuint* depth, int n) {
    gl.GenFramebuffers(1, &fb);
    gl.BindFramebuffer(GL_FRAMEBUFFER, fb);
    gl.GenRenderbuffers(1, &color);
    gl.BindRenderbuffer(GL_RENDERBUFFER, color);
    if (n)
      gl.RenderbufferStorageMultisample(GL_RENDERBUFFER, n, GL_RGBA8, w, h);
    else
      gl.RenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, w, h);
    gl.FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, color);
    if (depth) {
      gl.GenRenderbuffers(1, depth);
      gl.BindRenderbuffer(GL_RENDERBUFFER, *depth);
      if (n)
        gl.RenderbufferStorageMultisample(GL_RENDERBUFFER, n, GL_DEPTH_COMPONENT24, w, h);
      else
        gl.RenderbufferStorage(GL_RENDERBUFFER, stencil ? GL_DEPTH24_STENCIL8 : GL_DEPTH_COMPONENT24, w, h);
      gl.FramebufferRenderbuffer(GL_FRAMEBUFFER, stencil && !n ? GL_DEPTH_STENCIL_ATTACHMENT : GL_DEPTH_ATTACHMENT,
                                 GL_RENDERBUFFER, *depth);
    }
    const GLenum status = gl.CheckFramebufferStatus(GL_FRAMEBUFFER);
    if (status != GL_FRAMEBUFFER_COMPLETE)
      throw std::runtime_error("framebuffer incomplete (status " + std::to_string(status) + ")");
  };
  if (samples) {
    make(fbo_ms, rb_ms_color, &rb_ms_depth, samples);
    make(fbo, rb_color, nullptr, 0);
  } else {
    make(fbo, rb_color, &rb_depth, 0);
  }
  gl.BindFramebuffer(GL_FRAMEBUFFER, 0);
}

void Framebuffers::read(const gl::Table& gl, int w, int h, std::uint8_t* out) const {
  gl.BindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
  gl.ReadBuffer(GL_COLOR_ATTACHMENT0);
  gl.PixelStorei(GL_PACK_ALIGNMENT, 4);
  const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  rgba.resize(n * 4);
  gl.ReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data());
  const std::uint8_t* s = rgba.data();
  std::size_t i = 0;
#if defined(__x86_64__) && defined(__GNUC__)
  static const bool ssse3 = __builtin_cpu_supports("ssse3");
  if (ssse3) {
    i = rgba_to_rgb_ssse3(s, out, n);
    s += 4 * i, out += 3 * i;
  }
#endif
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
  // Four pixels at a time as 32-bit words (R in the low byte): the byte loop was about 5 % of a
  // head frame on llvmpipe, the compiler being unable to vectorise it.
  for (; i + 4 <= n; i += 4, s += 16, out += 12) {
    std::uint32_t a, b, c, d;
    std::memcpy(&a, s, 4), std::memcpy(&b, s + 4, 4), std::memcpy(&c, s + 8, 4), std::memcpy(&d, s + 12, 4);
    const std::uint32_t w0 = (a & 0xffffffu) | (b << 24), w1 = ((b >> 8) & 0xffffu) | (c << 16),
                        w2 = ((c >> 16) & 0xffu) | (d << 8);
    std::memcpy(out, &w0, 4), std::memcpy(out + 4, &w1, 4), std::memcpy(out + 8, &w2, 4);
  }
#endif
  for (; i < n; ++i, s += 4, out += 3) {
    out[0] = s[0];
    out[1] = s[1];
    out[2] = s[2];
  }
}

void Framebuffers::present(const gl::Table& gl, int w, int h, int fb_width, int fb_height) const {
  gl.BindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
  gl.BindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
  gl.DrawBuffer(GL_BACK);
  gl.BlitFramebuffer(0, 0, w, h, 0, fb_height, fb_width, 0, GL_COLOR_BUFFER_BIT, GL_LINEAR);
  gl.BindFramebuffer(GL_FRAMEBUFFER, 0);
}

void Framebuffers::release(const gl::Table& gl) {
  GLuint fbos[] = {fbo_ms, fbo};
  gl.DeleteFramebuffers(2, fbos);
  GLuint rbs[] = {rb_ms_color, rb_ms_depth, rb_color, rb_depth};
  gl.DeleteRenderbuffers(4, rbs);
}

// Compiled for the baseline x86-64 and for x86-64-v2 and v3 (SSSE3's byte shuffles undo the
// RGB interleave; AVX2), chosen at load time: about 0.6 -> 0.4 ms of CPU a 640x480 frame, the
// same bytes (docs/performance.md).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("default", "arch=x86-64-v2", "arch=x86-64-v3")))
#endif
void rgb_to_i420(const std::uint8_t* rgb, int w, int h, std::uint8_t* out) {
  // 0.299, 0.587, 0.114 times 219/255; the chroma rows times 224/255; all times 65536.
  constexpr std::int32_t YR = 16829, YG = 33039, YB = 6416;
  constexpr std::int32_t UR = -9714, UG = -19070, UB = 28784;
  constexpr std::int32_t VR = 28784, VG = -24103, VB = -4681;
  const std::size_t W = static_cast<std::size_t>(w), H = static_cast<std::size_t>(h);
  std::uint8_t* y_plane = out;
  std::uint8_t* u_plane = out + W * H;
  std::uint8_t* v_plane = u_plane + (W / 2) * (H / 2);
  for (std::size_t r = 0; r < H; ++r) {
    const std::uint8_t* s = rgb + r * W * 3;
    std::uint8_t* y = y_plane + r * W;
    for (std::size_t c = 0; c < W; ++c, s += 3)
      y[c] = static_cast<std::uint8_t>((YR * s[0] + YG * s[1] + YB * s[2] + (16 << 16) + (1 << 15)) >> 16);
  }
  for (std::size_t r = 0; r + 1 < H; r += 2) {
    const std::uint8_t* a = rgb + r * W * 3;
    const std::uint8_t* b = a + W * 3;
    std::uint8_t* u = u_plane + (r / 2) * (W / 2);
    std::uint8_t* v = v_plane + (r / 2) * (W / 2);
    for (std::size_t c = 0; c + 1 < W; c += 2, a += 6, b += 6) {
      // Sums of four pixels: the coefficients' extra factor 4 goes into the shift.
      const std::int32_t R = a[0] + a[3] + b[0] + b[3], G = a[1] + a[4] + b[1] + b[4], B = a[2] + a[5] + b[2] + b[5];
      u[c / 2] = static_cast<std::uint8_t>((UR * R + UG * G + UB * B + (128 << 18) + (1 << 17)) >> 18);
      v[c / 2] = static_cast<std::uint8_t>((VR * R + VG * G + VB * B + (128 << 18) + (1 << 17)) >> 18);
    }
  }
}

}  // namespace thinkhead::render
