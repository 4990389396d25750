#include "face_mesh.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <glm/gtc/matrix_transform.hpp>

namespace thinkhead::render {

void vertex_normals(const float* points, std::size_t n_points, const std::int32_t* tris, std::size_t n_tris, float sign,
                    float* normals_out) {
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

namespace thinkhead::render {

std::vector<std::array<std::int32_t, 3>> boundary_edges(const std::int32_t* tris, std::size_t n_tris) {
  // Sort the undirected edges; an edge that occurs once is on the boundary.
  struct E {
    std::int32_t lo, hi, a, b, c;
  };
  std::vector<E> es;
  es.reserve(3 * n_tris);
  for (std::size_t t = 0; t < n_tris; ++t)
    for (int k = 0; k < 3; ++k) {
      const std::int32_t a = tris[3 * t + k], b = tris[3 * t + (k + 1) % 3], c = tris[3 * t + (k + 2) % 3];
      es.push_back(E{std::min(a, b), std::max(a, b), a, b, c});
    }
  std::sort(es.begin(), es.end(), [](const E& x, const E& y) { return x.lo != y.lo ? x.lo < y.lo : x.hi < y.hi; });
  std::vector<std::array<std::int32_t, 3>> out;
  for (std::size_t i = 0; i < es.size();) {
    std::size_t j = i + 1;
    while (j < es.size() && es[j].lo == es[i].lo && es[j].hi == es[i].hi) ++j;
    if (j - i == 1 && es[i].a != es[i].b) out.push_back({es[i].a, es[i].b, es[i].c});
    i = j;
  }
  return out;
}

bool edge_offsets(const float* points, const std::vector<std::int32_t>& verts,
                  const std::vector<std::array<std::int32_t, 3>>& edges, const glm::mat4& mvp, int width, int height,
                  float px, float* offsets_out) {
  const std::size_t nv = verts.size();
  std::fill(offsets_out, offsets_out + 3 * nv, 0.0f);
  const float hw = 0.5f * static_cast<float>(width), hh = 0.5f * static_cast<float>(height);
  auto screen = [&](std::int32_t i, glm::vec2& s) {
    const glm::vec4 c = mvp * glm::vec4(points[3 * i], points[3 * i + 1], points[3 * i + 2], 1.0f);
    if (!(c.w > 1e-6f) || !std::isfinite(c.x) || !std::isfinite(c.y) || !std::isfinite(c.w)) return false;
    s = glm::vec2(c.x / c.w * hw, c.y / c.w * hh);
    return std::isfinite(s.x) && std::isfinite(s.y) && std::abs(s.x) < 1e6f && std::abs(s.y) < 1e6f;
  };
  std::vector<glm::vec2> sv(nv), sum(nv, glm::vec2(0.0f));
  std::vector<glm::vec2> normals(edges.size());
  for (std::size_t v = 0; v < nv; ++v)
    if (!screen(verts[v], sv[v])) return false;
  for (std::size_t k = 0; k < edges.size(); ++k) {
    const auto& e = edges[k];
    glm::vec2 sc;
    if (!screen(e[2], sc)) return false;
    const glm::vec2 sa = sv[e[0]], d = sv[e[1]] - sa;
    const float len = std::sqrt(d.x * d.x + d.y * d.y);
    glm::vec2 n(0.0f);
    if (len > 1e-6f) {
      n = glm::vec2(d.y, -d.x) / len;
      if (glm::dot(n, sc - sa) > 0.0f) n = -n;  // away from the triangle
    }
    normals[k] = n;
    sum[e[0]] += n;
    sum[e[1]] += n;
  }
  // Mitre: the offset's component along each incident edge normal should be px.
  std::vector<float> min_dot(nv, 1.0f);
  std::vector<glm::vec2> dir(nv, glm::vec2(0.0f));
  for (std::size_t v = 0; v < nv; ++v) {
    const float l = std::sqrt(sum[v].x * sum[v].x + sum[v].y * sum[v].y);
    if (l > 1e-6f) dir[v] = sum[v] / l;
  }
  for (std::size_t k = 0; k < edges.size(); ++k)
    for (int end = 0; end < 2; ++end) {
      const std::int32_t v = edges[k][end];
      min_dot[v] = std::min(min_dot[v], glm::dot(dir[v], normals[k]));
    }
  for (std::size_t v = 0; v < nv; ++v) {
    const float scale = px / std::max(min_dot[v], 0.8f);
    offsets_out[3 * v] = dir[v].x * scale / hw;  // back to NDC units
    offsets_out[3 * v + 1] = dir[v].y * scale / hh;
    // Sharp corners (a slit's ends) are not pulled in: that would open the slit wider.
    const float t = std::clamp((min_dot[v] - 0.3f) / 0.4f, 0.0f, 1.0f);
    offsets_out[3 * v + 2] = t * t * (3.0f - 2.0f * t);
  }
  return true;
}

}  // namespace thinkhead::render
