// Internal: the body of thinkhead::join_costs (selection.cpp), included once for the baseline
// build and once under `#pragma GCC target("avx2")`, each in its own namespace; no std::
// templates are instantiated here (an instantiation under the AVX2 pragma could be the one the
// linker keeps).
//
// Register-blocked: 2 rows of A x 8 columns of Bt at a time (4-double vectors: 2 a row), each
// sum taken over d in order 0..dim-1 exactly as the plain loop does (no fused multiply-add, so
// the results are bit-identical to it, in either build); the blocks keep the 16 sums in
// registers and use every loaded value 2 or 8 times. Then 2 x 1 blocks and single rows.
inline void join_costs_body(const double* A, std::size_t ca, const double* Bt, std::size_t cb, std::size_t dim,
                            double scale, std::int64_t* out) {
  std::size_t a = 0;
  for (; a + 2 <= ca; a += 2) {
    const double* a0 = A + a * dim;
    const double* a1 = a0 + dim;
    std::int64_t* o0 = out + a * cb;
    std::int64_t* o1 = o0 + cb;
    std::size_t b = 0;
    for (; b + 8 <= cb; b += 8) {
      V4d s00 = {}, s01 = {}, s10 = {}, s11 = {};
      const double* br = Bt + b;
      for (std::size_t d = 0; d < dim; ++d, br += cb) {
        const double v0 = a0[d], v1 = a1[d];
        const V4d b0 = load4d(br), b1 = load4d(br + 4);
        V4d t;
        t = v0 - b0;
        s00 += t * t;
        t = v0 - b1;
        s01 += t * t;
        t = v1 - b0;
        s10 += t * t;
        t = v1 - b1;
        s11 += t * t;
      }
      for (int q = 0; q < 4; ++q) {
        o0[b + q] = detail::quantise(scale * s00[q]);
        o0[b + 4 + q] = detail::quantise(scale * s01[q]);
        o1[b + q] = detail::quantise(scale * s10[q]);
        o1[b + 4 + q] = detail::quantise(scale * s11[q]);
      }
    }
    for (; b < cb; ++b) {
      double s0 = 0, s1 = 0;
      for (std::size_t d = 0; d < dim; ++d) {
        const double x = Bt[d * cb + b];
        double t = a0[d] - x;
        s0 += t * t;
        t = a1[d] - x;
        s1 += t * t;
      }
      o0[b] = detail::quantise(scale * s0);
      o1[b] = detail::quantise(scale * s1);
    }
  }
  for (; a < ca; ++a) {
    const double* ar = A + a * dim;
    std::int64_t* o = out + a * cb;
    for (std::size_t b = 0; b < cb; ++b) {
      double s0 = 0;
      for (std::size_t d = 0; d < dim; ++d) {
        const double t = ar[d] - Bt[d * cb + b];
        s0 += t * t;
      }
      o[b] = detail::quantise(scale * s0);
    }
  }
}
