#include "face_renderer.h"

#include <algorithm>
#include <stdexcept>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/type_ptr.hpp>

namespace thinkhead::render {
namespace {

const char* kVertex = R"(#version 330 core
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec2 a_uv;
layout(location = 3) in float a_shade;
uniform mat4 u_view;
uniform mat4 u_proj;
out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
out float v_shade;
void main() {
  vec4 p = u_view * vec4(a_pos, 1.0);
  v_pos = p.xyz;
  v_normal = mat3(u_view) * a_normal;
  v_uv = a_uv;
  v_shade = a_shade;
  gl_Position = u_proj * p;
}
)";

// Lights are in view space (the camera looks down -z): a key light above and to the
// viewer's left, a weaker fill from the right and below, and an ambient term.
const char* kFragment = R"(#version 330 core
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
in float v_shade;
uniform int u_material;   // 0 skin, 1 mouth interior, 2 eye
uniform int u_textured;
uniform sampler2D u_tex;
uniform vec3 u_skin;
uniform vec3 u_mouth;
uniform vec3 u_eye;
out vec4 frag;
const vec3 KEY_DIR = normalize(vec3(-0.45, 0.55, 1.0));
const vec3 FILL_DIR = normalize(vec3(0.7, -0.15, 0.8));
const vec3 KEY = vec3(0.78, 0.76, 0.72);
const vec3 FILL = vec3(0.26, 0.28, 0.33);
const vec3 AMBIENT = vec3(0.20, 0.20, 0.22);
void main() {
  if (u_material == 1) {
    // Mouth interior: unlit, from a dark red at the lips to black deep inside.
    frag = vec4(u_mouth * v_shade * v_shade, 1.0);
    return;
  }
  vec3 n = normalize(v_normal);
  vec3 v = normalize(-v_pos);
  if (dot(n, v) < 0.0) n = -n;  // two-sided: the mesh is open
  vec3 base = u_textured == 1 ? texture(u_tex, v_uv).rgb : u_skin;
  if (u_material == 2 && u_textured == 0) {
    // Eye: v_shade runs from 0 at the centre of the opening to 1 at the lids: a dark iris and
    // pupil in the middle, a dimmed white around it, a shadow under the lids.
    float r = v_shade;  // 0 at the centre, 1 at the lids
    vec3 sclera = vec3(0.64, 0.60, 0.57);
    base = mix(u_eye * 0.35, u_eye, smoothstep(0.14, 0.2, r));
    base = mix(base, sclera, smoothstep(0.42, 0.5, r));
    base = mix(base, sclera * 0.4, smoothstep(0.7, 1.0, r));
  }
  float dk = max(dot(n, KEY_DIR), 0.0), df = max(dot(n, FILL_DIR), 0.0);
  vec3 diffuse = AMBIENT + KEY * dk + FILL * df;
  float shininess = u_material == 2 ? 60.0 : 22.0;
  float strength = u_material == 2 ? 0.35 : (u_textured == 1 ? 0.06 : 0.12);
  float sk = dk > 0.0 ? pow(max(dot(n, normalize(KEY_DIR + v)), 0.0), shininess) : 0.0;
  float sf = df > 0.0 ? pow(max(dot(n, normalize(FILL_DIR + v)), 0.0), shininess) : 0.0;
  vec3 spec = strength * (KEY * sk + FILL * sf);
  frag = vec4(clamp(base * diffuse + spec, 0.0, 1.0), 1.0);
}
)";

const char* kFlatVertex = R"(#version 330 core
layout(location = 0) in vec2 a_xy;
uniform vec2 u_size;
void main() { gl_Position = vec4(2.0 * a_xy / u_size - 1.0, 0.0, 1.0); }
)";

const char* kFlatFragment = R"(#version 330 core
uniform vec3 u_color;
out vec4 frag;
void main() { frag = vec4(u_color, 1.0); }
)";

GLuint compile(const gl::Table& gl, GLenum type, const char* src) {
  const GLuint s = gl.CreateShader(type);
  gl.ShaderSource(s, 1, &src, nullptr);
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

GLuint link(const gl::Table& gl, const char* vs, const char* fs) {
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

}  // namespace

FaceRenderer::FaceRenderer(gl::GetProcAddress get, void* user, const std::int32_t* tris, std::size_t n_tris,
                           std::size_t n_points, std::vector<Cap> caps, const Options& opt)
    : opt_(opt), n_points_(n_points), tris_(tris, tris + 3 * n_tris), caps_(std::move(caps)) {
  if (opt.width < 1 || opt.height < 1 || opt.width > 8192 || opt.height > 8192)
    throw std::invalid_argument("image size must be 1..8192 pixels a side, got " + std::to_string(opt.width) +
                                "x" + std::to_string(opt.height));
  if (n_points == 0) throw std::invalid_argument("the mesh has no points");
  for (std::int32_t i : tris_)
    if (i < 0 || static_cast<std::size_t>(i) >= n_points)
      throw std::invalid_argument("triangle index " + std::to_string(i) + " is out of range 0.." +
                                  std::to_string(n_points - 1));
  for (const Cap& c : caps_) {
    if (c.loop.size() < 3) throw std::invalid_argument("a cap loop needs at least 3 points");
    for (std::int32_t i : c.loop)
      if (i < 0 || static_cast<std::size_t>(i) >= n_points)
        throw std::invalid_argument("cap loop index " + std::to_string(i) + " is out of range");
  }
  gl_.load(get, user);
  version_ = gl_.string(GL_VERSION);
  renderer_ = gl_.string(GL_RENDERER);
  gl_.GetError();  // start clean
  normals_.assign(3 * n_points_, 0.0f);
  apex_.assign(3 * caps_.size(), 0.0f);
  dynamic_.assign(6 * (n_points_ + caps_.size()), 0.0f);
  uv_.assign(2 * n_points_, 0.0f);
  build_programs();
  build_framebuffers();
  build_buffers();
  gl_.check("renderer set-up");
}

void FaceRenderer::build_programs() {
  prog_ = link(gl_, kVertex, kFragment);
  loc_.view = gl_.GetUniformLocation(prog_, "u_view");
  loc_.proj = gl_.GetUniformLocation(prog_, "u_proj");
  loc_.material = gl_.GetUniformLocation(prog_, "u_material");
  loc_.textured = gl_.GetUniformLocation(prog_, "u_textured");
  loc_.tex = gl_.GetUniformLocation(prog_, "u_tex");
  loc_.skin = gl_.GetUniformLocation(prog_, "u_skin");
  loc_.mouth = gl_.GetUniformLocation(prog_, "u_mouth");
  loc_.eye = gl_.GetUniformLocation(prog_, "u_eye");
  flat_prog_ = link(gl_, kFlatVertex, kFlatFragment);
  flat_size_ = gl_.GetUniformLocation(flat_prog_, "u_size");
  flat_color_ = gl_.GetUniformLocation(flat_prog_, "u_color");
}

void FaceRenderer::build_framebuffers() {
  const int w = opt_.width, h = opt_.height;
  GLint max_samples = 0;
  gl_.GetIntegerv(GL_MAX_SAMPLES, &max_samples);
  gl_.GetError();
  samples_ = std::min(opt_.samples, static_cast<int>(max_samples));
  if (samples_ <= 1) samples_ = 0;

  auto make = [&](GLuint& fbo, GLuint& color, GLuint* depth, int samples) {
    gl_.GenFramebuffers(1, &fbo);
    gl_.BindFramebuffer(GL_FRAMEBUFFER, fbo);
    gl_.GenRenderbuffers(1, &color);
    gl_.BindRenderbuffer(GL_RENDERBUFFER, color);
    if (samples) gl_.RenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_RGBA8, w, h);
    else gl_.RenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, w, h);
    gl_.FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, color);
    if (depth) {
      gl_.GenRenderbuffers(1, depth);
      gl_.BindRenderbuffer(GL_RENDERBUFFER, *depth);
      if (samples) gl_.RenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_DEPTH_COMPONENT24, w, h);
      else gl_.RenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, w, h);
      gl_.FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, *depth);
    }
    const GLenum status = gl_.CheckFramebufferStatus(GL_FRAMEBUFFER);
    if (status != GL_FRAMEBUFFER_COMPLETE)
      throw std::runtime_error("framebuffer incomplete (status " + std::to_string(status) + ")");
  };
  if (samples_) {
    make(fbo_ms_, rb_ms_color_, &rb_ms_depth_, samples_);
    make(fbo_, rb_color_, nullptr, 0);
  } else {
    make(fbo_, rb_color_, &rb_depth_, 0);
  }
  gl_.BindFramebuffer(GL_FRAMEBUFFER, 0);
}

void FaceRenderer::build_buffers() {
  const std::size_t nv = n_points_ + caps_.size();
  // Index buffer: the skin triangles, then each cap's fan.
  std::vector<std::uint32_t> idx(tris_.begin(), tris_.end());
  n_skin_idx_ = idx.size();
  for (std::size_t k = 0; k < caps_.size(); ++k) {
    cap_first_.push_back(idx.size());
    const auto& loop = caps_[k].loop;
    const auto apex = static_cast<std::uint32_t>(n_points_ + k);
    for (std::size_t i = 0; i < loop.size(); ++i) {
      idx.push_back(static_cast<std::uint32_t>(loop[i]));
      idx.push_back(static_cast<std::uint32_t>(loop[(i + 1) % loop.size()]));
      idx.push_back(apex);
    }
    cap_count_.push_back(3 * loop.size());
  }
  n_cap_idx_ = idx.size() - n_skin_idx_;

  gl_.GenVertexArrays(1, &vao_);
  gl_.BindVertexArray(vao_);
  gl_.GenBuffers(1, &vbo_dynamic_);
  gl_.BindBuffer(GL_ARRAY_BUFFER, vbo_dynamic_);
  gl_.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(dynamic_.size() * sizeof(float)), nullptr,
                 GL_DYNAMIC_DRAW);
  gl_.VertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
  gl_.EnableVertexAttribArray(0);
  gl_.VertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), reinterpret_cast<void*>(3 * sizeof(float)));
  gl_.EnableVertexAttribArray(1);

  gl_.GenBuffers(1, &vbo_static_);
  gl_.BindBuffer(GL_ARRAY_BUFFER, vbo_static_);
  std::vector<float> st(3 * nv, 0.0f);  // uv, shade
  for (std::size_t v = 0; v < nv; ++v) st[3 * v + 2] = v < n_points_ ? 1.0f : 0.0f;
  gl_.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(st.size() * sizeof(float)), st.data(), GL_STATIC_DRAW);
  gl_.VertexAttribPointer(2, 2, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
  gl_.EnableVertexAttribArray(2);
  gl_.VertexAttribPointer(3, 1, GL_FLOAT, GL_FALSE, 3 * sizeof(float), reinterpret_cast<void*>(2 * sizeof(float)));
  gl_.EnableVertexAttribArray(3);

  gl_.GenBuffers(1, &ebo_);
  gl_.BindBuffer(GL_ELEMENT_ARRAY_BUFFER, ebo_);
  gl_.BufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(idx.size() * sizeof(std::uint32_t)), idx.data(),
                 GL_STATIC_DRAW);
  gl_.BindVertexArray(0);

  gl_.GenVertexArrays(1, &flat_vao_);
  gl_.BindVertexArray(flat_vao_);
  gl_.GenBuffers(1, &flat_vbo_);
  gl_.BindBuffer(GL_ARRAY_BUFFER, flat_vbo_);
  gl_.VertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 2 * sizeof(float), nullptr);
  gl_.EnableVertexAttribArray(0);
  gl_.BindVertexArray(0);
}

void FaceRenderer::fit_camera(const float* points) {
  cam_ = render::fit_camera(points, n_points_, static_cast<float>(opt_.width) / opt_.height, opt_.fovy_deg,
                            opt_.margin);
  // Which way does the winding face? Make the normals point toward the camera on average.
  vertex_normals(points, n_points_, tris_.data(), tris_.size() / 3, 1.0f, normals_.data());
  double z = 0.0;
  for (std::size_t v = 0; v < n_points_; ++v) z += normals_[3 * v + 2];
  normal_sign_ = z < 0.0 ? -1.0f : 1.0f;
  has_camera_ = true;
}

void FaceRenderer::set_texture(const std::uint8_t* rgb, int tw, int th, const float* uv) {
  if (tw < 1 || th < 1) throw std::invalid_argument("texture must not be empty");
  std::copy(uv, uv + 2 * n_points_, uv_.begin());
  if (!tex_) gl_.GenTextures(1, &tex_);
  gl_.ActiveTexture(GL_TEXTURE0);
  gl_.BindTexture(GL_TEXTURE_2D, tex_);
  gl_.PixelStorei(GL_UNPACK_ALIGNMENT, 1);
  // Rows top first: texture coordinate t = v then samples the right row without a flip.
  gl_.TexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, tw, th, 0, GL_RGB, GL_UNSIGNED_BYTE, rgb);
  gl_.GenerateMipmap(GL_TEXTURE_2D);
  gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
  gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  // The uv live in the static buffer. An apex takes the mean uv of its loop: textured eyes
  // show the speaker's own eyes (the mouth interior stays dark: it is not textured).
  std::vector<float> st(3 * (n_points_ + caps_.size()), 0.0f);
  for (std::size_t v = 0; v < n_points_; ++v) {
    st[3 * v] = uv_[2 * v];
    st[3 * v + 1] = uv_[2 * v + 1];
    st[3 * v + 2] = 1.0f;
  }
  for (std::size_t k = 0; k < caps_.size(); ++k) {
    float* a = st.data() + 3 * (n_points_ + k);
    for (std::int32_t i : caps_[k].loop) {
      a[0] += uv_[2 * i] / static_cast<float>(caps_[k].loop.size());
      a[1] += uv_[2 * i + 1] / static_cast<float>(caps_[k].loop.size());
    }
  }
  gl_.BindBuffer(GL_ARRAY_BUFFER, vbo_static_);
  gl_.BufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(st.size() * sizeof(float)), st.data());
  textured_ = true;
  gl_.check("set_texture");
}

void FaceRenderer::clear_texture() { textured_ = false; }

void FaceRenderer::render(const float* points, std::uint8_t* out) {
  if (released_) throw std::runtime_error("the renderer was released");
  if (!has_camera_) fit_camera(points);
  vertex_normals(points, n_points_, tris_.data(), tris_.size() / 3, normal_sign_, normals_.data());
  cap_apexes(points, caps_, apex_.data());
  for (std::size_t v = 0; v < n_points_; ++v) {
    std::copy(points + 3 * v, points + 3 * v + 3, dynamic_.begin() + 6 * v);
    std::copy(normals_.begin() + 3 * v, normals_.begin() + 3 * v + 3, dynamic_.begin() + 6 * v + 3);
  }
  for (std::size_t k = 0; k < caps_.size(); ++k) {
    float* d = dynamic_.data() + 6 * (n_points_ + k);
    std::copy(apex_.begin() + 3 * k, apex_.begin() + 3 * k + 3, d);
    d[3] = 0.0f;
    d[4] = 0.0f;
    d[5] = 1.0f;
  }

  gl_.BindFramebuffer(GL_FRAMEBUFFER, samples_ ? fbo_ms_ : fbo_);
  gl_.Viewport(0, 0, opt_.width, opt_.height);
  gl_.ClearColor(opt_.background[0], opt_.background[1], opt_.background[2], 1.0f);
  gl_.Enable(GL_DEPTH_TEST);
  gl_.DepthMask(GL_TRUE);
  gl_.DepthFunc(GL_LESS);
  gl_.Disable(GL_CULL_FACE);
  gl_.Clear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);

  gl_.UseProgram(prog_);
  // Flip y in clip space: the first row glReadPixels returns is then the top of the image.
  const glm::mat4 proj = glm::scale(glm::mat4(1.0f), glm::vec3(1.0f, -1.0f, 1.0f)) * cam_.proj;
  gl_.UniformMatrix4fv(loc_.view, 1, GL_FALSE, glm::value_ptr(cam_.view));
  gl_.UniformMatrix4fv(loc_.proj, 1, GL_FALSE, glm::value_ptr(proj));
  gl_.Uniform3fv(loc_.skin, 1, opt_.skin.data());
  gl_.Uniform3fv(loc_.mouth, 1, opt_.mouth.data());
  gl_.Uniform3fv(loc_.eye, 1, opt_.eye.data());
  gl_.Uniform1i(loc_.tex, 0);
  gl_.Uniform1i(loc_.textured, textured_ ? 1 : 0);
  if (textured_) {
    gl_.ActiveTexture(GL_TEXTURE0);
    gl_.BindTexture(GL_TEXTURE_2D, tex_);
  }

  gl_.BindVertexArray(vao_);
  gl_.BindBuffer(GL_ARRAY_BUFFER, vbo_dynamic_);
  gl_.BufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(dynamic_.size() * sizeof(float)), dynamic_.data());
  gl_.Uniform1i(loc_.material, 0);
  gl_.DrawElements(GL_TRIANGLES, static_cast<GLsizei>(n_skin_idx_), GL_UNSIGNED_INT, nullptr);
  for (std::size_t k = 0; k < caps_.size(); ++k) {
    gl_.Uniform1i(loc_.material, caps_[k].material);
    gl_.DrawElements(GL_TRIANGLES, static_cast<GLsizei>(cap_count_[k]), GL_UNSIGNED_INT,
                     reinterpret_cast<void*>(cap_first_[k] * sizeof(std::uint32_t)));
  }
  gl_.BindVertexArray(0);
  resolve_and_read(out);
  gl_.check("render");
}

void FaceRenderer::draw_flat(const float* xy, std::size_t n_tris, const std::array<float, 3>& rgb,
                             std::uint8_t* out) {
  if (released_) throw std::runtime_error("the renderer was released");
  gl_.BindFramebuffer(GL_FRAMEBUFFER, samples_ ? fbo_ms_ : fbo_);
  gl_.Viewport(0, 0, opt_.width, opt_.height);
  gl_.ClearColor(opt_.background[0], opt_.background[1], opt_.background[2], 1.0f);
  gl_.Disable(GL_DEPTH_TEST);
  gl_.Clear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  if (n_tris) {
    gl_.UseProgram(flat_prog_);
    const float size[2] = {static_cast<float>(opt_.width), static_cast<float>(opt_.height)};
    gl_.Uniform3fv(flat_color_, 1, rgb.data());
    gl_.Uniform2f(flat_size_, size[0], size[1]);
    gl_.BindVertexArray(flat_vao_);
    gl_.BindBuffer(GL_ARRAY_BUFFER, flat_vbo_);
    gl_.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(n_tris * 6 * sizeof(float)), xy, GL_STREAM_DRAW);
    gl_.DrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(3 * n_tris));
    gl_.BindVertexArray(0);
  }
  resolve_and_read(out);
  gl_.check("draw_flat");
}

void FaceRenderer::resolve_and_read(std::uint8_t* out) {
  if (samples_) {
    gl_.BindFramebuffer(GL_READ_FRAMEBUFFER, fbo_ms_);
    gl_.BindFramebuffer(GL_DRAW_FRAMEBUFFER, fbo_);
    gl_.BlitFramebuffer(0, 0, opt_.width, opt_.height, 0, 0, opt_.width, opt_.height, GL_COLOR_BUFFER_BIT,
                        GL_NEAREST);
  }
  if (out) {
    gl_.BindFramebuffer(GL_READ_FRAMEBUFFER, fbo_);
    gl_.ReadBuffer(GL_COLOR_ATTACHMENT0);
    gl_.PixelStorei(GL_PACK_ALIGNMENT, 1);
    gl_.ReadPixels(0, 0, opt_.width, opt_.height, GL_RGB, GL_UNSIGNED_BYTE, out);
  }
  gl_.BindFramebuffer(GL_FRAMEBUFFER, 0);
}

void FaceRenderer::present(int fb_width, int fb_height) {
  if (released_) throw std::runtime_error("the renderer was released");
  gl_.BindFramebuffer(GL_READ_FRAMEBUFFER, fbo_);
  gl_.BindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
  gl_.DrawBuffer(GL_BACK);
  // The image is stored top row first; the window's origin is bottom-left: flip back.
  gl_.BlitFramebuffer(0, 0, opt_.width, opt_.height, 0, fb_height, fb_width, 0, GL_COLOR_BUFFER_BIT, GL_LINEAR);
  gl_.BindFramebuffer(GL_FRAMEBUFFER, 0);
  gl_.check("present");
}

void FaceRenderer::release() {
  if (released_) return;
  released_ = true;
  gl_.DeleteProgram(prog_);
  gl_.DeleteProgram(flat_prog_);
  GLuint bufs[] = {vbo_dynamic_, vbo_static_, ebo_, flat_vbo_};
  gl_.DeleteBuffers(4, bufs);
  GLuint vaos[] = {vao_, flat_vao_};
  gl_.DeleteVertexArrays(2, vaos);
  GLuint fbos[] = {fbo_ms_, fbo_};
  gl_.DeleteFramebuffers(2, fbos);
  GLuint rbs[] = {rb_ms_color_, rb_ms_depth_, rb_color_, rb_depth_};
  gl_.DeleteRenderbuffers(4, rbs);
  if (tex_) gl_.DeleteTextures(1, &tex_);
  gl_.GetError();
}

}  // namespace thinkhead::render
