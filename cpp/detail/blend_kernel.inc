// Internal: the body of detail::blend_phones (pipeline.cpp), included once for the baseline
// build and once under `#pragma GCC target("avx2")`, each in its own namespace and with its own
// cvt4 (4 floats as 4 doubles); nothing else differs (8-float vectors are two SSE registers in
// the baseline build, one in the AVX2 build: the same IEEE operations, no FMA, so the same
// bits). No std:: templates are instantiated here (an instantiation under the AVX2 pragma
// could be the one the linker keeps).

// out[c] += w * (sum over maps of sample_s[c]) (times inv_n for more than one map), for the
// 8 W8 + 4 T4 PCs from c0. Each sample a[c] + frac (b[c] - a[c]) and their sum over the maps
// (in map order) in float32, as the rows are stored; the frac rounded to float; the mean, the
// weight and the accumulation into out in double. Against the double version this moves the
// (float32) output by at most 2 of its ulps, about 1e-7 of the PCs' range and 1e-6 mm at the
// face points (docs/performance.md, tests/test_generator.py).
template <int W8, int T4>
inline __attribute__((always_inline)) void blend_block(const float* const* pa, const float* const* pb, const double* fr,
                                                       std::size_t n, std::size_t c0, bool mean, double inv_n, double w,
                                                       double* out) {
  V8f sum[W8 > 0 ? W8 : 1] = {};
  V4f tail = {};
  for (std::size_t s = 0; s < n; ++s) {
    const float* a = pa[s] + c0;
    const float* b = pb[s] + c0;
    const float f = static_cast<float>(fr[s]);
    for (int q = 0; q < W8; ++q) {
      const V8f x0 = loadv<V8f>(a + 8 * q);
      sum[q] += x0 + f * (loadv<V8f>(b + 8 * q) - x0);
    }
    if (T4) {
      const V4f x0 = loadv<V4f>(a + 8 * W8);
      tail += x0 + f * (loadv<V4f>(b + 8 * W8) - x0);
    }
  }
  const double scale = mean ? inv_n : 1.0;
  for (int q = 0; q < W8; ++q) {
    const V4f h[2] = {__builtin_shufflevector(sum[q], sum[q], 0, 1, 2, 3),
                      __builtin_shufflevector(sum[q], sum[q], 4, 5, 6, 7)};
    for (int k = 0; k < 2; ++k) {
      double* o = out + c0 + 8 * q + 4 * k;
      const V4d v = cvt4(h[k]);
      store4(o, load4d(o) + w * (mean ? v * scale : v));
    }
  }
  if (T4) {
    double* o = out + c0 + 8 * W8;
    const V4d v = cvt4(tail);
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

// Each map's source rows from its source time fr[s] (s): row_position's arithmetic (its
// constants per map precomputed), 4 maps at a time where the row offsets fit 32 bits; the
// weight replaces the time in fr. The rows a frame or two ahead are prefetched (a map's
// source advances about a row a frame; its rows lie anywhere in the database).
inline void row_positions(const MapsSoA& sm, std::size_t n, double rate, std::size_t K, double* fr, const float** pa,
                          const float** pb) {
  constexpr int kAhead = 4;  // rows
  std::size_t s = 0;
  if (sm.i0max32) {
    const V4d zero = {}, vrate = {rate, rate, rate, rate};
    const auto k32 = static_cast<std::int32_t>(K);
    const V4i kk = {k32, k32, k32, k32}, one = {1, 1, 1, 1};
    for (; s + 4 <= n; s += 4) {
      V4d r = loadv<V4d>(fr + s) * vrate;
      r = r > zero ? r : zero;  // NaN -> 0
      const V4d last = loadv<V4d>(sm.last + s);
      r = r > last ? last : r;
      V4i i0 = __builtin_convertvector(r, V4i);  // == floor(r): r >= 0 here
      const V4i i0max = loadv<V4i>(sm.i0max32 + s), i1max = loadv<V4i>(sm.i1max32 + s);
      i0 = i0 > i0max ? i0max : i0;
      const V4i i0n = i0 + one;
      const V4i i1 = i0n < i1max ? i0n : i1max;
      storev(fr + s, r - __builtin_convertvector(i0, V4d));
      const V4l base = loadv<V4l>(sm.base_addr + s);
      const V4l a = base + __builtin_convertvector(i0 * kk, V4l) * static_cast<std::int64_t>(sizeof(float));
      const V4l b = base + __builtin_convertvector(i1 * kk, V4l) * static_cast<std::int64_t>(sizeof(float));
      storev(pa + s, a);
      storev(pb + s, b);
    }
  }
  for (; s < n; ++s) {
    double r = fr[s] * rate;
    if (!(r > 0.0)) r = 0.0;
    if (r > sm.last[s]) r = sm.last[s];
    std::int64_t i0 = static_cast<std::int64_t>(r);  // == floor(r): r >= 0 here
    if (i0 > sm.i0max[s]) i0 = sm.i0max[s];
    const std::int64_t i1 = i0 + 1 < sm.i1max[s] ? i0 + 1 : sm.i1max[s];
    fr[s] = r - static_cast<double>(i0);
    pa[s] = sm.base[s] + static_cast<std::size_t>(i0) * K;
    pb[s] = sm.base[s] + static_cast<std::size_t>(i1) * K;
  }
  const std::uintptr_t ahead = kAhead * K * sizeof(float), end = (K - 1) * sizeof(float);
  for (s = 0; s < n; ++s) {
    const std::uintptr_t q = reinterpret_cast<std::uintptr_t>(pb[s]) + ahead;
    __builtin_prefetch(reinterpret_cast<const void*>(q));
    __builtin_prefetch(reinterpret_cast<const void*>(q + end));
  }
}

inline void blend_body(const Context& cx, const double* bounds, const Piece& pc, const WarpMap* maps,
                       std::size_t n_maps, int j0, int j1, const int* codes, const std::size_t* lo, double* acc,
                       double* wsum, std::size_t base, const MapsSoA& sm, const float** pa, const float** pb,
                       double* fr, const double* cos_u) {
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
      if (wb.mode != 2) {
        const double* ya = sm.y + static_cast<std::size_t>(wb.mode == 0 ? 0 : nk - 1) * n_maps;
        for (std::size_t s = 0; s < n_maps; ++s) fr[s] = ya[s];
      } else if (kind == Warp::kC0) {
        const double u = wb.u;
        const double* y1 = yk + n_maps;
        for (std::size_t s = 0; s < n_maps; ++s) fr[s] = yk[s] + u * (y1[s] - yk[s]);
      } else {
        const double h00 = wb.h00, h10h = wb.h10h, h01 = wb.h01, h11h = wb.h11h;
        const double *y1 = yk + n_maps, *m1 = mk + n_maps;
        for (std::size_t s = 0; s < n_maps; ++s) fr[s] = h00 * yk[s] + h10h * mk[s] + h01 * y1[s] + h11h * m1[s];
      }
      row_positions(sm, n_maps, rate, K, fr, pa, pb);
      double* out = acc + (f - base) * K;
      if (n_maps == 1) {
        const float *a = pa[0], *b = pb[0];
        const double fr0 = fr[0];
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
      for (; c0 + 40 <= K; c0 += 40) blend_block<5, 0>(pa, pb, fr, n_maps, c0, mean, inv_n, w, out);
      switch ((K - c0) / 4) {  // the rest (< 40) in one pass: 8-PC vectors and one of 4
        case 9:
          blend_block<4, 1>(pa, pb, fr, n_maps, c0, mean, inv_n, w, out);
          break;
        case 8:
          blend_block<4, 0>(pa, pb, fr, n_maps, c0, mean, inv_n, w, out);
          break;
        case 7:
          blend_block<3, 1>(pa, pb, fr, n_maps, c0, mean, inv_n, w, out);
          break;
        case 6:
          blend_block<3, 0>(pa, pb, fr, n_maps, c0, mean, inv_n, w, out);
          break;
        case 5:
          blend_block<2, 1>(pa, pb, fr, n_maps, c0, mean, inv_n, w, out);
          break;
        case 4:
          blend_block<2, 0>(pa, pb, fr, n_maps, c0, mean, inv_n, w, out);
          break;
        case 3:
          blend_block<1, 1>(pa, pb, fr, n_maps, c0, mean, inv_n, w, out);
          break;
        case 2:
          blend_block<1, 0>(pa, pb, fr, n_maps, c0, mean, inv_n, w, out);
          break;
        case 1:
          blend_block<0, 1>(pa, pb, fr, n_maps, c0, mean, inv_n, w, out);
          break;
        default:
          break;
      }
      c0 += (K - c0) / 4 * 4;
      for (; c0 < K; ++c0) {  // the last (< 4) PCs: the same arithmetic one at a time
        float v = 0.0f;
        for (std::size_t s = 0; s < n_maps; ++s) {
          const float x0 = pa[s][c0];
          v += x0 + static_cast<float>(fr[s]) * (pb[s][c0] - x0);
        }
        out[c0] += w * (mean ? static_cast<double>(v) * inv_n : static_cast<double>(v));
      }
      wsum[f - base] += w;
    }
  }
}
