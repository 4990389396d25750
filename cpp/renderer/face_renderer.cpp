#include "face_renderer.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/type_ptr.hpp>

namespace thinkhead::render {
namespace {

// The shaders are specialised by MATERIAL (0 skin, 1 mouth interior, 2 eye), TEXTURED (0/1)
// and EDGE (1: the anti-aliasing fringe, which carries its coverage in a_edge.z), prepended
// as #defines. Every vertex is moved by a_edge.xy (NDC) after projection: edge anti-aliasing
// pulls the mesh's boundary points half a pixel in and lays the fringe from there to half a
// pixel out, so that a pixel centre at distance t outside the true edge gets coverage
// 0.5 - t, as a box filter would give it; without edge anti-aliasing a_edge is zero.
const char* kVertex = R"(
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec2 a_uv;
layout(location = 3) in float a_shade;
layout(location = 4) in vec3 a_edge;
uniform mat4 u_view;
uniform mat4 u_proj;
out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
out float v_shade;
#if EDGE
noperspective out float v_cover;
#endif
void main() {
  vec4 p = u_view * vec4(a_pos, 1.0);
  v_pos = p.xyz;
  v_normal = mat3(u_view) * a_normal;
  v_uv = a_uv;
  v_shade = a_shade;
  gl_Position = u_proj * p;
  gl_Position.xy += a_edge.xy * gl_Position.w;
#if EDGE
  v_cover = a_edge.z;
#endif
}
)";

// Lights are in view space (the camera looks down -z): a key light above and to the
// viewer's left, a weaker fill from the right and below, and an ambient term. The specular
// powers (22 skin, 60 eyes) are products of squarings: exact, and far cheaper than pow()'s
// exp2(log2) on llvmpipe.
const char* kFragment = R"(
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
in float v_shade;
#if EDGE
noperspective in float v_cover;
#endif
uniform sampler2D u_tex;
uniform vec3 u_skin;
uniform vec3 u_mouth;
uniform vec3 u_eye;
out vec4 frag;
float spec_power(float x) {
  float x2 = x * x, x4 = x2 * x2, x8 = x4 * x4, x16 = x8 * x8;
#if MATERIAL == 2
  return x16 * x16 * x16 * x8 * x4;  // x^60
#else
  return x16 * x4 * x2;              // x^22
#endif
}
void main() {
#if MATERIAL == 1
  // Mouth interior: unlit, from a dark red at the lips to black deep inside.
  frag = vec4(u_mouth * v_shade * v_shade, 1.0);
#else
  vec3 n = normalize(v_normal);
  vec3 v = normalize(-v_pos);
  if (dot(n, v) < 0.0) n = -n;  // two-sided: the mesh is open
#if TEXTURED
  vec3 base = texture(u_tex, v_uv).rgb;
#elif MATERIAL == 2
  // Eye: v_shade runs from 0 at the centre of the opening to 1 at the lids: a dark iris and
  // pupil in the middle, a dimmed white around it, a shadow under the lids.
  float r = v_shade;
  vec3 sclera = vec3(0.64, 0.60, 0.57);
  vec3 base = mix(u_eye * 0.35, u_eye, smoothstep(0.14, 0.2, r));
  base = mix(base, sclera, smoothstep(0.42, 0.5, r));
  base = mix(base, sclera * 0.4, smoothstep(0.7, 1.0, r));
#else
  vec3 base = u_skin;
#endif
  float dk = max(dot(n, KEY_DIR), 0.0), df = max(dot(n, FILL_DIR), 0.0);
  vec3 diffuse = AMBIENT + KEY * dk + FILL * df;
#if MATERIAL == 2
  const float strength = 0.35;
#elif TEXTURED
  const float strength = 0.06;
#else
  const float strength = 0.12;
#endif
  float sk = dk > 0.0 ? spec_power(max(dot(n, normalize(KEY_DIR + v)), 0.0)) : 0.0;
  float sf = df > 0.0 ? spec_power(max(dot(n, normalize(FILL_DIR + v)), 0.0)) : 0.0;
  vec3 spec = strength * (KEY * sk + FILL * sf);
#if EDGE
  frag = vec4(clamp(base * diffuse + spec, 0.0, 1.0), v_cover);
#else
  frag = vec4(clamp(base * diffuse + spec, 0.0, 1.0), 1.0);
#endif
#endif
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

constexpr std::size_t kDynamicStride = 8;  // pos 3, normal 3, edge shift 2
constexpr std::size_t kFringeStride = 11;  // pos 3, normal 3, uv 2, edge 3

}  // namespace

FaceRenderer::FaceRenderer(gl::GetProcAddress get, void* user, const std::int32_t* tris, std::size_t n_tris,
                           std::size_t n_points, std::vector<Cap> caps, const Options& opt)
    : opt_(opt), n_points_(n_points), tris_(tris, tris + 3 * n_tris), caps_(std::move(caps)) {
  if (opt.width < 1 || opt.height < 1 || opt.width > 8192 || opt.height > 8192)
    throw std::invalid_argument("image size must be 1..8192 pixels a side, got " + std::to_string(opt.width) + "x" +
                                std::to_string(opt.height));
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
  dynamic_.assign(kDynamicStride * (n_points_ + caps_.size()), 0.0f);
  uv_.assign(2 * n_points_, 0.0f);
  // Boundary edges, their points renumbered locally for the fringe.
  std::vector<std::int32_t> local(n_points_, -1);
  for (const auto& e : boundary_edges(tris_.data(), tris_.size() / 3)) {
    std::array<std::int32_t, 3> le{0, 0, e[2]};
    for (int k = 0; k < 2; ++k) {
      if (local[e[k]] < 0) {
        local[e[k]] = static_cast<std::int32_t>(bverts_.size());
        bverts_.push_back(e[k]);
      }
      le[k] = local[e[k]];
    }
    bedges_.push_back(le);
  }
  boffsets_.assign(3 * bverts_.size(), 0.0f);
  fringe_.assign(6 * kFringeStride * bedges_.size(), 0.0f);
  box_ = {0, 0, opt_.width, opt_.height};
  build_programs();
  build_framebuffers();
  build_buffers();
  gl_.check("renderer set-up");
}

FaceRenderer::Program& FaceRenderer::program(int material, bool textured, bool edge) {
  if (material == 1) textured = edge = false;  // the mouth is never textured, has no fringe
  Program& p = progs_[material][textured ? 1 : 0][edge ? 1 : 0];
  if (p.id) return p;
  const std::string defs = "#version 330 core\n#define MATERIAL " + std::to_string(material) + "\n#define TEXTURED " +
                           (textured ? "1" : "0") + "\n#define EDGE " + (edge ? "1" : "0") + "\n";
  p.id = link_program(gl_, defs + kVertex, defs + kLightsGlsl + kFragment);
  p.view = gl_.GetUniformLocation(p.id, "u_view");
  p.proj = gl_.GetUniformLocation(p.id, "u_proj");
  p.tex = gl_.GetUniformLocation(p.id, "u_tex");
  p.skin = gl_.GetUniformLocation(p.id, "u_skin");
  p.mouth = gl_.GetUniformLocation(p.id, "u_mouth");
  p.eye = gl_.GetUniformLocation(p.id, "u_eye");
  return p;
}

void FaceRenderer::use(Program& p) {
  // Uniforms that a specialisation compiled out have location -1 (ignored by GL).
  gl_.UseProgram(p.id);
  gl_.UniformMatrix4fv(p.view, 1, GL_FALSE, glm::value_ptr(cam_.view));
  gl_.UniformMatrix4fv(p.proj, 1, GL_FALSE, glm::value_ptr(proj_flipped_));
  gl_.Uniform3fv(p.skin, 1, opt_.skin.data());
  gl_.Uniform3fv(p.mouth, 1, opt_.mouth.data());
  gl_.Uniform3fv(p.eye, 1, opt_.eye.data());
  gl_.Uniform1i(p.tex, 0);
}

void FaceRenderer::build_programs() {
  // The untextured ones now (a broken driver fails here, not on the first frame); the
  // textured ones when a texture is set.
  program(0, false, false);
  program(1, false, false);
  program(2, false, false);
  if (opt_.edge_aa) program(0, false, true);
  flat_prog_ = link_program(gl_, kFlatVertex, kFlatFragment);
  flat_size_ = gl_.GetUniformLocation(flat_prog_, "u_size");
  flat_color_ = gl_.GetUniformLocation(flat_prog_, "u_color");
}

void FaceRenderer::build_framebuffers() {
  const int w = opt_.width, h = opt_.height;
  fb_.create(gl_, w, h, opt_.samples);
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
  gl_.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(dynamic_.size() * sizeof(float)), nullptr, GL_DYNAMIC_DRAW);
  const GLsizei ds = kDynamicStride * sizeof(float);
  gl_.VertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, ds, nullptr);
  gl_.EnableVertexAttribArray(0);
  gl_.VertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, ds, reinterpret_cast<void*>(3 * sizeof(float)));
  gl_.EnableVertexAttribArray(1);
  gl_.VertexAttribPointer(4, 2, GL_FLOAT, GL_FALSE, ds, reinterpret_cast<void*>(6 * sizeof(float)));
  gl_.EnableVertexAttribArray(4);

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

  // The fringe: its own interleaved stream, rebuilt each frame (a few hundred vertices).
  gl_.GenVertexArrays(1, &fringe_vao_);
  gl_.BindVertexArray(fringe_vao_);
  gl_.GenBuffers(1, &fringe_vbo_);
  gl_.BindBuffer(GL_ARRAY_BUFFER, fringe_vbo_);
  gl_.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(std::max<std::size_t>(fringe_.size(), 1) * sizeof(float)),
                 nullptr, GL_STREAM_DRAW);
  const GLsizei fs = kFringeStride * sizeof(float);
  const std::size_t fo[] = {0, 3, 6, 8};
  const GLint fn[] = {3, 3, 2, 3};
  const GLuint fl[] = {0, 1, 2, 4};
  for (int k = 0; k < 4; ++k) {
    gl_.VertexAttribPointer(fl[k], fn[k], GL_FLOAT, GL_FALSE, fs, reinterpret_cast<void*>(fo[k] * sizeof(float)));
    gl_.EnableVertexAttribArray(fl[k]);
  }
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
  mean_.assign(points, points + 3 * n_points_);
  cam_ =
      render::fit_camera(points, n_points_, static_cast<float>(opt_.width) / opt_.height, opt_.fovy_deg, opt_.margin);
  // Which way does the winding face? Make the normals point toward the camera on average.
  vertex_normals(points, n_points_, tris_.data(), tris_.size() / 3, 1.0f, normals_.data());
  double z = 0.0;
  for (std::size_t v = 0; v < n_points_; ++v) z += normals_[3 * v + 2];
  normal_sign_ = z < 0.0 ? -1.0f : 1.0f;
  has_camera_ = true;
  filter_dirty_ = true;
}

void FaceRenderer::choose_filter(const glm::mat4& mvp) {
  // Trilinear filtering costs llvmpipe a level of detail per pixel quad; where the texture
  // is magnified everywhere (the usual case: a small texture of the speaker's face), GL uses
  // the magnification filter anyway, and GL_LINEAR as the minification filter gives the same
  // picture for less.
  filter_dirty_ = false;
  float lo[4] = {1e30f, 1e30f, 1e30f, 1e30f}, hi[4] = {-1e30f, -1e30f, -1e30f, -1e30f};
  for (std::size_t v = 0; v < n_points_; ++v) {
    const glm::vec4 c = mvp * glm::vec4(mean_[3 * v], mean_[3 * v + 1], mean_[3 * v + 2], 1.0f);
    const float q[4] = {c.x / c.w * 0.5f * opt_.width, c.y / c.w * 0.5f * opt_.height, uv_[2 * v] * tex_size_[0],
                        uv_[2 * v + 1] * tex_size_[1]};
    for (int k = 0; k < 4; ++k) lo[k] = std::min(lo[k], q[k]), hi[k] = std::max(hi[k], q[k]);
  }
  const float rx = (hi[2] - lo[2]) / std::max(hi[0] - lo[0], 1e-3f),
              ry = (hi[3] - lo[3]) / std::max(hi[1] - lo[1], 1e-3f);
  const bool magnified = rx < 0.75f && ry < 0.75f;  // texels per pixel, with room for foreshortening
  gl_.BindTexture(GL_TEXTURE_2D, tex_);
  gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, magnified ? GL_LINEAR : GL_LINEAR_MIPMAP_LINEAR);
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
  tex_size_ = {tw, th};
  filter_dirty_ = true;
  program(0, true, false);
  program(2, true, false);
  if (opt_.edge_aa) program(0, true, true);
  textured_ = true;
  gl_.check("set_texture");
}

void FaceRenderer::clear_texture() { textured_ = false; }

void FaceRenderer::update_fringe(const float* points, const glm::mat4& mvp) {
  n_fringe_ = 0;
  if (bedges_.empty() || !edge_offsets(points, bverts_, bedges_, mvp, opt_.width, opt_.height, 1.0f, boffsets_.data()))
    return;
  // The mesh's boundary points half a pixel in.
  for (std::size_t i = 0; i < bverts_.size(); ++i) {
    float* d = dynamic_.data() + kDynamicStride * bverts_[i];
    const float* o = boffsets_.data() + 3 * i;
    d[6] = -0.5f * o[2] * o[0];
    d[7] = -0.5f * o[2] * o[1];
  }
  float* f = fringe_.data();
  auto put = [&](std::int32_t local, bool outer) {
    const std::int32_t v = bverts_[local];
    std::copy(points + 3 * v, points + 3 * v + 3, f);
    std::copy(normals_.data() + 3 * v, normals_.data() + 3 * v + 3, f + 3);
    f[6] = uv_[2 * v];
    f[7] = uv_[2 * v + 1];
    // Inner vertex at the pulled-in point (-pull/2 px, coverage 0.5 + pull/2), outer half a
    // pixel out (coverage 0): the ramp is 0.5 - t at distance t from the true edge.
    const float* o = boffsets_.data() + 3 * local;
    const float k = outer ? 0.5f : -0.5f * o[2];
    f[8] = k * o[0];
    f[9] = k * o[1];
    f[10] = outer ? 0.0f : 0.5f + 0.5f * o[2];
    f += kFringeStride;
  };
  for (const auto& e : bedges_) {  // the quad a, b, b', a' as two triangles
    put(e[0], false), put(e[1], false), put(e[1], true);
    put(e[0], false), put(e[1], true), put(e[0], true);
  }
  n_fringe_ = 6 * bedges_.size();
}

void FaceRenderer::face_box(const float* points, const glm::mat4& mvp) {
  // The face's pixels (and a margin for the fringe and rounding), for MSAA's clear and resolve.
  float lo[2] = {1e30f, 1e30f}, hi[2] = {-1e30f, -1e30f};
  bool ok = true;
  auto add = [&](const float* p) {
    const glm::vec4 c = mvp * glm::vec4(p[0], p[1], p[2], 1.0f);
    if (!(c.w > 1e-6f)) {
      ok = false;
      return;
    }
    const float x = (c.x / c.w + 1.0f) * 0.5f * opt_.width, y = (c.y / c.w + 1.0f) * 0.5f * opt_.height;
    if (!(std::abs(x) < 1e6f && std::abs(y) < 1e6f)) {  // also false for NaN
      ok = false;
      return;
    }
    lo[0] = std::min(lo[0], x), hi[0] = std::max(hi[0], x);
    lo[1] = std::min(lo[1], y), hi[1] = std::max(hi[1], y);
  };
  for (std::size_t v = 0; v < n_points_ && ok; ++v) add(points + 3 * v);
  for (std::size_t k = 0; k < caps_.size() && ok; ++k) add(apex_.data() + 3 * k);
  if (!ok) {
    box_ = {0, 0, opt_.width, opt_.height};
    return;
  }
  const int m = 3;
  const int x0 = std::clamp(static_cast<int>(std::floor(lo[0])) - m, 0, opt_.width);
  const int y0 = std::clamp(static_cast<int>(std::floor(lo[1])) - m, 0, opt_.height);
  const int x1 = std::clamp(static_cast<int>(std::ceil(hi[0])) + m, 0, opt_.width);
  const int y1 = std::clamp(static_cast<int>(std::ceil(hi[1])) + m, 0, opt_.height);
  box_ = {x0, y0, std::max(x1 - x0, 0), std::max(y1 - y0, 0)};
}

void FaceRenderer::render(const float* points, std::uint8_t* out) {
  if (released_) throw std::runtime_error("the renderer was released");
  if (!has_camera_) fit_camera(points);
  vertex_normals(points, n_points_, tris_.data(), tris_.size() / 3, normal_sign_, normals_.data());
  cap_apexes(points, caps_, apex_.data());
  float* d = dynamic_.data();
  for (std::size_t v = 0; v < n_points_; ++v, d += kDynamicStride) {
    d[0] = points[3 * v], d[1] = points[3 * v + 1], d[2] = points[3 * v + 2];
    d[3] = normals_[3 * v], d[4] = normals_[3 * v + 1], d[5] = normals_[3 * v + 2];
    d[6] = d[7] = 0.0f;  // update_fringe shifts the boundary points
  }
  for (std::size_t k = 0; k < caps_.size(); ++k, d += kDynamicStride) {
    d[0] = apex_[3 * k], d[1] = apex_[3 * k + 1], d[2] = apex_[3 * k + 2];
    d[3] = 0.0f, d[4] = 0.0f, d[5] = 1.0f;
  }
  // Flip y in clip space: the first row glReadPixels returns is then the top of the image.
  proj_flipped_ = glm::scale(glm::mat4(1.0f), glm::vec3(1.0f, -1.0f, 1.0f)) * cam_.proj;
  const glm::mat4 mvp = proj_flipped_ * cam_.view;
  if (opt_.edge_aa) update_fringe(points, mvp);

  // MSAA pays per sample for the clear, the depth test and the resolve: confine it to the face.
  if (fb_.samples) face_box(points, mvp);
  gl_.BindFramebuffer(GL_FRAMEBUFFER, fb_.samples ? fb_.fbo_ms : fb_.fbo);
  gl_.Viewport(0, 0, opt_.width, opt_.height);
  gl_.ClearColor(opt_.background[0], opt_.background[1], opt_.background[2], 1.0f);
  gl_.Enable(GL_DEPTH_TEST);
  gl_.DepthMask(GL_TRUE);
  gl_.DepthFunc(GL_LESS);
  gl_.Disable(GL_CULL_FACE);
  gl_.Disable(GL_BLEND);
  if (fb_.samples) {
    gl_.Enable(GL_SCISSOR_TEST);
    gl_.Scissor(box_[0], box_[1], box_[2], box_[3]);
  }
  gl_.Clear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  if (textured_) {
    gl_.ActiveTexture(GL_TEXTURE0);
    gl_.BindTexture(GL_TEXTURE_2D, tex_);
    if (filter_dirty_) choose_filter(mvp);
  }

  gl_.BindVertexArray(vao_);
  gl_.BindBuffer(GL_ARRAY_BUFFER, vbo_dynamic_);
  // Orphan the buffer (a fresh one if the driver still reads the last), then fill it.
  gl_.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(dynamic_.size() * sizeof(float)), dynamic_.data(),
                 GL_STREAM_DRAW);
  use(program(0, textured_, false));
  gl_.DrawElements(GL_TRIANGLES, static_cast<GLsizei>(n_skin_idx_), GL_UNSIGNED_INT, nullptr);
  for (std::size_t k = 0; k < caps_.size(); ++k) {
    use(program(caps_[k].material, textured_, false));
    gl_.DrawElements(GL_TRIANGLES, static_cast<GLsizei>(cap_count_[k]), GL_UNSIGNED_INT,
                     reinterpret_cast<void*>(cap_first_[k] * sizeof(std::uint32_t)));
  }
  if (n_fringe_) {
    // Last, over whatever lies outside each boundary edge, without writing depth.
    gl_.BindVertexArray(fringe_vao_);
    gl_.BindBuffer(GL_ARRAY_BUFFER, fringe_vbo_);
    gl_.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(n_fringe_ * kFringeStride * sizeof(float)), fringe_.data(),
                   GL_STREAM_DRAW);
    use(program(0, textured_, true));
    gl_.Enable(GL_BLEND);
    gl_.BlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    gl_.DepthMask(GL_FALSE);
    gl_.DepthFunc(GL_LEQUAL);
    gl_.DrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(n_fringe_));
    gl_.Disable(GL_BLEND);
    gl_.DepthMask(GL_TRUE);
  }
  gl_.BindVertexArray(0);
  if (fb_.samples) gl_.Disable(GL_SCISSOR_TEST);
  resolve_and_read(out);
  gl_.check("render");
}

void FaceRenderer::draw_flat(const float* xy, std::size_t n_tris, const std::array<float, 3>& rgb, std::uint8_t* out) {
  if (released_) throw std::runtime_error("the renderer was released");
  box_ = {0, 0, opt_.width, opt_.height};
  gl_.BindFramebuffer(GL_FRAMEBUFFER, fb_.samples ? fb_.fbo_ms : fb_.fbo);
  gl_.Viewport(0, 0, opt_.width, opt_.height);
  gl_.ClearColor(opt_.background[0], opt_.background[1], opt_.background[2], 1.0f);
  gl_.Disable(GL_SCISSOR_TEST);
  gl_.Disable(GL_BLEND);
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
  if (fb_.samples) {
    // Outside the box the picture is the background: clear the resolved image, resolve the box.
    gl_.BindFramebuffer(GL_FRAMEBUFFER, fb_.fbo);
    gl_.ClearColor(opt_.background[0], opt_.background[1], opt_.background[2], 1.0f);
    gl_.Clear(GL_COLOR_BUFFER_BIT);
    const auto [x, y, w, h] = box_;
    if (w > 0 && h > 0) {
      gl_.BindFramebuffer(GL_READ_FRAMEBUFFER, fb_.fbo_ms);
      gl_.BindFramebuffer(GL_DRAW_FRAMEBUFFER, fb_.fbo);
      gl_.BlitFramebuffer(x, y, x + w, y + h, x, y, x + w, y + h, GL_COLOR_BUFFER_BIT, GL_NEAREST);
    }
  }
  if (out) fb_.read(gl_, opt_.width, opt_.height, out);
  gl_.BindFramebuffer(GL_FRAMEBUFFER, 0);
}

void FaceRenderer::present(int fb_width, int fb_height) {
  if (released_) throw std::runtime_error("the renderer was released");
  fb_.present(gl_, opt_.width, opt_.height, fb_width, fb_height);
  gl_.check("present");
}

void FaceRenderer::release() {
  if (released_) return;
  released_ = true;
  for (auto& m : progs_)
    for (auto& t : m)
      for (Program& p : t)
        if (p.id) gl_.DeleteProgram(p.id);
  gl_.DeleteProgram(flat_prog_);
  GLuint bufs[] = {vbo_dynamic_, vbo_static_, ebo_, flat_vbo_, fringe_vbo_};
  gl_.DeleteBuffers(5, bufs);
  GLuint vaos[] = {vao_, flat_vao_, fringe_vao_};
  gl_.DeleteVertexArrays(3, vaos);
  fb_.release(gl_);
  if (tex_) gl_.DeleteTextures(1, &tex_);
  gl_.GetError();
}

}  // namespace thinkhead::render
