#include "soft_raster.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstring>
#include <utility>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace thinkhead::render::soft {
namespace {

// offscreen.cpp's kLightsGlsl, in C++ (the GLSL constant-folds them in float as here).
const glm::vec3 kKeyDir = glm::normalize(glm::vec3(-0.45f, 0.55f, 1.0f));
const glm::vec3 kFillDir = glm::normalize(glm::vec3(0.7f, -0.15f, 0.8f));
const glm::vec3 kKey(0.78f, 0.76f, 0.72f), kFill(0.26f, 0.28f, 0.33f), kAmbient(0.20f, 0.20f, 0.22f);

constexpr int kSubBits = 8;  // llvmpipe's FIXED_ORDER: vertices snapped to 1/256 pixel
constexpr float kSub = 1 << kSubBits;
constexpr float kMaxCoord = 65536.0f;        // window coordinates beyond this: the triangle is skipped
constexpr std::int32_t kBehind = INT32_MIN;  // Mesh::snap_ of a vertex beyond kMaxCoord or the eye

// Four floats: a colour (r, g, b, unused) in 0..255 or the light (r, g, b, highlight).
#if defined(__SSE2__)
using Vec = __m128;
inline Vec vec(float a, float b, float c, float d) { return _mm_setr_ps(a, b, c, d); }
inline Vec splat(float a) { return _mm_set1_ps(a); }
inline Vec add(Vec a, Vec b) { return _mm_add_ps(a, b); }
inline Vec mul(Vec a, Vec b) { return _mm_mul_ps(a, b); }
inline Vec spec(Vec l) { return _mm_shuffle_ps(l, l, _MM_SHUFFLE(3, 3, 3, 3)); }
inline Vec bytes(std::uint32_t w) {
  const __m128i b = _mm_cvtsi32_si128(static_cast<int>(w)), z = _mm_setzero_si128();
  return _mm_cvtepi32_ps(_mm_unpacklo_epi16(_mm_unpacklo_epi8(b, z), z));
}
// A texel of four bytes (r, g, b, unused), and a pixel of the frame's three.
inline Vec texel(const std::uint8_t* p) {
  std::uint32_t w;
  std::memcpy(&w, p, 4);
  return bytes(w);
}
inline Vec texel3(const std::uint8_t* p) {
  std::uint16_t rg;
  std::memcpy(&rg, p, 2);
  return bytes(rg | static_cast<std::uint32_t>(p[2]) << 16);
}
// c (0..255 a channel) clamped, rounded to nearest, into three bytes.
inline void store(std::uint8_t* o, Vec c) {
  c = _mm_min_ps(_mm_max_ps(c, _mm_setzero_ps()), _mm_set1_ps(255.0f));
  const __m128i i = _mm_cvttps_epi32(_mm_add_ps(c, _mm_set1_ps(0.5f)));
  const auto w = static_cast<std::uint32_t>(_mm_cvtsi128_si32(_mm_packus_epi16(_mm_packs_epi32(i, i), i)));
  const std::uint16_t rg = static_cast<std::uint16_t>(w);
  std::memcpy(o, &rg, 2);
  o[2] = static_cast<std::uint8_t>(w >> 16);
}
inline Vec clamp255(Vec c) { return _mm_min_ps(_mm_max_ps(c, _mm_setzero_ps()), _mm_set1_ps(255.0f)); }
#else
using Vec = glm::vec4;
inline Vec vec(float a, float b, float c, float d) { return Vec(a, b, c, d); }
inline Vec splat(float a) { return Vec(a); }
inline Vec add(Vec a, Vec b) { return a + b; }
inline Vec mul(Vec a, Vec b) { return a * b; }
inline Vec spec(Vec l) { return Vec(l.w); }
inline Vec texel(const std::uint8_t* p) { return Vec(p[0], p[1], p[2], 0.0f); }
inline Vec texel3(const std::uint8_t* p) { return texel(p); }
inline void store(std::uint8_t* o, Vec c) {
  for (int k = 0; k < 3; ++k) o[k] = static_cast<std::uint8_t>(std::clamp(c[k], 0.0f, 255.0f) + 0.5f);
}
inline Vec clamp255(Vec c) { return glm::clamp(c, 0.0f, 255.0f); }
#endif

// nearest_inside: nearest, every texel the triangle reaches inside the texture (no clamping).
enum class Paint { nearest, nearest_inside, bilinear, lit, unlit };
constexpr bool textured(Paint p) { return p == Paint::nearest || p == Paint::nearest_inside || p == Paint::bilinear; }

struct Corner {
  float x, y;           // snapped, in pixels, pixel centres at integers
  std::int64_t fx, fy;  // the same in 1/256 pixel
  float z, u, v;        // window z in 24-bit units (times 2^24 - 1), uv in texels
  glm::vec4 light;      // v_light
};

// A value's plane over the triangle: at the first pixel of the box, and its steps in x and y.
struct Plane {
  float at, dx, dy;
};

// A triangle the caller kept (Mesh::draw: not degenerate, facing as drawn); `area` its snapped
// signed area, negative for GL's clockwise front (x right, y as GL's rows), which orients it.
template <Paint P, bool Blend>
void fill(Frame& f, const Corner** c, const Shading& s, std::int64_t area) {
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
    e_row[k] = dx * (std::int64_t{py0} * (1 << kSubBits) - a.fy) - dy * (std::int64_t{px0} * (1 << kSubBits) - a.fx) -
               (top_left ? 0 : 1);
    step_x[k] = -dy * (1 << kSubBits);  // a pixel to the right (no shift: dy may be negative)
    step_y[k] = dx * (1 << kSubBits);
  }
  // The attributes' planes over the snapped triangle.
  const float ex1 = c[1]->x - c[0]->x, ey1 = c[1]->y - c[0]->y, ex2 = c[2]->x - c[0]->x, ey2 = c[2]->y - c[0]->y;
  const float inv_det = 1.0f / (ex1 * ey2 - ex2 * ey1);
  const float ox = static_cast<float>(px0) - c[0]->x, oy = static_cast<float>(py0) - c[0]->y;
  auto plane = [&](float a0, float a1, float a2) {
    const float d1 = a1 - a0, d2 = a2 - a0;
    const float gx = (d1 * ey2 - d2 * ey1) * inv_det, gy = (d2 * ex1 - d1 * ex2) * inv_det;
    return Plane{a0 + gx * ox + gy * oy, gx, gy};
  };
  const Plane z = plane(c[0]->z, c[1]->z, c[2]->z);
  Plane u{}, v{};
  if constexpr (textured(P)) {
    u = plane(c[0]->u, c[1]->u, c[2]->u);
    v = plane(c[0]->v, c[1]->v, c[2]->v);
  }
  Vec l_at = splat(0.0f), l_dx = l_at, l_dy = l_at;
  if constexpr (P != Paint::unlit) {
    Plane l[4];
    for (int k = 0; k < 4; ++k) l[k] = plane(c[0]->light[k], c[1]->light[k], c[2]->light[k]);
    l_at = vec(l[0].at, l[1].at, l[2].at, l[3].at);
    l_dx = vec(l[0].dx, l[1].dx, l[2].dx, l[3].dx);
    l_dy = vec(l[0].dy, l[1].dy, l[2].dy, l[3].dy);
  }
  const Texture* t = s.texture;
  const Vec key = vec(kKey.x * 255.0f, kKey.y * 255.0f, kKey.z * 255.0f, 0.0f);
  const Vec color = vec(s.color[0] * 255.0f, s.color[1] * 255.0f, s.color[2] * 255.0f, 0.0f);
  const Vec alpha = splat(s.alpha), keep = splat(1.0f - s.alpha);
  const int dw = f.x1 - f.x0;
  // Each row's span from the edges: an edge whose function grows to the right bounds it on the
  // left at x0 + ceil(-e / step_x), one that falls on the right at x0 + floor(e / -step_x), and a
  // level one holds a row or not (e: the function at the row's first pixel of the box). Each
  // quotient is stepped down the rows with its remainder (a digital differential analyser), exact
  // in integers and without a branch: a row costs a few operations an edge.
  struct Edge {
    std::int64_t q, r, dq, dr, den;  // e = q * den + r (0 <= r < den), per row e += dq * den + dr
  };
  Edge left[3], right[3], level[3];
  int n_left = 0, n_right = 0, n_level = 0;
  auto floor_div = [](std::int64_t a, std::int64_t b) {  // b > 0
    const std::int64_t q = a / b;
    return q - (a % b != 0 && a < 0 ? 1 : 0);
  };
  for (int k = 0; k < 3; ++k) {
    const std::int64_t den = step_x[k] != 0 ? (step_x[k] > 0 ? step_x[k] : -step_x[k]) : 1;
    const std::int64_t q = floor_div(e_row[k], den), dq = floor_div(step_y[k], den);
    const Edge e{q, e_row[k] - q * den, dq, step_y[k] - dq * den, den};
    if (step_x[k] > 0)
      left[n_left++] = e;
    else if (step_x[k] < 0)
      right[n_right++] = e;
    else  // q: the function itself (a row holds pixels while it is >= 0)
      level[n_level++] = Edge{e_row[k], 0, step_y[k], 0, 1};
  }
  float z_row = z.at, u_row = u.at, v_row = v.at;
  Vec l_row = l_at;
  std::uint32_t* depth_row = f.depth + static_cast<std::ptrdiff_t>(py0 - f.y0) * dw - f.x0;
  std::uint8_t* rgb_row = f.rgb + static_cast<std::ptrdiff_t>(py0) * f.width * 3;
  for (int py = py0; py <= py1; ++py, depth_row += dw, rgb_row += 3 * f.width) {
    std::int64_t lo = 0, hi = px1 - px0;  // the span, from the box's first pixel
    for (int i = 0; i < n_left; ++i) {
      Edge& e = left[i];
      // The first pixel x with e + step_x * x >= 0: x = ceil(-e / step_x) = -floor(e / step_x).
      lo = std::max(lo, -e.q);
      e.q += e.dq, e.r += e.dr;
      const bool carry = e.r >= e.den;
      e.q += carry, e.r -= carry ? e.den : 0;
    }
    for (int i = 0; i < n_right; ++i) {
      Edge& e = right[i];
      hi = std::min(hi, e.q);  // the last pixel x with e - den * x >= 0: floor(e / den)
      e.q += e.dq, e.r += e.dr;
      const bool carry = e.r >= e.den;
      e.q += carry, e.r -= carry ? e.den : 0;
    }
    for (int i = 0; i < n_level; ++i) {
      Edge& e = level[i];
      if (e.q < 0) hi = -1;
      e.q += e.dq;
    }
    const int xa = px0 + static_cast<int>(std::min<std::int64_t>(lo, px1 - px0 + 1));
    const int xb = px0 + static_cast<int>(std::max<std::int64_t>(hi, -1));
    const float fx = static_cast<float>(xa - px0);
    float zs = z_row + z.dx * fx, us = u_row + u.dx * fx, vs = v_row + v.dx * fx;
    Vec l = add(l_row, mul(l_dx, splat(fx)));
    z_row += z.dy, u_row += u.dy, v_row += v.dy;
    if constexpr (P != Paint::unlit) l_row = add(l_row, l_dy);
    std::uint32_t* d = depth_row + xa;
    std::uint8_t* o = rgb_row + 3 * xa;
    for (int x = xa; x <= xb; ++x, ++d, o += 3) {
      const float zf = zs;
      zs += z.dx;
      Vec lp = l;
      float uf = us, vf = vs;
      if constexpr (P != Paint::unlit) l = add(l, l_dx);
      if constexpr (textured(P)) us += u.dx, vs += v.dx;
      // z in 24-bit units, rounded: outside 0..2^24 - 1 it is beyond the near or the far plane.
      const auto z24 = static_cast<std::uint32_t>(static_cast<int>(std::clamp(zf + 0.5f, -1.0f, 16777216.0f)));
      if (z24 > 16777215u) continue;
      const std::uint32_t zb = z24 << 8;  // as GL_UNSIGNED_INT_24_8 reads it, stencil 0
      if (zb >= *d) continue;
      if (!Blend) *d = zb;
      Vec out = color;
      if constexpr (P != Paint::unlit) {
        // clamp(base * v_light.rgb + KEY * v_light.a), in 0..255.
        Vec base = color;
        if constexpr (P == Paint::nearest_inside) {
          base = texel(t->rgbx + 4 * (static_cast<std::ptrdiff_t>(vf) * t->width + static_cast<int>(uf)));
        } else if constexpr (P == Paint::nearest) {
          const int tx = static_cast<int>(std::clamp(uf, 0.0f, t->width - 1.0f));
          const int ty = static_cast<int>(std::clamp(vf, 0.0f, t->height - 1.0f));
          base = texel(t->rgbx + 4 * (static_cast<std::ptrdiff_t>(ty) * t->width + tx));
        } else if constexpr (P == Paint::bilinear) {
          const float fu = std::clamp(uf - 0.5f, -1.0f, static_cast<float>(t->width));
          const float fv = std::clamp(vf - 0.5f, -1.0f, static_cast<float>(t->height));
          const float iu = std::floor(fu), iv = std::floor(fv);
          const int i = static_cast<int>(iu), j = static_cast<int>(iv);
          const int u0 = std::clamp(i, 0, t->width - 1), u1 = std::clamp(i + 1, 0, t->width - 1);
          const int v0 = std::clamp(j, 0, t->height - 1), v1 = std::clamp(j + 1, 0, t->height - 1);
          const std::uint8_t* r0 = t->rgbx + 4 * static_cast<std::ptrdiff_t>(v0) * t->width;
          const std::uint8_t* r1 = t->rgbx + 4 * static_cast<std::ptrdiff_t>(v1) * t->width;
          const Vec wu = splat(fu - iu), wv = splat(fv - iv), nu = splat(1.0f - (fu - iu)),
                    nv = splat(1.0f - (fv - iv));
          const Vec top = add(mul(texel(r0 + 4 * u0), nu), mul(texel(r0 + 4 * u1), wu));
          const Vec bottom = add(mul(texel(r1 + 4 * u0), nu), mul(texel(r1 + 4 * u1), wu));
          base = add(mul(top, nv), mul(bottom, wv));
        }
        out = add(mul(base, lp), mul(key, spec(lp)));
      }
      if constexpr (Blend) out = add(mul(clamp255(out), alpha), mul(texel3(o), keep));
      store(o, out);
    }
  }
}

using Fill = void (*)(Frame&, const Corner**, const Shading&, std::int64_t);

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
  snap_.resize(n);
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
    const float inv_w = 1.0f / c.w;
    const glm::vec4 w(c.x * inv_w * sx + sx, c.y * inv_w * sy + sy, c.z * inv_w * 0.5f + 0.5f, c.w);
    win_[i] = w;
    // Far out (or behind the eye): its triangles are skipped.
    if (!(c.w > 0.0f && std::abs(w.x) < kMaxCoord && std::abs(w.y) < kMaxCoord)) {
      snap_[i] = Snap{kBehind, kBehind};
      continue;
    }
    snap_[i] = Snap{static_cast<std::int32_t>(std::lrint((w.x - 0.5f) * kSub)),
                    static_cast<std::int32_t>(std::lrint((w.y - 0.5f) * kSub))};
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
  const Texture* t = s.kind == 0 && uv && s.texture && s.texture->rgbx ? s.texture : nullptr;
  const Paint paint = s.kind == 3 ? Paint::unlit : !t ? Paint::lit : t->nearest ? Paint::nearest : Paint::bilinear;
  const bool blend = s.alpha < 1.0f;
  Shading sh = s;
  sh.texture = t;
  Fill fn = &fill<Paint::unlit, false>, fn_inside = nullptr;
  switch (paint) {
    case Paint::nearest:
      fn = blend ? &fill<Paint::nearest, true> : &fill<Paint::nearest, false>;
      fn_inside = blend ? &fill<Paint::nearest_inside, true> : &fill<Paint::nearest_inside, false>;
      break;
    case Paint::bilinear:
      fn = blend ? &fill<Paint::bilinear, true> : &fill<Paint::bilinear, false>;
      break;
    case Paint::lit:
      fn = blend ? &fill<Paint::lit, true> : &fill<Paint::lit, false>;
      break;
    case Paint::nearest_inside:
    case Paint::unlit:
      fn = blend ? &fill<Paint::unlit, true> : &fill<Paint::unlit, false>;
      break;
  }
  Corner corners[3];
  for (std::size_t k = 0; k < n_tris; ++k) {
    const std::int32_t* tri = tris + 3 * k;
    const Snap& a = snap_[static_cast<std::size_t>(tri[0])];
    const Snap& b = snap_[static_cast<std::size_t>(tri[1])];
    const Snap& d = snap_[static_cast<std::size_t>(tri[2])];
    if (a.x == kBehind || b.x == kBehind || d.x == kBehind) continue;
    for (int j = 0; j < 3; ++j) {
      const Snap& p = j == 0 ? a : j == 1 ? b : d;
      Corner& c = corners[j];
      c.fx = p.x, c.fy = p.y;
      c.x = static_cast<float>(p.x) * (1.0f / kSub);
      c.y = static_cast<float>(p.y) * (1.0f / kSub);
    }
    // Facing first: the far side's vertices are never lit.
    const std::int64_t area = (corners[1].fx - corners[0].fx) * (corners[2].fy - corners[0].fy) -
                              (corners[2].fx - corners[0].fx) * (corners[1].fy - corners[0].fy);
    if (area == 0 || (s.cull && area > 0)) continue;
    for (int j = 0; j < 3; ++j) {
      const auto i = static_cast<std::size_t>(tri[j]);
      Corner& c = corners[j];
      c.z = win_[i].z * 16777215.0f;                                       // in 24-bit depth units
      if (t) c.u = uv[2 * i] * t->width, c.v = uv[2 * i + 1] * t->height;  // in texels
      if (paint != Paint::unlit) c.light = light(i, normals, s.specular);
    }
    const Corner* cs[3] = {&corners[0], &corners[1], &corners[2]};
    // Every texel the triangle reaches inside the texture: no clamping needed on the way.
    const float u_max = t ? t->width - 1.0f : 0.0f, v_max = t ? t->height - 1.0f : 0.0f;
    bool inside = fn_inside != nullptr;
    for (int j = 0; j < 3 && inside; ++j)
      inside = corners[j].u >= 0.0f && corners[j].u <= u_max && corners[j].v >= 0.0f && corners[j].v <= v_max;
    (inside ? fn_inside : fn)(f, cs, sh, area);
  }
}

}  // namespace thinkhead::render::soft
