// A small CPU rasteriser for the head renderer's many tiny lit triangles (the skin, the lashes),
// drawn into the frame GL has drawn and read back (colour, and depth over a box).
//
// llvmpipe spends about 5,400 instructions on each of the skin's tiny triangles (median 14 pixels)
// in set-up, binning and per-block work; this does the same triangles with the same vertex
// lighting and fragment colour as the GL programs (head_renderer.cpp, kVertex and kFragment for
// KIND 0, 2 and 3) in about half (docs/rendering.md, "The skin on the CPU"). What it replicates
// of GL:
//   - the vertex stage: clip = proj * view * p, window x, y = (ndc + 1) / 2 * size, z = (ndc.z + 1) / 2;
//     triangles with a vertex at or behind the eye (w <= 0) are skipped (the head's camera never
//     has one), fragments outside 0 <= z <= 1 are dropped (the near and far planes);
//   - llvmpipe's coverage: vertices snapped to 1/256 pixel, pixel centres at half-integers, a
//     top-left fill rule (rows counted as GL's, the first row on top as the head renderer reads
//     them), so that a shared edge's pixels are drawn once; facing from the snapped area, front
//     clockwise in window coordinates (the head renderer's FrontFace(GL_CW));
//   - the depth test GL_LESS against 24-bit depth as glReadPixels(GL_DEPTH_STENCIL,
//     GL_UNSIGNED_INT_24_8) gives it (z24 << 8, the stencil 0), z rounded to 24 bits;
//   - colours rounded to 8 bits (c * 255 to nearest); translucent meshes blended
//     src * alpha + dst * (1 - alpha) without writing depth.
// Interpolation is affine in screen space: over a triangle of a few pixels on a head half a metre
// away, w changes by about a thousandth, so the perspective correction moves uv and the light by
// less than a thousandth of their change across the triangle.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

namespace thinkhead::render::soft {

// The read-back frame (RGB, rows as GL's: the head renderer's first row on top) and the depth of a
// box of it, [x0, x1) x [y0, y1), rows of x1 - x0 values.
struct Frame {
  std::uint8_t* rgb = nullptr;
  int width = 0, height = 0;
  std::uint32_t* depth = nullptr;
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};

// One mip level of a texture (rows top first, v down; four bytes a texel: r, g, b, unused),
// sampled at its nearest texel or bilinearly, clamped to the edge.
struct Texture {
  const std::uint8_t* rgbx = nullptr;
  int width = 0, height = 0;
  bool nearest = true;
};

// What the GL programs' uniforms give: kind 0 (textured if `texture`), 2 lit with `color`, 3 unlit.
struct Shading {
  int kind = 2;
  const Texture* texture = nullptr;
  std::array<float, 3> color{0.8f, 0.8f, 0.8f};
  float specular = 0.1f, alpha = 1.0f;
  bool cull = false;
};

// A pixel box [x0, x1) x [y0, y1); empty when x0 >= x1 or y0 >= y1.
struct Box {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool empty() const { return x0 >= x1 || y0 >= y1; }
  void merge(const Box& b);
};

// One mesh's vertices through the vertex stage, kept between frames for their storage.
class Mesh {
 public:
  // Transform n vertices (xyz) for an image of width x height; returns the box of pixels the
  // vertices in front of the eye fall in (clamped to the image).
  Box project(const glm::mat4& view, const glm::mat4& proj, const float* positions, std::size_t n, int width,
              int height);
  // Draw triangles over the projected vertices (normals: n x 3; uv: n x 2 or null) into the frame.
  void draw(Frame& f, const float* normals, const float* uv, const std::int32_t* tris, std::size_t n_tris,
            const Shading& s);

 private:
  const glm::vec4& light(std::size_t i, const float* normals, float specular);

  glm::mat3 normal_view_{1.0f};
  struct Snap {
    std::int32_t x, y;  // window x - 1/2, y - 1/2 in 1/256 pixel (pixel centres on multiples of 256)
  };
  std::vector<glm::vec4> win_;  // x, y, z in window coordinates; w of clip space
  std::vector<Snap> snap_;
  std::vector<glm::vec3> eye_;    // view-space positions (for the lighting)
  std::vector<glm::vec4> light_;  // the vertex stage's v_light, made when first needed in a draw
  std::vector<std::uint32_t> lit_;
  std::uint32_t stamp_ = 0;
};

}  // namespace thinkhead::render::soft
