// Per-frame geometry of the face: vertex normals, the caps that close the mouth and eye
// holes, and the camera that frames the face. Plain C++17 (GLM), no GL, no Python.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

namespace thinkhead::render {

// Area-weighted vertex normals of the triangle mesh (unit length; zero for unused points).
// `sign` (+1 or -1) is applied to every face normal, so either winding can face outward.
void vertex_normals(const float* points, std::size_t n_points, const std::int32_t* tris, std::size_t n_tris, float sign,
                    float* normals_out);

// A hole of the mesh closed by a cone: the loop's points joined to an apex set back from the
// loop's centroid by `depth` (millimetres, along -z: into the head).
struct Cap {
  std::vector<std::int32_t> loop;
  int material;  // 1 = mouth interior, 2 = eye
  float depth;
};

// Where the caps' apexes are for these points: one xyz per cap.
void cap_apexes(const float* points, const std::vector<Cap>& caps, float* apex_out);

// The mesh's boundary edges (used by one triangle only: the outline and the mouth and eye
// holes), each as (a, b, c): the edge a-b and the third point c of its triangle, which tells
// the side the surface lies on.
std::vector<std::array<std::int32_t, 3>> boundary_edges(const std::int32_t* tris, std::size_t n_tris);

// Screen-space outward offsets of boundary points for edge anti-aliasing: `verts` are the
// boundary points, `edges` index into them (i, j, and the third point of the triangle as a
// point index). Points are projected by `mvp` (clip space) onto a width x height viewport;
// each boundary point gets (x, y, pull): a vector (NDC units) of length about `px` pixels
// pointing away from the surface (the sum of its edges' outward normals, mitred up to 1.25x
// so the fringe keeps its width), and how much of the half-pixel pull-in it takes (1 along
// smooth edges, falling to 0 at sharp corners such as the ends of a slit). Returns false
// (offsets all zero) if a point is not finite or behind the camera.
bool edge_offsets(const float* points, const std::vector<std::int32_t>& verts,
                  const std::vector<std::array<std::int32_t, 3>>& edges, const glm::mat4& mvp, int width, int height,
                  float px, float* offsets_out);

// A perspective camera on the +z side looking down -z at the face.
struct Camera {
  glm::mat4 view{1.0f}, proj{1.0f};
  glm::vec3 eye{0.0f};
};

// Frames the bounding box of `points` with `margin` (1.15 = 15% around it) at the given
// aspect (width / height) and vertical field of view (degrees).
Camera fit_camera(const float* points, std::size_t n_points, float aspect, float fovy_deg = 24.0f,
                  float margin = 1.12f);

}  // namespace thinkhead::render
