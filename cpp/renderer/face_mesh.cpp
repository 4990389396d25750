#include "face_mesh.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <glm/gtc/matrix_transform.hpp>

namespace thinkhead::render {

void vertex_normals(const float* points, std::size_t n_points, const std::int32_t* tris,
                    std::size_t n_tris, float sign, float* normals_out) {
  std::fill(normals_out, normals_out + 3 * n_points, 0.0f);
  auto P = [&](std::int32_t i) { return glm::vec3(points[3 * i], points[3 * i + 1], points[3 * i + 2]); };
  for (std::size_t t = 0; t < n_tris; ++t) {
    const std::int32_t a = tris[3 * t], b = tris[3 * t + 1], c = tris[3 * t + 2];
    // The cross product's length is twice the area: area weighting for free.
    const glm::vec3 n = sign * glm::cross(P(b) - P(a), P(c) - P(a));
    for (std::int32_t v : {a, b, c}) {
      normals_out[3 * v] += n.x;
      normals_out[3 * v + 1] += n.y;
      normals_out[3 * v + 2] += n.z;
    }
  }
  for (std::size_t v = 0; v < n_points; ++v) {
    float* n = normals_out + 3 * v;
    const float len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (len > 0.0f) {
      n[0] /= len;
      n[1] /= len;
      n[2] /= len;
    }
  }
}

void cap_apexes(const float* points, const std::vector<Cap>& caps, float* apex_out) {
  for (std::size_t k = 0; k < caps.size(); ++k) {
    glm::vec3 c(0.0f);
    for (std::int32_t i : caps[k].loop) c += glm::vec3(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
    c /= static_cast<float>(caps[k].loop.size());
    c.z -= caps[k].depth;
    apex_out[3 * k] = c.x;
    apex_out[3 * k + 1] = c.y;
    apex_out[3 * k + 2] = c.z;
  }
}

Camera fit_camera(const float* points, std::size_t n_points, float aspect, float fovy_deg, float margin) {
  if (n_points == 0) throw std::invalid_argument("fit_camera: no points");
  glm::vec3 lo(points[0], points[1], points[2]), hi = lo;
  for (std::size_t i = 0; i < n_points; ++i) {
    const glm::vec3 p(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      throw std::invalid_argument("fit_camera: points are not finite");
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  const glm::vec3 centre = 0.5f * (lo + hi), half = 0.5f * (hi - lo);
  const float ty = std::tan(glm::radians(fovy_deg) * 0.5f), tx = ty * aspect;
  const float extent = std::max({half.x * margin / tx, half.y * margin / ty, 1e-3f});
  // The box's front face (z = hi.z) must fit; the camera sits `extent` in front of it.
  const float dist = half.z + extent;
  Camera cam;
  cam.eye = centre + glm::vec3(0.0f, 0.0f, dist);
  cam.view = glm::lookAt(cam.eye, centre, glm::vec3(0.0f, 1.0f, 0.0f));
  const float depth = std::max(2.0f * half.z, 1.0f);
  const float znear = std::max(extent * 0.25f, dist - 3.0f * depth);
  const float zfar = dist + 3.0f * depth;
  cam.proj = glm::perspective(glm::radians(fovy_deg), aspect, znear, zfar);
  return cam;
}

}  // namespace thinkhead::render
