#include "soft_raster.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace thinkhead::render::soft {
namespace {

// offscreen.cpp's kLightsGlsl, in C++ (the GLSL constant-folds them in float as here).
const glm::vec3 kKeyDir = glm::normalize(glm::vec3(-0.45f, 0.55f, 1.0f));
const glm::vec3 kFillDir = glm::normalize(glm::vec3(0.7f, -0.15f, 0.8f));
const glm::vec3 kKey(0.78f, 0.76f, 0.72f), kFill(0.26f, 0.28f, 0.33f), kAmbient(0.20f, 0.20f, 0.22f);

constexpr int kSubBits = 8;  // llvmpipe's FIXED_ORDER: vertices snapped to 1/256 pixel
constexpr float kSub = 1 << kSubBits;
constexpr float kMaxCoord = 65536.0f;  // window coordinates beyond this: the triangle is skipped

// What glReadPixels(GL_DEPTH_COMPONENT, GL_UNSIGNED_INT) returns for 24-bit depth z.
inline std::uint32_t depth_bits(float z) {
  const auto z24 = static_cast<std::uint32_t>(z * 16777215.0f + 0.5f);
  return z24 << 8 | z24 >> 16;
}

inline std::uint8_t unorm8(float c) { return static_cast<std::uint8_t>(std::clamp(c, 0.0f, 1.0f) * 255.0f + 0.5f); }

enum class Paint { nearest, bilinear, lit, unlit };

// The attributes interpolated: window z first, then uv (textured), then v_light (lit).
template <Paint P>
constexpr int kAttrs = P == Paint::unlit ? 1
                       : P == Paint::lit ? 5
                                         : 7;

struct Corner {
  float x, y;           // snapped, in pixels, pixel centres at integers
  std::int64_t fx, fy;  // the same in 1/256 pixel
  float a[kAttrs<Paint::nearest>];
};

template <Paint P, bool Blend>
void fill(Frame& f, const Corner** c, const Shading& s) {
  constexpr int N = kAttrs<P>;
  // Facing and orientation from the snapped area (x right, y as GL's rows); front is clockwise
  // in GL's window coordinates, a negative area here.
  const std::int64_t area =
      (c[1]->fx - c[0]->fx) * (c[2]->fy - c[0]->fy) - (c[2]->fx - c[0]->fx) * (c[1]->fy - c[0]->fy);
  if (area == 0 || (s.cull && area > 0)) return;
  if (area < 0) std::swap(c[1], c[2]);
  const std::int64_t min_x = std::min({c[0]->fx, c[1]->fx, c[2]->fx}), max_x = std::max({c[0]->fx, c[1]->fx, c[2]->fx});
  const std::int64_t min_y = std::min({c[0]->fy, c[1]->fy, c[2]->fy}), max_y = std::max({c[0]->fy, c[1]->fy, c[2]->fy});
  // The pixels whose centres (integers here) the box holds, within the depth box.
  const int px0 = std::max(static_cast<int>((min_x + (1 << kSubBits) - 1) >> kSubBits), f.x0);
  const int px1 = std::min(static_cast<int>(max_x >> kSubBits), f.x1 - 1);
  const int py0 = std::max(static_cast<int>((min_y + (1 << kSubBits) - 1) >> kSubBits), f.y0);
  const int py1 = std::min(static_cast<int>(max_y >> kSubBits), f.y1 - 1);
  if (px0 > px1 || py0 > py1) return;
  // Edge functions, positive inside; a pixel centre on an edge is drawn only for a top or a left
  // edge (rows counted down from the first), so that two triangles sharing it draw it once.
  std::int64_t e_row[3], step_x[3], step_y[3];
  for (int k = 0; k < 3; ++k) {
    const Corner& a = *c[k];
    const Corner& b = *c[(k + 1) % 3];
    const std::int64_t dx = b.fx - a.fx, dy = b.fy - a.fy;
    const bool top_left = dy < 0 || (dy == 0 && dx > 0);
    e_row[k] = dx * ((std::int64_t{py0} << kSubBits) - a.fy) - dy * ((std::int64_t{px0} << kSubBits) - a.fx) -
               (top_left ? 0 : 1);
    step_x[k] = -dy << kSubBits;
    step_y[k] = dx << kSubBits;
  }
  // The attributes' planes over the snapped triangle.
  const float ex1 = c[1]->x - c[0]->x, ey1 = c[1]->y - c[0]->y, ex2 = c[2]->x - c[0]->x, ey2 = c[2]->y - c[0]->y;
  const float inv_det = 1.0f / (ex1 * ey2 - ex2 * ey1);
  float ax[N], ay[N], a0[N];
  for (int k = 0; k < N; ++k) {
    const float d1 = c[1]->a[k] - c[0]->a[k], d2 = c[2]->a[k] - c[0]->a[k];
    ax[k] = (d1 * ey2 - d2 * ey1) * inv_det;
    ay[k] = (d2 * ex1 - d1 * ex2) * inv_det;
    a0[k] = c[0]->a[k] + ax[k] * (static_cast<float>(px0) - c[0]->x) + ay[k] * (static_cast<float>(py0) - c[0]->y);
  }
  const int dw = f.x1 - f.x0;
  const Texture* t = s.texture;
  const glm::vec3 color(s.color[0], s.color[1], s.color[2]);
  for (int py = py0; py <= py1; ++py) {
    std::int64_t e0 = e_row[0], e1 = e_row[1], e2 = e_row[2];
    const float dy = static_cast<float>(py - py0);
    std::uint32_t* depth = f.depth + static_cast<std::ptrdiff_t>(py - f.y0) * dw - f.x0;
    std::uint8_t* rgb = f.rgb + static_cast<std::ptrdiff_t>(py) * f.width * 3;
    for (int px = px0; px <= px1; ++px, e0 += step_x[0], e1 += step_x[1], e2 += step_x[2]) {
      if ((e0 | e1 | e2) < 0) continue;
      const float dx = static_cast<float>(px - px0);
      float v[N];
      for (int k = 0; k < N; ++k) v[k] = a0[k] + ax[k] * dx + ay[k] * dy;
      if (!(v[0] >= 0.0f && v[0] <= 1.0f)) continue;  // beyond the near or the far plane
      const std::uint32_t z = depth_bits(v[0]);
      if (z >= depth[px]) continue;
      if (!Blend) depth[px] = z;
      glm::vec3 out;
      if constexpr (P == Paint::unlit) {
        out = color;
      } else {
        const float* l = v + N - 4;
        glm::vec3 base = color;
        if constexpr (P == Paint::nearest) {
          const int tx = static_cast<int>(std::clamp(v[1] * t->width, 0.0f, t->width - 1.0f));
          const int ty = static_cast<int>(std::clamp(v[2] * t->height, 0.0f, t->height - 1.0f));
          const std::uint8_t* p = t->rgb + 3 * (static_cast<std::ptrdiff_t>(ty) * t->width + tx);
          base = glm::vec3(p[0], p[1], p[2]) * (1.0f / 255.0f);
        } else if constexpr (P == Paint::bilinear) {
          const float fu = std::clamp(v[1] * t->width - 0.5f, -1.0f, static_cast<float>(t->width));
          const float fv = std::clamp(v[2] * t->height - 0.5f, -1.0f, static_cast<float>(t->height));
          const float iu = std::floor(fu), iv = std::floor(fv), wu = fu - iu, wv = fv - iv;
          const int i = static_cast<int>(iu), j = static_cast<int>(iv);
          const int u0 = std::clamp(i, 0, t->width - 1), u1 = std::clamp(i + 1, 0, t->width - 1);
          const int v0 = std::clamp(j, 0, t->height - 1), v1 = std::clamp(j + 1, 0, t->height - 1);
          auto texel = [&](int u, int w) {
            const std::uint8_t* p = t->rgb + 3 * (static_cast<std::ptrdiff_t>(w) * t->width + u);
            return glm::vec3(p[0], p[1], p[2]);
          };
          const glm::vec3 top = glm::mix(texel(u0, v0), texel(u1, v0), wu);
          const glm::vec3 bottom = glm::mix(texel(u0, v1), texel(u1, v1), wu);
          base = glm::mix(top, bottom, wv) * (1.0f / 255.0f);
        }
        out = base * glm::vec3(l[0], l[1], l[2]) + kKey * l[3];
      }
      std::uint8_t* o = rgb + 3 * px;
      if constexpr (Blend) {
        const float a = s.alpha, b = (1.0f - s.alpha) * (1.0f / 255.0f);
        out = glm::clamp(out, 0.0f, 1.0f);
        o[0] = unorm8(out.x * a + o[0] * b), o[1] = unorm8(out.y * a + o[1] * b), o[2] = unorm8(out.z * a + o[2] * b);
      } else {
        o[0] = unorm8(out.x), o[1] = unorm8(out.y), o[2] = unorm8(out.z);
      }
    }
    for (int k = 0; k < 3; ++k) e_row[k] += step_y[k];
  }
}

using Fill = void (*)(Frame&, const Corner**, const Shading&);

}  // namespace

void Box::merge(const Box& b) {
  if (b.empty()) return;
  if (empty()) {
    *this = b;
    return;
  }
  x0 = std::min(x0, b.x0), y0 = std::min(y0, b.y0), x1 = std::max(x1, b.x1), y1 = std::max(y1, b.y1);
}

Box Mesh::project(const glm::mat4& view, const glm::mat4& proj, const float* positions, std::size_t n, int width,
                  int height) {
  win_.resize(n);
  eye_.resize(n);
  light_.resize(n);
  lit_.assign(n, 0);
  stamp_ = 0;
  normal_view_ = glm::mat3(view);
  const float sx = 0.5f * static_cast<float>(width), sy = 0.5f * static_cast<float>(height);
  float lo_x = kMaxCoord, lo_y = kMaxCoord, hi_x = -kMaxCoord, hi_y = -kMaxCoord;
  for (std::size_t i = 0; i < n; ++i) {
    const glm::vec4 p = view * glm::vec4(positions[3 * i], positions[3 * i + 1], positions[3 * i + 2], 1.0f);
    const glm::vec4 c = proj * p;
    eye_[i] = glm::vec3(p);
    if (!(c.w > 0.0f)) {
      win_[i] = glm::vec4(0.0f, 0.0f, 0.0f, -1.0f);
      continue;
    }
    const float inv_w = 1.0f / c.w;
    const glm::vec4 w(c.x * inv_w * sx + sx, c.y * inv_w * sy + sy, c.z * inv_w * 0.5f + 0.5f, c.w);
    win_[i] = w;
    lo_x = std::min(lo_x, w.x), hi_x = std::max(hi_x, w.x), lo_y = std::min(lo_y, w.y), hi_y = std::max(hi_y, w.y);
  }
  Box b;
  if (lo_x > hi_x) return b;
  b.x0 = static_cast<int>(std::clamp(std::floor(lo_x), 0.0f, static_cast<float>(width)));
  b.x1 = static_cast<int>(std::clamp(std::ceil(hi_x) + 1.0f, 0.0f, static_cast<float>(width)));
  b.y0 = static_cast<int>(std::clamp(std::floor(lo_y), 0.0f, static_cast<float>(height)));
  b.y1 = static_cast<int>(std::clamp(std::ceil(hi_y) + 1.0f, 0.0f, static_cast<float>(height)));
  return b;
}

const glm::vec4& Mesh::light(std::size_t i, const float* normals, float specular) {
  if (lit_[i] == stamp_) return light_[i];
  lit_[i] = stamp_;
  // kVertex for KIND 0 and 2, operation for operation.
  const glm::vec3 a(normals[3 * i], normals[3 * i + 1], normals[3 * i + 2]);
  glm::vec3 n = glm::normalize(normal_view_ * a);
  const glm::vec3 v = glm::normalize(-eye_[i]);
  if (glm::dot(n, v) < 0.0f) n = -n;
  const float dk = std::max(glm::dot(n, kKeyDir), 0.0f), df = std::max(glm::dot(n, kFillDir), 0.0f);
  const float hk = std::max(glm::dot(n, glm::normalize(kKeyDir + v)), 0.0f);
  const float k2 = hk * hk, k4 = k2 * k2, k8 = k4 * k4, k16 = k8 * k8;
  light_[i] = glm::vec4(kAmbient + kKey * dk + kFill * df, specular * (k16 * k4 * k2));
  return light_[i];
}

void Mesh::draw(Frame& f, const float* normals, const float* uv, const std::int32_t* tris, std::size_t n_tris,
                const Shading& s) {
  if (++stamp_ == 0) {  // the stamps wrapped: every light is stale again
    std::fill(lit_.begin(), lit_.end(), 0u);
    stamp_ = 1;
  }
  const Texture* t = s.kind == 0 && uv && s.texture && s.texture->rgb ? s.texture : nullptr;
  const Paint paint = s.kind == 3 ? Paint::unlit : !t ? Paint::lit : t->nearest ? Paint::nearest : Paint::bilinear;
  const bool blend = s.alpha < 1.0f;
  Shading sh = s;
  sh.texture = t;
  Fill fn = &fill<Paint::unlit, false>;
  switch (paint) {
    case Paint::nearest:
      fn = blend ? &fill<Paint::nearest, true> : &fill<Paint::nearest, false>;
      break;
    case Paint::bilinear:
      fn = blend ? &fill<Paint::bilinear, true> : &fill<Paint::bilinear, false>;
      break;
    case Paint::lit:
      fn = blend ? &fill<Paint::lit, true> : &fill<Paint::lit, false>;
      break;
    case Paint::unlit:
      fn = blend ? &fill<Paint::unlit, true> : &fill<Paint::unlit, false>;
      break;
  }
  Corner corners[3];
  for (std::size_t k = 0; k < n_tris; ++k) {
    const std::int32_t* tri = tris + 3 * k;
    bool ok = true;
    for (int j = 0; j < 3 && ok; ++j) {
      const glm::vec4& w = win_[static_cast<std::size_t>(tri[j])];
      ok = w.w > 0.0f && std::abs(w.x) < kMaxCoord && std::abs(w.y) < kMaxCoord;
    }
    if (!ok) continue;
    for (int j = 0; j < 3; ++j) {
      const glm::vec4& w = win_[static_cast<std::size_t>(tri[j])];
      Corner& c = corners[j];
      c.fx = std::lrint((w.x - 0.5f) * kSub);
      c.fy = std::lrint((w.y - 0.5f) * kSub);
      c.x = static_cast<float>(c.fx) * (1.0f / kSub);
      c.y = static_cast<float>(c.fy) * (1.0f / kSub);
    }
    // Facing first: the far side's vertices are never lit.
    const std::int64_t area = (corners[1].fx - corners[0].fx) * (corners[2].fy - corners[0].fy) -
                              (corners[2].fx - corners[0].fx) * (corners[1].fy - corners[0].fy);
    if (area == 0 || (s.cull && area > 0)) continue;
    for (int j = 0; j < 3; ++j) {
      const auto i = static_cast<std::size_t>(tri[j]);
      Corner& c = corners[j];
      c.a[0] = win_[i].z;
      int at = 1;
      if (t) c.a[1] = uv[2 * i], c.a[2] = uv[2 * i + 1], at = 3;
      if (paint != Paint::unlit) {
        const glm::vec4& l = light(i, normals, s.specular);
        c.a[at] = l.x, c.a[at + 1] = l.y, c.a[at + 2] = l.z, c.a[at + 3] = l.w;
      }
    }
    const Corner* cs[3] = {&corners[0], &corners[1], &corners[2]};
    fn(f, cs, sh);
  }
}

}  // namespace thinkhead::render::soft
