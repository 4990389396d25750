// The head renderer: several triangle meshes, each with a material of its own, drawn into one
// offscreen framebuffer object and read back top row first (as FaceRenderer does).
//
// Materials (`MaterialKind`):
//   skin    - lit by the two lights (per vertex); an RGB texture sampled at per-vertex uv if set,
//             else the material's colour;
//   eye     - sclera, iris and pupil shaded from the eyeball's centre and gaze axis (per frame,
//             set_eye), with a sharp corneal highlight of the key light;
//   shaded  - one colour, lit per vertex, with the material's specular strength (teeth, tongue);
//   unlit   - one colour, no lighting (the dark oral cavity);
// and any material may be translucent (alpha < 1: the lashes), drawn after the opaque meshes
// with blending and without writing depth.
//
// The camera is the caller's (view and projection matrices); vertex normals are recomputed
// per frame from each mesh's new vertices. The caller owns the GL context and must make it
// current around every call, including release(); the destructor makes no GL calls.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "gl_table.h"
#include "offscreen.h"
#include "soft_raster.h"

namespace thinkhead::render {

enum class MaterialKind : int { skin = 0, eye = 1, shaded = 2, unlit = 3 };

struct Material {
  MaterialKind kind = MaterialKind::shaded;
  std::array<float, 3> color{0.8f, 0.8f, 0.8f};
  float specular = 0.1f;  // strength of the highlights
  float alpha = 1.0f;     // < 1: translucent, drawn last without depth writes
  bool cull = false;      // skip the triangles facing away (closed meshes, wound counter-clockwise outward)
};

// The eye's shading: the iris and pupil are discs about the gaze axis through the centre.
struct EyeShape {
  std::array<float, 3> centre{0.0f, 0.0f, 0.0f};
  std::array<float, 3> gaze{0.0f, 0.0f, 1.0f};    // unit
  float iris_radius = 6.0f, pupil_radius = 2.5f;  // mm, measured across the gaze axis
  std::array<float, 3> iris{0.30f, 0.22f, 0.14f}, pupil{0.02f, 0.02f, 0.02f};
};

class HeadRenderer {
 public:
  HeadRenderer(gl::GetProcAddress get, void* user, int width, int height, int samples,
               const std::array<float, 3>& background);
  HeadRenderer(const HeadRenderer&) = delete;
  HeadRenderer& operator=(const HeadRenderer&) = delete;

  // A mesh of n_vertices with triangles over them and uv (n_vertices x 2, or null); its index.
  std::size_t add_mesh(const std::int32_t* tris, std::size_t n_tris, std::size_t n_vertices, const float* uv,
                       const Material& material);
  // The triangles a mesh's vertex normals are computed from, when not the drawn ones (a level of
  // detail draws fewer triangles over the same vertices, shaded as the full mesh).
  void set_normal_triangles(std::size_t mesh, const std::int32_t* tris, std::size_t n_tris);
  void set_texture(const std::uint8_t* rgb, int tex_width, int tex_height);
  // Sample only this mipmap level, bilinearly or (nearest) its nearest texel, cheaper still;
  // -1: trilinear over all levels.
  void set_texture_level(int level, bool nearest = false);
  void set_eye(std::size_t mesh, const EyeShape& eye);
  void set_visible(std::size_t mesh, bool visible);
  // Draw only the mesh's first n triangles (n >= its count: all of them, the default): a caller that
  // ordered them seen-first leaves out the rest where it knows they are hidden.
  void set_draw_count(std::size_t mesh, std::size_t n);
  // Column-major 4x4 (GLM); the projection is flipped in y here for a top-row-first read-back.
  void set_camera(const glm::mat4& view, const glm::mat4& proj);
  // New vertices (n_vertices x 3) of one mesh for the next frame; the same as the last (bit for
  // bit) cost a comparison only.
  void set_vertices(std::size_t mesh, const float* vertices);
  // Draw every visible mesh; read the image (height x width x 3 RGB) into `out` if not null.
  void render(std::uint8_t* out);
  // With ids on, render() draws the opaque meshes unlit with each triangle's number as its colour
  // (R: the mesh's index + 1, G and B: the triangle's index in the mesh, low byte first; 0 where
  // nothing is drawn): which triangles are seen at a pose. The translucent meshes are left out.
  void set_ids(bool on) { ids_ = on; }
  // On: render() with a read-back, no MSAA and no ids draws this opaque mesh (skin, shaded or
  // unlit) on the CPU (soft_raster.h) into the frame GL drew the others into, and the translucent
  // meshes after it; GL draws it otherwise (render_only, samples > 0, set_ids, a trilinear texture).
  void set_software(std::size_t mesh, bool on);
  bool software(std::size_t mesh) const { return meshes_.at(mesh).soft; }
  void present(int fb_width, int fb_height);
  void release();

  std::size_t n_meshes() const { return meshes_.size(); }
  std::size_t n_vertices(std::size_t mesh) const { return meshes_.at(mesh).n_vertices; }
  int width() const { return width_; }
  int height() const { return height_; }
  int samples() const { return fb_.samples; }
  std::string gl_version() const { return version_; }
  std::string gl_renderer() const { return renderer_; }

 private:
  struct Mesh {
    std::vector<std::int32_t> tris;
    std::vector<std::int32_t> normal_tris;  // empty: the normals come from `tris`
    std::size_t n_vertices = 0;
    Material material;
    EyeShape eye;
    std::size_t draw_count = 0;  // triangles drawn, the first of `tris`
    bool visible = true, has_vertices = false, textured = false, dirty = false;
    std::vector<float> dynamic;  // position xyz, normal xyz
    std::vector<float> normals;
    std::vector<float> positions;  // the last vertices set, to skip a frame's unchanged meshes
    std::vector<float> uv;         // textured meshes' uv, for the CPU
    GLuint vao = 0, vbo_dynamic = 0, vbo_uv = 0, ebo = 0;
    bool short_index = false;
    bool soft = false;  // set_software
    soft::Mesh cpu;
  };
  struct Program {
    GLuint id = 0;
    GLint view = -1, proj = -1, tex = -1, color = -1, specular = -1, alpha = -1;
    GLint mesh = -1;
    GLint eye_centre = -1, eye_gaze = -1, iris_radius = -1, pupil_radius = -1, iris = -1, pupil = -1;
  };
  Program& program(int kind, bool textured);
  void draw(Mesh& m, int index);
  bool software_frame() const;
  void draw_software(std::uint8_t* out);

  gl::Table gl_;
  int width_, height_;
  std::array<float, 3> background_;
  std::vector<Mesh> meshes_;
  Program progs_[5][2];  // per MaterialKind, and 4: the triangle numbers (set_ids)
  glm::mat4 view_{1.0f}, proj_flipped_{1.0f};
  bool released_ = false, ids_ = false;
  Framebuffers fb_;
  GLuint tex_ = 0;
  bool tex_mipmaps_ = false;  // made on demand: level 0 alone needs none
  // The texture's level sampled, for the CPU (read from GL when first needed after a change).
  std::vector<std::uint8_t> tex_level_rgba_;
  int tex_width_ = 0, tex_height_ = 0, tex_level_ = 0;
  bool tex_nearest_ = false, tex_level_stale_ = true;
  std::vector<std::uint32_t> depth_;  // draw_software's depth box
  std::string version_, renderer_;
};

}  // namespace thinkhead::render
