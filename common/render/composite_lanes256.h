/* composite_lanes256.h: the 256-bit lane macros the AVX2 kernel
 * (composite_avx2.c) and the 8-lane AVX-512VL copy (composite_avx512.c)
 * share: widths, constants, arithmetic and conversions, the same
 * intrinsics in both, and the unshaded table's whole-entry loads.  Each
 * includer defines the rest (masks, compares, permutes, loads), which
 * differ: AVX2 masks are vectors, AVX-512VL's are __mmask8.
 * composite_avx512.c #undefs the macros before its 16-lane ones, so this
 * header has no include guard (each file includes it once). */
#define SW__L 8
#define SW__LMASK 0xffu
#define SW__F1(x) _mm256_set1_ps(x)
#define SW__I1(x) _mm256_set1_epi32(x)
#define SW__IOTA _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7)
#define SW__ADD(a, b) _mm256_add_ps(a, b)
#define SW__SUB(a, b) _mm256_sub_ps(a, b)
#define SW__MUL(a, b) _mm256_mul_ps(a, b)
#define SW__AS_I(a) _mm256_castps_si256(a)
#define SW__AS_F(a) _mm256_castsi256_ps(a)
#define SW__ABS(a) SW__AS_F(_mm256_and_si256(SW__AS_I(a), SW__I1(INT32_MAX)))
#define SW__NEG(a) SW__AS_F(_mm256_xor_si256(SW__AS_I(a), SW__I1(INT32_MIN)))
#define SW__IADD(a, b) _mm256_add_epi32(a, b)
#define SW__ISUB(a, b) _mm256_sub_epi32(a, b)
#define SW__IMUL(a, b) _mm256_mullo_epi32(a, b)
#define SW__IAND(a, b) _mm256_and_si256(a, b)
#define SW__IOR(a, b) _mm256_or_si256(a, b)
#define SW__ISRL(a, n) _mm256_srli_epi32(a, n)
#define SW__ISLL(a, n) _mm256_slli_epi32(a, n)
#define SW__CVT_IF(a) _mm256_cvtepi32_ps(a)
#define SW__CVTT_FI(a) _mm256_cvttps_epi32(a)

/* The table entries of eight lanes, unshaded: 1 + ch floats at tab +
 * idx (alpha, then the colour; the lanes that are off given idx 0, so they
 * read entry 0), out[0] the alphas and out[1 + c] channel c.  A load a
 * lane and a transpose instead of four (two) gathers (composite_avx512.c
 * says why); the AVX2 kernel and the 8-lane AVX-512VL copy both use it. */
static inline void
sw__tab_lanes8(const float *tab, __m256i idx, int ch, __m256 out[4])
{
  int32_t r[8];
  _mm256_storeu_si256((__m256i *)(void *)r, idx);
  if (ch == 3) {
    /* x[q] holds lane 4j + q's entry in its 128-bit half j. */
    __m256 x[4];
    for (int q = 0; q < 4; q++)
      x[q] = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(tab + r[q])),
                                  _mm_loadu_ps(tab + r[4 + q]), 1);
    const __m256 t0 = _mm256_unpacklo_ps(x[0], x[1]), t1 = _mm256_unpackhi_ps(x[0], x[1]);
    const __m256 t2 = _mm256_unpacklo_ps(x[2], x[3]), t3 = _mm256_unpackhi_ps(x[2], x[3]);
    out[0] = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(1, 0, 1, 0));
    out[1] = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(3, 2, 3, 2));
    out[2] = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(1, 0, 1, 0));
    out[3] = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(3, 2, 3, 2));
    return;
  }
  /* Two floats an entry: lanes 2p and 2p + 1 share a 128-bit load. */
  __m128 e[4];
  for (int p = 0; p < 4; p++)
    e[p] = _mm_castpd_ps(_mm_loadh_pd(_mm_load_sd((const double *)(const void *)(tab + r[2 * p])),
                                      (const double *)(const void *)(tab + r[2 * p + 1])));
  /* y0 = lanes 0, 1 | 4, 5; y1 = lanes 2, 3 | 6, 7: the even (odd) floats
   * of each half, in order. */
  const __m256 y0 = _mm256_insertf128_ps(_mm256_castps128_ps256(e[0]), e[2], 1);
  const __m256 y1 = _mm256_insertf128_ps(_mm256_castps128_ps256(e[1]), e[3], 1);
  out[0] = _mm256_shuffle_ps(y0, y1, _MM_SHUFFLE(2, 0, 2, 0));
  out[1] = _mm256_shuffle_ps(y0, y1, _MM_SHUFFLE(3, 1, 3, 1));
}
