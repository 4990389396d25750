// The face renderer: a deforming triangle mesh drawn with per-vertex normals recomputed each
// frame, two-light per-pixel Blinn-Phong shading (or an RGB texture modulated by the lighting),
// dark caps in the mouth and eye holes, into an offscreen framebuffer object that is read back
// top row first (the projection is flipped, so no row flip is needed).
//
// Anti-aliasing: the only hard edges of the picture are the mesh's boundary loops (the outline
// against the background, the lips against the mouth, the lids against the eyes); the rest is
// smoothly shaded. `edge_aa` draws a fringe about a pixel wide outside every boundary edge,
// shaded like the skin and blended by its analytic coverage, which costs a few hundred thin
// triangles instead of MSAA's per-sample depth, clear and resolve (4x or more slower on
// llvmpipe). MSAA (`samples`) remains available; it is confined to the face's bounding box.
//
// Each material (skin, mouth, eye) x texturing is its own shader program, specialised at
// compile time (llvmpipe runs every side of a branch, uniform or not).
//
// The caller owns the GL context and must make it current around every call, including
// release(); the destructor makes no GL calls (the context may already be gone).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "face_mesh.h"
#include "gl_table.h"
#include "offscreen.h"

namespace thinkhead::render {

struct Options {
  int width = 640, height = 480;
  int samples = 0;      // MSAA samples; clamped to GL_MAX_SAMPLES, <= 1 for none
  bool edge_aa = true;  // analytic anti-aliasing of the boundary edges (see above)
  std::array<float, 3> background{0.10f, 0.11f, 0.13f};
  std::array<float, 3> skin{0.86f, 0.64f, 0.53f};
  std::array<float, 3> mouth{0.33f, 0.07f, 0.08f};
  std::array<float, 3> eye{0.30f, 0.20f, 0.14f};  // iris
  float fovy_deg = 24.0f, margin = 1.12f;
};

class FaceRenderer {
 public:
  FaceRenderer(gl::GetProcAddress get, void* user, const std::int32_t* tris, std::size_t n_tris, std::size_t n_points,
               std::vector<Cap> caps, const Options& opt);
  FaceRenderer(const FaceRenderer&) = delete;
  FaceRenderer& operator=(const FaceRenderer&) = delete;

  // Frame the face: the camera fits these points' bounding box; also fixes which way the
  // triangles' winding faces (the normals point toward the camera on average).
  void fit_camera(const float* points);
  bool has_camera() const { return has_camera_; }

  // An RGB texture (rows top first) and per-point uv (u right, v down, in [0, 1]).
  void set_texture(const std::uint8_t* rgb, int tex_width, int tex_height, const float* uv);
  void clear_texture();

  // Draw one frame of `points` (n_points x 3, float32); read the image (height x width x 3
  // RGB, top row first) into `out` if it is not null.
  void render(const float* points, std::uint8_t* out);

  // Debug/test scene: clear to the background and draw flat triangles of one colour, given
  // in pixel coordinates (x right, y down from the top-left corner), no depth, no lighting.
  void draw_flat(const float* xy, std::size_t n_tris, const std::array<float, 3>& rgb, std::uint8_t* out);

  // Copy the last frame to the default framebuffer (a window's back buffer) of that size.
  void present(int fb_width, int fb_height);

  // Delete the GL objects (the context must be current). Idempotent.
  void release();

  int width() const { return opt_.width; }
  int height() const { return opt_.height; }
  int samples() const { return fb_.samples; }
  bool edge_aa() const { return opt_.edge_aa; }
  std::size_t n_points() const { return n_points_; }
  const Camera& camera() const { return cam_; }
  std::string gl_version() const { return version_; }
  std::string gl_renderer() const { return renderer_; }

 private:
  struct Program {
    GLuint id = 0;
    GLint view = -1, proj = -1, tex = -1, skin = -1, mouth = -1, eye = -1;
  };
  Program& program(int material, bool textured, bool edge);
  void use(Program& p);
  void build_programs();
  void build_fringe();
  void update_fringe(const float* points, const glm::mat4& mvp);
  void face_box(const float* points, const glm::mat4& mvp);
  void choose_filter(const glm::mat4& mvp);
  void build_framebuffers();
  void build_buffers();
  void resolve_and_read(std::uint8_t* out);

  gl::Table gl_;
  Options opt_;
  std::size_t n_points_;
  std::vector<std::int32_t> tris_;
  std::vector<Cap> caps_;
  std::size_t n_skin_idx_ = 0, n_cap_idx_ = 0;
  std::vector<std::size_t> cap_first_, cap_count_;
  std::vector<float> dynamic_;  // per vertex: position xyz, normal xyz
  std::vector<float> normals_;
  std::vector<float> apex_;
  std::vector<float> uv_;
  std::vector<float> mean_;  // the points the camera frames
  std::array<int, 2> tex_size_{0, 0};
  bool filter_dirty_ = false;
  // Edge anti-aliasing: boundary points, edges (local i, local j, third point), per-frame offsets
  // and the fringe's vertices (pos, normal, uv, NDC offset, coverage).
  std::vector<std::int32_t> bverts_;
  std::vector<std::array<std::int32_t, 3>> bedges_;
  std::vector<float> boffsets_, fringe_;
  std::size_t n_fringe_ = 0;
  std::array<int, 4> box_{0, 0, 0, 0};  // the face's pixels (x, y, w, h) for MSAA
  bool has_camera_ = false, textured_ = false, released_ = false;
  float normal_sign_ = 1.0f;
  Camera cam_;
  std::string version_, renderer_;

  Program progs_[3][2][2];  // [material][textured][edge]
  glm::mat4 proj_flipped_{1.0f};
  GLuint flat_prog_ = 0;
  GLuint vao_ = 0, vbo_dynamic_ = 0, vbo_static_ = 0, ebo_ = 0;
  GLuint flat_vao_ = 0, flat_vbo_ = 0, fringe_vao_ = 0, fringe_vbo_ = 0;
  Framebuffers fb_;
  GLuint tex_ = 0;
  GLint flat_size_ = -1, flat_color_ = -1;
};

}  // namespace thinkhead::render
