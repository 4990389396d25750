#include "head_renderer.h"

#include <algorithm>
#include <stdexcept>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/type_ptr.hpp>

#include "face_mesh.h"

namespace thinkhead::render {
namespace {

// Specialised by KIND (0 skin, 1 eye, 2 shaded, 3 unlit, 4 triangle numbers) and TEXTURED, prepended as #defines:
// llvmpipe runs every side of a branch, so each material is its own program.
const char* kVertex = R"(
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec2 a_uv;
uniform mat4 u_view;
uniform mat4 u_proj;
uniform float u_specular;
// Only what each kind's fragment shader reads is passed on: every interpolated value costs
// llvmpipe set-up per triangle and arithmetic per pixel.
#if KIND == 1
out vec3 v_pos;
out vec3 v_model;
#elif KIND == 0 || KIND == 2
out vec4 v_light;  // diffuse rgb, and the key light's highlight (times the material's strength)
#endif
#if KIND == 0 && TEXTURED
out vec2 v_uv;
#endif
void main() {
  vec4 p = u_view * vec4(a_pos, 1.0);
  gl_Position = u_proj * p;
#if KIND == 1
  v_pos = p.xyz;
  v_model = a_pos;
#elif KIND == 0 || KIND == 2
  // Skin and the shaded parts are lit per vertex: their triangles are a few pixels across, and
  // the per-pixel lighting was half of the frame's cost on llvmpipe.
  vec3 n = normalize(mat3(u_view) * a_normal);
  vec3 v = normalize(-p.xyz);
  if (dot(n, v) < 0.0) n = -n;  // two-sided: the parts are open meshes
  float dk = max(dot(n, KEY_DIR), 0.0), df = max(dot(n, FILL_DIR), 0.0);
  float hk = max(dot(n, normalize(KEY_DIR + v)), 0.0);
  float k2 = hk * hk, k4 = k2 * k2, k8 = k4 * k4, k16 = k8 * k8;
  v_light = vec4(AMBIENT + KEY * dk + FILL * df, u_specular * (k16 * k4 * k2));
#endif
#if KIND == 0 && TEXTURED
  v_uv = a_uv;
#endif
}
)";

const char* kFragment = R"(
#if KIND == 1
in vec3 v_pos;
in vec3 v_model;
#elif KIND == 0 || KIND == 2
in vec4 v_light;
#endif
#if KIND == 0 && TEXTURED
in vec2 v_uv;
#endif
uniform mat4 u_view;
uniform sampler2D u_tex;
uniform vec3 u_color;
uniform float u_specular;
uniform float u_alpha;
uniform vec3 u_eye_centre;
uniform vec3 u_eye_gaze;
uniform float u_iris_radius;
uniform float u_pupil_radius;
uniform vec3 u_iris;
uniform vec3 u_pupil;
uniform int u_mesh;
out vec4 frag;
void main() {
#if KIND == 4
  frag = vec4(float(u_mesh + 1), float(gl_PrimitiveID & 255), float((gl_PrimitiveID >> 8) & 255), 255.0) / 255.0;
#elif KIND == 3
  frag = vec4(u_color, u_alpha);
#elif KIND == 1
  vec3 v = normalize(-v_pos);
  // The eyeball: a sphere about its centre (smoother than the low-poly mesh's normals).
  vec3 d = v_model - u_eye_centre;
  vec3 n = normalize(mat3(u_view) * d);
  float along = dot(d, u_eye_gaze);
  float radial = length(d - along * u_eye_gaze);
  float front = step(0.0, along);
  float in_iris = front * (1.0 - smoothstep(u_iris_radius - 0.35, u_iris_radius + 0.35, radial));
  float in_pupil = front * (1.0 - smoothstep(u_pupil_radius - 0.25, u_pupil_radius + 0.25, radial));
  // A darker limbal ring at the iris's rim.
  float limbus = smoothstep(u_iris_radius * 0.75, u_iris_radius, radial);
  vec3 iris = u_iris * (1.0 - 0.45 * limbus);
  vec3 base = mix(mix(u_color, iris, in_iris), u_pupil, in_pupil);
  float dk = max(dot(n, KEY_DIR), 0.0), df = max(dot(n, FILL_DIR), 0.0);
  vec3 diffuse = AMBIENT + KEY * dk + FILL * df;
  // The cornea: a small sharp highlight (x^128) of each light, on top of a soft sheen.
  float hk = max(dot(n, normalize(KEY_DIR + v)), 0.0), hf = max(dot(n, normalize(FILL_DIR + v)), 0.0);
  float k2 = hk * hk, k4 = k2 * k2, k8 = k4 * k4, k16 = k8 * k8, k32 = k16 * k16, k64 = k32 * k32;
  float f2 = hf * hf, f4 = f2 * f2, f8 = f4 * f4, f16 = f8 * f8, f32 = f16 * f16, f64 = f32 * f32;
  vec3 spec = u_specular * (KEY * (k64 * k64 * 3.0 + k16 * 0.15) + FILL * (f64 * f64 * 1.5));
  frag = vec4(clamp(base * diffuse + spec, 0.0, 1.0), u_alpha);
#else
#if TEXTURED
  vec3 base = texture(u_tex, v_uv).rgb;
#else
  vec3 base = u_color;
#endif
  frag = vec4(clamp(base * v_light.rgb + KEY * v_light.a, 0.0, 1.0), u_alpha);
#endif
}
)";

constexpr std::size_t kStride = 6;  // position 3, normal 3

}  // namespace

HeadRenderer::HeadRenderer(gl::GetProcAddress get, void* user, int width, int height, int samples,
                           const std::array<float, 3>& background)
    : width_(width), height_(height), background_(background) {
  if (width < 1 || height < 1 || width > 8192 || height > 8192)
    throw std::invalid_argument("image size must be 1..8192 pixels a side, got " + std::to_string(width) + "x" +
                                std::to_string(height));
  gl_.load(get, user);
  version_ = gl_.string(GL_VERSION);
  renderer_ = gl_.string(GL_RENDERER);
  gl_.GetError();
  fb_.create(gl_, width_, height_, samples, true);  // depth read back for set_software
  // Every untextured program now: a broken driver fails here, not on the first frame.
  for (int k = 0; k < 4; ++k) program(k, false);
  gl_.check("head renderer set-up");
}

HeadRenderer::Program& HeadRenderer::program(int k, bool textured) {
  if (k != static_cast<int>(MaterialKind::skin)) textured = false;
  Program& p = progs_[k][textured ? 1 : 0];
  if (p.id) return p;
  const std::string defs =
      "#version 330 core\n#define KIND " + std::to_string(k) + "\n#define TEXTURED " + (textured ? "1" : "0") + "\n";
  p.id = link_program(gl_, defs + kLightsGlsl + kVertex, defs + kLightsGlsl + kFragment);
  auto loc = [&](const char* name) { return gl_.GetUniformLocation(p.id, name); };
  p.view = loc("u_view"), p.proj = loc("u_proj"), p.tex = loc("u_tex"), p.color = loc("u_color");
  p.specular = loc("u_specular"), p.alpha = loc("u_alpha");
  p.eye_centre = loc("u_eye_centre"), p.eye_gaze = loc("u_eye_gaze"), p.iris_radius = loc("u_iris_radius");
  p.pupil_radius = loc("u_pupil_radius"), p.iris = loc("u_iris"), p.pupil = loc("u_pupil");
  p.mesh = loc("u_mesh");
  return p;
}

std::size_t HeadRenderer::add_mesh(const std::int32_t* tris, std::size_t n_tris, std::size_t n_vertices,
                                   const float* uv, const Material& material) {
  if (released_) throw std::runtime_error("the renderer was released");
  if (n_vertices == 0 || n_tris == 0) throw std::invalid_argument("a mesh needs vertices and triangles");
  const int kind = static_cast<int>(material.kind);
  if (kind < 0 || kind > 3) throw std::invalid_argument("material kind must be 0..3, got " + std::to_string(kind));
  if (!(material.alpha > 0.0f && material.alpha <= 1.0f))
    throw std::invalid_argument("material alpha must be in (0, 1]");
  Mesh m;
  m.tris.assign(tris, tris + 3 * n_tris);
  for (std::int32_t i : m.tris)
    if (i < 0 || static_cast<std::size_t>(i) >= n_vertices)
      throw std::invalid_argument("triangle index " + std::to_string(i) + " is out of range 0.." +
                                  std::to_string(n_vertices - 1));
  m.n_vertices = n_vertices;
  m.material = material;
  m.draw_count = n_tris;
  m.textured = material.kind == MaterialKind::skin && uv != nullptr;
  m.dynamic.assign(kStride * n_vertices, 0.0f);
  m.normals.assign(3 * n_vertices, 0.0f);
  m.positions.assign(3 * n_vertices, 0.0f);
  gl_.GenVertexArrays(1, &m.vao);
  gl_.BindVertexArray(m.vao);
  gl_.GenBuffers(1, &m.vbo_dynamic);
  gl_.BindBuffer(GL_ARRAY_BUFFER, m.vbo_dynamic);
  gl_.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(m.dynamic.size() * sizeof(float)), nullptr, GL_DYNAMIC_DRAW);
  const GLsizei ds = kStride * sizeof(float);
  gl_.VertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, ds, nullptr);
  gl_.EnableVertexAttribArray(0);
  gl_.VertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, ds, reinterpret_cast<void*>(3 * sizeof(float)));
  gl_.EnableVertexAttribArray(1);
  gl_.GenBuffers(1, &m.vbo_uv);
  gl_.BindBuffer(GL_ARRAY_BUFFER, m.vbo_uv);
  std::vector<float> st(2 * n_vertices, 0.0f);
  if (uv) std::copy(uv, uv + 2 * n_vertices, st.begin());
  gl_.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(st.size() * sizeof(float)), st.data(), GL_STATIC_DRAW);
  if (m.textured) m.uv = std::move(st);
  gl_.VertexAttribPointer(2, 2, GL_FLOAT, GL_FALSE, 2 * sizeof(float), nullptr);
  gl_.EnableVertexAttribArray(2);
  gl_.GenBuffers(1, &m.ebo);
  gl_.BindBuffer(GL_ELEMENT_ARRAY_BUFFER, m.ebo);
  // 16-bit indices where they fit: llvmpipe fetches them faster.
  m.short_index = n_vertices <= 65536;
  if (m.short_index) {
    std::vector<std::uint16_t> idx(m.tris.begin(), m.tris.end());
    gl_.BufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(idx.size() * sizeof(std::uint16_t)), idx.data(),
                   GL_STATIC_DRAW);
  } else {
    std::vector<std::uint32_t> idx(m.tris.begin(), m.tris.end());
    gl_.BufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(idx.size() * sizeof(std::uint32_t)), idx.data(),
                   GL_STATIC_DRAW);
  }
  gl_.BindVertexArray(0);
  if (m.textured) program(static_cast<int>(MaterialKind::skin), true);
  meshes_.push_back(std::move(m));
  gl_.check("add_mesh");
  return meshes_.size() - 1;
}

void HeadRenderer::set_normal_triangles(std::size_t mesh, const std::int32_t* tris, std::size_t n_tris) {
  Mesh& m = meshes_.at(mesh);
  for (std::size_t k = 0; k < 3 * n_tris; ++k)
    if (tris[k] < 0 || static_cast<std::size_t>(tris[k]) >= m.n_vertices)
      throw std::invalid_argument("triangle index " + std::to_string(tris[k]) + " is out of range 0.." +
                                  std::to_string(m.n_vertices - 1));
  m.normal_tris.assign(tris, tris + 3 * n_tris);
  m.has_vertices = false;  // the next frame's normals are made again
}

void HeadRenderer::set_texture(const std::uint8_t* rgb, int tw, int th) {
  if (released_) throw std::runtime_error("the renderer was released");
  if (tw < 1 || th < 1) throw std::invalid_argument("texture must not be empty");
  if (!tex_) gl_.GenTextures(1, &tex_);
  gl_.ActiveTexture(GL_TEXTURE0);
  gl_.BindTexture(GL_TEXTURE_2D, tex_);
  gl_.PixelStorei(GL_UNPACK_ALIGNMENT, 1);
  gl_.TexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, tw, th, 0, GL_RGB, GL_UNSIGNED_BYTE, rgb);
  tex_width_ = tw, tex_height_ = th, tex_level_ = 0, tex_nearest_ = false, tex_level_stale_ = true;
  // Level 0 alone, bilinear, until another level is asked for (set_texture_level): making the
  // mipmaps costs llvmpipe about as long as setting up the rest of the renderer.
  tex_mipmaps_ = false;
  gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_BASE_LEVEL, 0);
  gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  gl_.check("set_texture");
}

void HeadRenderer::set_texture_level(int level, bool nearest) {
  if (released_) throw std::runtime_error("the renderer was released");
  if (!tex_) throw std::runtime_error("no texture is set");
  gl_.BindTexture(GL_TEXTURE_2D, tex_);
  if (level != 0 && !tex_mipmaps_) {
    // The head fills a few hundred pixels with a 512-texel texture: minified, so mipmaps.
    gl_.GenerateMipmap(GL_TEXTURE_2D);
    tex_mipmaps_ = true;
  }
  if (level < 0) {
    gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_BASE_LEVEL, 0);
    gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
    gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  } else {
    // One mipmap level sampled bilinearly: no per-pixel level of detail, which llvmpipe pays
    // dearly for; right when the level's texels are about the size of the pixels.
    gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_BASE_LEVEL, level);
    // Nearest: a level whose texels are about a pixel (the caller's choice) looks the same, and
    // llvmpipe samples it for about a third less per pixel.
    const GLint filter = nearest ? GL_NEAREST : GL_LINEAR;
    gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, filter);
    gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, filter);
  }
  tex_level_ = level, tex_nearest_ = nearest, tex_level_stale_ = true;
  gl_.check("set_texture_level");
}

void HeadRenderer::set_software(std::size_t mesh, bool on) {
  Mesh& m = meshes_.at(mesh);
  if (on && (m.material.kind == MaterialKind::eye || m.material.alpha < 1.0f))
    throw std::invalid_argument("only an opaque skin, shaded or unlit mesh is drawn on the CPU");
  m.soft = on;
}

void HeadRenderer::set_eye(std::size_t mesh, const EyeShape& eye) { meshes_.at(mesh).eye = eye; }

void HeadRenderer::set_visible(std::size_t mesh, bool visible) { meshes_.at(mesh).visible = visible; }

void HeadRenderer::set_draw_count(std::size_t mesh, std::size_t n) {
  Mesh& m = meshes_.at(mesh);
  m.draw_count = std::min(n, m.tris.size() / 3);
}

void HeadRenderer::set_camera(const glm::mat4& view, const glm::mat4& proj) {
  view_ = view;
  // Flip y in clip space: the first row glReadPixels returns is then the top of the image.
  proj_flipped_ = glm::scale(glm::mat4(1.0f), glm::vec3(1.0f, -1.0f, 1.0f)) * proj;
}

void HeadRenderer::set_vertices(std::size_t mesh, const float* v) {
  Mesh& m = meshes_.at(mesh);
  // The same vertices as the last frame's (the upper teeth always, the jaw's parts while it
  // rests, the eyes between gaze shifts): the normals and the buffer on the GL side stand.
  const std::size_t n3 = 3 * m.n_vertices;
  if (m.has_vertices && std::equal(v, v + n3, m.positions.begin())) return;
  m.positions.assign(v, v + n3);
  const std::vector<std::int32_t>& nt = m.normal_tris.empty() ? m.tris : m.normal_tris;
  vertex_normals(v, m.n_vertices, nt.data(), nt.size() / 3, 1.0f, m.normals.data());
  float* d = m.dynamic.data();
  for (std::size_t i = 0; i < m.n_vertices; ++i, d += kStride) {
    d[0] = v[3 * i], d[1] = v[3 * i + 1], d[2] = v[3 * i + 2];
    d[3] = m.normals[3 * i], d[4] = m.normals[3 * i + 1], d[5] = m.normals[3 * i + 2];
  }
  m.has_vertices = true;
  m.dirty = true;
}

void HeadRenderer::draw(Mesh& m, int index) {
  Program& p = ids_ ? program(4, false) : program(static_cast<int>(m.material.kind), m.textured && tex_ != 0);
  gl_.UseProgram(p.id);
  if (ids_) gl_.Uniform1i(p.mesh, index);
  gl_.UniformMatrix4fv(p.view, 1, GL_FALSE, glm::value_ptr(view_));
  gl_.UniformMatrix4fv(p.proj, 1, GL_FALSE, glm::value_ptr(proj_flipped_));
  gl_.Uniform1i(p.tex, 0);
  gl_.Uniform3fv(p.color, 1, m.material.color.data());
  gl_.Uniform1f(p.specular, m.material.specular);
  gl_.Uniform1f(p.alpha, m.material.alpha);
  if (m.material.kind == MaterialKind::eye) {
    gl_.Uniform3fv(p.eye_centre, 1, m.eye.centre.data());
    gl_.Uniform3fv(p.eye_gaze, 1, m.eye.gaze.data());
    gl_.Uniform1f(p.iris_radius, m.eye.iris_radius);
    gl_.Uniform1f(p.pupil_radius, m.eye.pupil_radius);
    gl_.Uniform3fv(p.iris, 1, m.eye.iris.data());
    gl_.Uniform3fv(p.pupil, 1, m.eye.pupil.data());
  }
  gl_.BindVertexArray(m.vao);
  if (m.dirty) {
    gl_.BindBuffer(GL_ARRAY_BUFFER, m.vbo_dynamic);
    // Orphan the buffer (a fresh one if the driver still reads the last), then fill it.
    gl_.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(m.dynamic.size() * sizeof(float)), m.dynamic.data(),
                   GL_STREAM_DRAW);
    m.dirty = false;
  }
  if (m.material.cull)
    gl_.Enable(GL_CULL_FACE);
  else
    gl_.Disable(GL_CULL_FACE);
  gl_.DrawElements(GL_TRIANGLES, static_cast<GLsizei>(3 * m.draw_count),
                   m.short_index ? GL_UNSIGNED_SHORT : GL_UNSIGNED_INT, nullptr);
}

void HeadRenderer::render(std::uint8_t* out) {
  if (released_) throw std::runtime_error("the renderer was released");
  gl_.BindFramebuffer(GL_FRAMEBUFFER, fb_.samples ? fb_.fbo_ms : fb_.fbo);
  gl_.Viewport(0, 0, width_, height_);
  if (ids_)
    gl_.ClearColor(0.0f, 0.0f, 0.0f, 0.0f);
  else
    gl_.ClearColor(background_[0], background_[1], background_[2], 1.0f);
  gl_.Disable(GL_SCISSOR_TEST);
  gl_.Enable(GL_DEPTH_TEST);
  gl_.DepthMask(GL_TRUE);
  gl_.DepthFunc(GL_LESS);
  // The projection flips y, which turns counter-clockwise triangles clockwise on screen.
  gl_.FrontFace(GL_CW);
  gl_.CullFace(GL_BACK);
  gl_.Disable(GL_BLEND);
  gl_.Clear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT | GL_STENCIL_BUFFER_BIT);
  if (tex_) {
    gl_.ActiveTexture(GL_TEXTURE0);
    gl_.BindTexture(GL_TEXTURE_2D, tex_);
  }
  // On the CPU (draw_software): the software meshes and then every translucent one.
  const bool cpu = out && software_frame();
  for (std::size_t k = 0; k < meshes_.size(); ++k)
    if (meshes_[k].visible && meshes_[k].has_vertices && meshes_[k].material.alpha >= 1.0f && !(cpu && meshes_[k].soft))
      draw(meshes_[k], static_cast<int>(k));
  // Translucent meshes (the lashes) over the opaque ones, without writing depth.
  gl_.Enable(GL_BLEND);
  gl_.BlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  gl_.DepthMask(GL_FALSE);
  for (std::size_t k = 0; k < meshes_.size() && !ids_ && !cpu; ++k)
    if (meshes_[k].visible && meshes_[k].has_vertices && meshes_[k].material.alpha < 1.0f)
      draw(meshes_[k], static_cast<int>(k));
  gl_.DepthMask(GL_TRUE);
  gl_.Disable(GL_BLEND);
  gl_.Disable(GL_CULL_FACE);
  gl_.FrontFace(GL_CCW);
  gl_.BindVertexArray(0);
  if (fb_.samples) {
    gl_.BindFramebuffer(GL_READ_FRAMEBUFFER, fb_.fbo_ms);
    gl_.BindFramebuffer(GL_DRAW_FRAMEBUFFER, fb_.fbo);
    gl_.BlitFramebuffer(0, 0, width_, height_, 0, 0, width_, height_, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  }
  if (out) fb_.read(gl_, width_, height_, out);
  if (cpu) draw_software(out);
  gl_.BindFramebuffer(GL_FRAMEBUFFER, 0);
  gl_.check("render");
}

bool HeadRenderer::software_frame() const {
  if (ids_ || fb_.samples) return false;
  bool any = false;
  for (const Mesh& m : meshes_) {
    if (!m.visible || !m.has_vertices) continue;
    if (m.material.alpha < 1.0f && m.material.kind == MaterialKind::eye) return false;  // drawn after: GL's
    if (!m.soft) continue;
    if (m.textured && tex_ && tex_level_ < 0) return false;  // trilinear: GL's
    any = true;
  }
  return any;
}

void HeadRenderer::draw_software(std::uint8_t* out) {
  // The level sampled, as GL holds it (its mipmaps are GL's own).
  const int level = std::max(tex_level_, 0);
  const int tw = std::max(tex_width_ >> level, 1), th = std::max(tex_height_ >> level, 1);
  if (tex_ && tex_level_stale_) {
    tex_level_rgba_.resize(static_cast<std::size_t>(tw) * static_cast<std::size_t>(th) * 4);
    gl_.BindTexture(GL_TEXTURE_2D, tex_);
    gl_.PixelStorei(GL_PACK_ALIGNMENT, 4);
    gl_.GetTexImage(GL_TEXTURE_2D, level, GL_RGBA, GL_UNSIGNED_BYTE, tex_level_rgba_.data());
    tex_level_stale_ = false;
  }
  const soft::Texture texture{tex_level_rgba_.data(), tw, th, tex_nearest_};
  auto drawn = [&](const Mesh& m) { return m.visible && m.has_vertices && (m.soft || (m.material.alpha < 1.0f)); };
  soft::Box box;
  for (Mesh& m : meshes_)
    if (drawn(m)) box.merge(m.cpu.project(view_, proj_flipped_, m.positions.data(), m.n_vertices, width_, height_));
  if (box.empty()) return;
  // GL's depth over the box the meshes fall in (depth << 8 | stencil, which is 0).
  const int bw = box.x1 - box.x0, bh = box.y1 - box.y0;
  depth_.resize(static_cast<std::size_t>(bw) * static_cast<std::size_t>(bh));
  gl_.BindFramebuffer(GL_READ_FRAMEBUFFER, fb_.fbo);
  gl_.PixelStorei(GL_PACK_ALIGNMENT, 4);
  gl_.ReadPixels(box.x0, box.y0, bw, bh, GL_DEPTH_STENCIL, GL_UNSIGNED_INT_24_8, depth_.data());
  soft::Frame frame{out, width_, height_, depth_.data(), box.x0, box.y0, box.x1, box.y1};
  for (int pass = 0; pass < 2; ++pass)  // the opaque meshes, then the translucent ones
    for (Mesh& m : meshes_) {
      if (!drawn(m) || (m.material.alpha < 1.0f) != (pass == 1)) continue;
      const soft::Shading s{static_cast<int>(m.material.kind),
                            m.textured && tex_ ? &texture : nullptr,
                            m.material.color,
                            m.material.specular,
                            m.material.alpha,
                            m.material.cull};
      m.cpu.draw(frame, m.normals.data(), m.textured ? m.uv.data() : nullptr, m.tris.data(), m.draw_count, s);
    }
}

void HeadRenderer::present(int fb_width, int fb_height) {
  if (released_) throw std::runtime_error("the renderer was released");
  fb_.present(gl_, width_, height_, fb_width, fb_height);
  gl_.check("present");
}

void HeadRenderer::release() {
  if (released_) return;
  released_ = true;
  for (auto& k : progs_)
    for (Program& p : k)
      if (p.id) gl_.DeleteProgram(p.id);
  for (Mesh& m : meshes_) {
    GLuint bufs[] = {m.vbo_dynamic, m.vbo_uv, m.ebo};
    gl_.DeleteBuffers(3, bufs);
    gl_.DeleteVertexArrays(1, &m.vao);
  }
  fb_.release(gl_);
  if (tex_) gl_.DeleteTextures(1, &tex_);
  gl_.GetError();
}

}  // namespace thinkhead::render
