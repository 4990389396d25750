// Internal: the body of detail::blend_phones (pipeline.cpp), included once for the baseline
// build and once under `#pragma GCC target("avx2,fma")`, each in its own namespace and with its
// own cvt4 (4 floats as 4 doubles) and fma8/fma4/fma1 (x * y + z: fused in the AVX2 + FMA
// build, two roundings in the baseline build, so the two builds' last bits differ; each is
// within the tolerance of the references). No std:: templates are instantiated here (an
// instantiation under the AVX2 pragma could be the one the linker keeps).

// out[c] += w * (sum over maps of sample_s[c]) (times inv_n for more than one map), for the
// 8 W8 + 4 T4 PCs from c0. Each sample (1 - frac) a[c] + frac b[c], summed over the maps in
// float32, as the rows are stored: two accumulators a vector (the a terms and the b terms,
// each in map order, added at the end), each term one multiply-add (fused in the AVX2 + FMA
// build, a multiplication and an addition in the baseline build); ff/gg the fracs rounded to
// float and 1 - them (row_positions); the mean, the weight and the accumulation into out in
// double. Against the double version this moves the (float32) output by a few of its ulps,
// about 1e-7 of the PCs' range (docs/performance.md, tests/test_generator.py). `pf`: prefetch
// each map's row kAhead rows ahead of its b row (a map's source advances about a row a frame;
// its rows lie anywhere in the database).
constexpr int kAhead = 4;  // rows
// Both ends of the row kAhead rows past `b` (rows of K floats), through an integer: the address
// may lie beyond the database.
inline __attribute__((always_inline)) void prefetch_ahead(const float* b, std::size_t K) {
  const std::uintptr_t p = reinterpret_cast<std::uintptr_t>(b) + kAhead * K * sizeof(float);
  __builtin_prefetch(reinterpret_cast<const void*>(p));
  __builtin_prefetch(reinterpret_cast<const void*>(p + (K - 1) * sizeof(float)));
}
template <int W8, int T4>
inline __attribute__((always_inline)) void blend_block(const float* const* pa, const float* const* pb, const float* ff,
                                                       const float* gg, std::size_t n, std::size_t c0, bool mean,
                                                       double inv_n, double w, double* out, bool pf, std::size_t K) {
  V8f sa[W8 > 0 ? W8 : 1] = {}, sb[W8 > 0 ? W8 : 1] = {};
  V4f ta = {}, tb = {};
#pragma GCC unroll 2
  for (std::size_t s = 0; s < n; ++s) {
    const float* a = pa[s];
    const float* b = pb[s];
    if (pf) prefetch_ahead(b, K);
    const float f = ff[s], g = gg[s];
    const V8f f8 = {f, f, f, f, f, f, f, f}, g8 = {g, g, g, g, g, g, g, g};
    for (int q = 0; q < W8; ++q) {
      sa[q] = fma8(loadv<V8f>(a + c0 + 8 * q), g8, sa[q]);
      sb[q] = fma8(loadv<V8f>(b + c0 + 8 * q), f8, sb[q]);
    }
    if (T4) {
      const V4f f4 = __builtin_shufflevector(f8, f8, 0, 1, 2, 3), g4 = __builtin_shufflevector(g8, g8, 0, 1, 2, 3);
      ta = fma4(loadv<V4f>(a + c0 + 8 * W8), g4, ta);
      tb = fma4(loadv<V4f>(b + c0 + 8 * W8), f4, tb);
    }
  }
  const double scale = mean ? inv_n : 1.0;
  for (int q = 0; q < W8; ++q) {
    const V8f sum = sa[q] + sb[q];
    const V4f h[2] = {__builtin_shufflevector(sum, sum, 0, 1, 2, 3), __builtin_shufflevector(sum, sum, 4, 5, 6, 7)};
    for (int k = 0; k < 2; ++k) {
      double* o = out + c0 + 8 * q + 4 * k;
      const V4d v = cvt4(h[k]);
      store4(o, load4d(o) + w * (mean ? v * scale : v));
    }
  }
  if (T4) {
    double* o = out + c0 + 8 * W8;
    const V4d v = cvt4(ta + tb);
    store4(o, load4d(o) + w * (mean ? v * scale : v));
  }
}

// One map (dp, original, kbest of one candidate): out[c] += w * (a[c] + frac (b[c] - a[c])) for
// the 4 W PCs from c0, in double as sample() computes it: without a sum over maps float32 would
// save nothing here, so these keep the double version's bits.
template <int W>
inline __attribute__((always_inline)) void blend_one(const float* a, const float* b, double f, std::size_t c0, double w,
                                                     double* out) {
  for (int q = 0; q < W; ++q) {
    const V4d x0 = cvt4(loadv<V4f>(a + c0 + 4 * q));
    const V4d x1 = cvt4(loadv<V4f>(b + c0 + 4 * q));
    double* o = out + c0 + 4 * q;
    store4(o, load4d(o) + w * (x0 + f * (x1 - x0)));
  }
}

// A frame's C1 source times inside a knot interval: h00 y0[s] + h10h m0[s] + h01 y1[s] +
// h11h m1[s] (WarpBasis::eval's arithmetic, the knots by knot then map), computed in
// row_positions instead of read from fr.
struct Hermite {
  const double *y0, *m0, *y1, *m1;
  double h00, h10h, h01, h11h;
  double at(std::size_t s) const { return h00 * y0[s] + h10h * m0[s] + h01 * y1[s] + h11h * m1[s]; }
};

// Each map's source rows from its source time (s: fr[s], or h->at(s) with h): row_position's
// arithmetic (its constants per map precomputed), 4 maps at a time where the row offsets fit
// 32 bits; the weight is written to fr, and ff/gg get it as a float and 1 - it (blend_block's).
inline void row_positions(const MapsSoA& sm, std::size_t n, double rate, std::size_t K, double* fr, const float** pa,
                          const float** pb, float* ff, float* gg, const Hermite* h) {
  std::size_t s = 0;
  if (sm.i0max32) {
    const V4d zero = {}, vrate = {rate, rate, rate, rate};
    const auto k32 = static_cast<std::int32_t>(K);
    const V4i kk = {k32, k32, k32, k32}, one = {1, 1, 1, 1};
    const V4f onef = {1.0f, 1.0f, 1.0f, 1.0f};
    for (; s + 4 <= n; s += 4) {
      V4d r;
      if (h) {
        const V4d h00 = {h->h00, h->h00, h->h00, h->h00}, h10h = {h->h10h, h->h10h, h->h10h, h->h10h},
                  h01 = {h->h01, h->h01, h->h01, h->h01}, h11h = {h->h11h, h->h11h, h->h11h, h->h11h};
        r = h00 * loadv<V4d>(h->y0 + s) + h10h * loadv<V4d>(h->m0 + s) + h01 * loadv<V4d>(h->y1 + s) +
            h11h * loadv<V4d>(h->m1 + s);
      } else {
        r = loadv<V4d>(fr + s);
      }
      r *= vrate;
      r = r > zero ? r : zero;  // NaN -> 0
      const V4d last = loadv<V4d>(sm.last + s);
      r = r > last ? last : r;
      V4i i0 = __builtin_convertvector(r, V4i);  // == floor(r): r >= 0 here
      const V4i i0max = loadv<V4i>(sm.i0max32 + s), i1max = loadv<V4i>(sm.i1max32 + s);
      i0 = i0 > i0max ? i0max : i0;
      const V4i i0n = i0 + one;
      const V4i i1 = i0n < i1max ? i0n : i1max;
      const V4d frac = r - __builtin_convertvector(i0, V4d);
      storev(fr + s, frac);
      const V4f f4 = __builtin_convertvector(frac, V4f);
      storev(ff + s, f4);
      storev(gg + s, onef - f4);
      const V4l base = loadv<V4l>(sm.base_addr + s);
      const V4l a = base + __builtin_convertvector(i0 * kk, V4l) * static_cast<std::int64_t>(sizeof(float));
      const V4l b = base + __builtin_convertvector(i1 * kk, V4l) * static_cast<std::int64_t>(sizeof(float));
      storev(pa + s, a);
      storev(pb + s, b);
    }
  }
  for (; s < n; ++s) {
    double r = (h ? h->at(s) : fr[s]) * rate;
    if (!(r > 0.0)) r = 0.0;
    if (r > sm.last[s]) r = sm.last[s];
    std::int64_t i0 = static_cast<std::int64_t>(r);  // == floor(r): r >= 0 here
    if (i0 > sm.i0max[s]) i0 = sm.i0max[s];
    const std::int64_t i1 = i0 + 1 < sm.i1max[s] ? i0 + 1 : sm.i1max[s];
    fr[s] = r - static_cast<double>(i0);
    ff[s] = static_cast<float>(fr[s]);
    gg[s] = 1.0f - ff[s];
    pa[s] = sm.base[s] + static_cast<std::size_t>(i0) * K;
    pb[s] = sm.base[s] + static_cast<std::size_t>(i1) * K;
  }
}

inline void blend_body(const Context& cx, const double* bounds, const Piece& pc, const WarpMap* maps,
                       std::size_t n_maps, int j0, int j1, const int* codes, const std::size_t* lo, double* acc,
                       double* wsum, std::size_t base, const MapsSoA& sm, const float** pa, const float** pb,
                       double* fr, float* ff, float* gg, const double* cos_u) {
  const std::size_t K = cx.K;
  const Warp kind = cx.options.warp;
  const int nk = pc.len + 1;
  const bool mean = n_maps > 1;
  const double inv_n = 1.0 / static_cast<double>(n_maps);
  const double rate = cx.rate, t0 = bounds[0];
  for (int j = j0; j < j1; ++j) {
    const int i = pc.first + j, code = codes[j - j0];
    const double b0 = bounds[i], inv = 1.0 / (bounds[i + 1] - bounds[i]);
    for (std::size_t f = lo[j - j0]; f < lo[j - j0 + 1]; ++f) {
      const double t = frame_time(t0, f, rate);
      const double w = cos_u ? window_of_cos(code, cos_u[f - base]) : window_weight(code, (t - b0) * inv);
      if (w == 0.0) continue;
      const WarpBasis wb(kind, maps[0].x, nk, t, j);
      // Each map's source time (WarpBasis::eval's arithmetic, its branches taken once a frame,
      // the knots by knot then map: a loop the compiler vectorises), then its rows
      // (row_position's arithmetic, its constants per map precomputed).
      const int k = wb.k;
      const double* yk = sm.y + static_cast<std::size_t>(k) * n_maps;
      const double* mk = sm.m + static_cast<std::size_t>(k) * n_maps;
      Hermite herm;
      const Hermite* hp = nullptr;
      if (wb.mode != 2) {
        const double* ya = sm.y + static_cast<std::size_t>(wb.mode == 0 ? 0 : nk - 1) * n_maps;
        for (std::size_t s = 0; s < n_maps; ++s) fr[s] = ya[s];
      } else if (kind == Warp::kC0) {
        const double u = wb.u;
        const double* y1 = yk + n_maps;
        for (std::size_t s = 0; s < n_maps; ++s) fr[s] = yk[s] + u * (y1[s] - yk[s]);
      } else {  // the usual case: the source times inside row_positions' loop
        herm = Hermite{yk, mk, yk + n_maps, mk + n_maps, wb.h00, wb.h10h, wb.h01, wb.h11h};
        hp = &herm;
      }
      row_positions(sm, n_maps, rate, K, fr, pa, pb, ff, gg, hp);
      double* out = acc + (f - base) * K;
      if (n_maps == 1) {
        const float *a = pa[0], *b = pb[0];
        const double fr0 = fr[0];
        prefetch_ahead(b, K);
        std::size_t c0 = 0;
        for (; c0 + 16 <= K; c0 += 16) blend_one<4>(a, b, fr0, c0, w, out);
        for (; c0 + 4 <= K; c0 += 4) blend_one<1>(a, b, fr0, c0, w, out);
        for (; c0 < K; ++c0) {
          const double x0 = a[c0];
          out[c0] += w * (x0 + fr0 * (static_cast<double>(b[c0]) - x0));
        }
        wsum[f - base] += w;
        continue;
      }
      std::size_t c0 = 0;
      bool pf = true;  // the prefetches in the first pass over the maps
      for (; c0 + 40 <= K; c0 += 40, pf = false)
        blend_block<5, 0>(pa, pb, ff, gg, n_maps, c0, mean, inv_n, w, out, pf, K);
      switch ((K - c0) / 4) {  // the rest (< 40) in one pass: 8-PC vectors and one of 4
        case 9:
          blend_block<4, 1>(pa, pb, ff, gg, n_maps, c0, mean, inv_n, w, out, pf, K);
          break;
        case 8:
          blend_block<4, 0>(pa, pb, ff, gg, n_maps, c0, mean, inv_n, w, out, pf, K);
          break;
        case 7:
          blend_block<3, 1>(pa, pb, ff, gg, n_maps, c0, mean, inv_n, w, out, pf, K);
          break;
        case 6:
          blend_block<3, 0>(pa, pb, ff, gg, n_maps, c0, mean, inv_n, w, out, pf, K);
          break;
        case 5:
          blend_block<2, 1>(pa, pb, ff, gg, n_maps, c0, mean, inv_n, w, out, pf, K);
          break;
        case 4:
          blend_block<2, 0>(pa, pb, ff, gg, n_maps, c0, mean, inv_n, w, out, pf, K);
          break;
        case 3:
          blend_block<1, 1>(pa, pb, ff, gg, n_maps, c0, mean, inv_n, w, out, pf, K);
          break;
        case 2:
          blend_block<1, 0>(pa, pb, ff, gg, n_maps, c0, mean, inv_n, w, out, pf, K);
          break;
        case 1:
          blend_block<0, 1>(pa, pb, ff, gg, n_maps, c0, mean, inv_n, w, out, pf, K);
          break;
        default:
          break;
      }
      c0 += (K - c0) / 4 * 4;
      for (; c0 < K; ++c0) {  // the last (< 4) PCs: the same arithmetic one at a time
        float va = 0.0f, vb = 0.0f;
        for (std::size_t s = 0; s < n_maps; ++s) {
          va = fma1(pa[s][c0], gg[s], va);
          vb = fma1(pb[s][c0], ff[s], vb);
        }
        const float v = va + vb;
        out[c0] += w * (mean ? static_cast<double>(v) * inv_n : static_cast<double>(v));
      }
      wsum[f - base] += w;
    }
  }
}
