/* composite_avx2.c: the compositing loop with the 8-lane AVX2 span kernel
 * (composite_simd.h).  This file alone is compiled with -mavx2 -mbmi2 and
 * -ffp-contract=off (the Makefile), and composite.c calls it only on a CPU
 * that has them. */
#include "sw_composite.h"

#if SW_COMPOSITE_X86
#include <immintrin.h>

#include "composite_int.h"

typedef __m256 sw__vf;
typedef __m256i sw__vi;
typedef __m256i sw__vm;   /* all ones in the lanes that are on */

#include "composite_lanes256.h"
/* Fewer open lanes than this go one pixel at a time (measured). */
#define SW__MIN_LANES 3
#define SW__GT(a, b) SW__AS_I(_mm256_cmp_ps(a, b, _CMP_GT_OQ))
#define SW__GE(a, b) SW__AS_I(_mm256_cmp_ps(a, b, _CMP_GE_OQ))
#define SW__MAND(a, b) _mm256_and_si256(a, b)
#define SW__IEQ(a, b) _mm256_cmpeq_epi32(a, b)
#define SW__PERM(v, idx) _mm256_permutevar8x32_ps(v, idx)
#define SW__MPERM(m, idx) _mm256_permutevar8x32_epi32(m, idx)
#define SW__PERM_I(v, idx) _mm256_permutevar8x32_epi32(v, idx)
/* Two vectors' lanes by an index of 0..15: bit 3 picks b (blendv reads
 * the sign bit). */
#define SW__PERM2(a, b, idx)                                                          \
  _mm256_blendv_ps(_mm256_permutevar8x32_ps(a, idx), _mm256_permutevar8x32_ps(b, idx), \
                   _mm256_castsi256_ps(_mm256_slli_epi32(idx, 28)))
#define SW__PERM2_I(a, b, idx) SW__AS_I(SW__PERM2(SW__AS_F(a), SW__AS_F(b), idx))
#define SW__MBITS(m) ((unsigned)_mm256_movemask_ps(SW__AS_F(m)))
/* m ? b : a */
#define SW__SEL(m, a, b) _mm256_blendv_ps(a, b, SW__AS_F(m))
#define SW__LOAD_F(p) _mm256_loadu_ps(p)
#define SW__STORE_F(p, v) _mm256_storeu_ps(p, v)
#define SW__LOAD_F_M(m, p) _mm256_maskload_ps(p, m)
#define SW__STORE_F_M(m, p, v) _mm256_maskstore_ps(p, m, v)
#define SW__LOAD_I(p) _mm256_loadu_si256((const __m256i *)(const void *)(p))
#define SW__STORE_I(p, v) _mm256_storeu_si256((__m256i *)(void *)(p), v)
/* Masked loads read nothing in the lanes that are off. */
#define SW__LOAD_I_M(m, p) _mm256_maskload_epi32((const int *)(const void *)(p), m)
#define SW__LOAD_U16(p) _mm256_cvtepu16_epi32(_mm_loadu_si128((const __m128i *)(const void *)(p)))
#define SW__GATHER_I(m, base, idx, scale) \
  _mm256_mask_i32gather_epi32(_mm256_setzero_si256(), (const int *)(const void *)(base), idx, m, scale)
#define SW__GATHER_F(m, base, idx, scale) \
  _mm256_mask_i32gather_ps(_mm256_setzero_ps(), base, idx, SW__AS_F(m), scale)

static inline sw__vm
sw__mfrom(unsigned bits)
{
  const __m256i sel = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
  return _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32((int)bits), sel), sel);
}
#define SW__MFROM(bits) sw__mfrom(bits)

/* The first n lanes (none for n <= 0). */
static inline sw__vm
sw__mfirst(long n)
{
  const int k = n < 0 ? 0 : (n > 8 ? 8 : (int)n);
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(k), SW__IOTA);
}
#define SW__MFIRST(n) sw__mfirst(n)

/* A side's codes (16-bit) or length codes (8-bit) from p, a lane each,
 * the first n of 8 (the rest 0).  AVX2 has no 8- or 16-bit masked load: the
 * 32-bit words that hold them are loaded masked (an array starts 4-byte
 * aligned and is a whole number of words, sw_classify.h, so every word
 * that holds one of its elements lies in it) and each lane takes its
 * element by a permute and a shift. */
static inline __m256i
sw__load_sub(const void *p, long n, int lg)
{
  const int k = n < 0 ? 0 : (n > 8 ? 8 : (int)n);
  const uintptr_t a = (uintptr_t)p;
  const int esz = 4 >> lg;   /* 2 (lg 1) or 1 (lg 2) bytes an element */
  const int o = (int)((a & 3u) / (unsigned)esz);
  const int nw = (o + k + (1 << lg) - 1) >> lg;
  const __m256i w = _mm256_maskload_epi32((const int *)(const void *)(a - (uintptr_t)(o * esz)),
                                          sw__mfirst(nw));
  const __m256i pos = _mm256_add_epi32(SW__IOTA, _mm256_set1_epi32(o));
  const __m256i v = _mm256_permutevar8x32_epi32(w, _mm256_srli_epi32(pos, lg));
  const __m256i sh = _mm256_slli_epi32(_mm256_and_si256(pos, _mm256_set1_epi32((1 << lg) - 1)),
                                       lg == 1 ? 4 : 3);
  const __m256i e = _mm256_and_si256(_mm256_srlv_epi32(v, sh),
                                     _mm256_set1_epi32(lg == 1 ? 0xffff : 0xff));
  return _mm256_and_si256(e, sw__mfirst(k));
}
#define SW__LOAD_C16(m, p, n) ((void)(m), sw__load_sub(p, n, 1))
#define SW__LOAD_C8(m, p, n) ((void)(m), sw__load_sub(p, n, 2))

/* Four lanes' positions (sw__cell): the cell, clamped to the run, and the
 * weight in double as the scalar loop takes it. */
static inline void
sw__pos4(const sw__span *s, long u, __m128i *rel, __m128 *wi)
{
  const __m256d x = _mm256_add_pd(
      _mm256_mul_pd(_mm256_cvtepi32_pd(_mm_add_epi32(_mm_set1_epi32((int)u),
                                                     _mm_setr_epi32(0, 1, 2, 3))),
                    _mm256_set1_pd(s->inv0)),
      _mm256_set1_pd(s->o0));
  __m128i c = _mm_sub_epi32(
      _mm256_cvttpd_epi32(_mm256_add_pd(_mm256_add_pd(x, _mm256_set1_pd(SW_FACTOR_SNAP)),
                                        _mm256_set1_pd(1.0))),
      _mm_set1_epi32(1));
  c = _mm_min_epi32(_mm_max_epi32(c, _mm_set1_epi32((int)s->c0)), _mm_set1_epi32((int)s->c1));
  __m256d wd = _mm256_sub_pd(x, _mm256_cvtepi32_pd(c));
  /* max and min return their second operand on ties: -0 becomes +0, as
   * the scalar test wd <= 0 gives. */
  wd = _mm256_min_pd(_mm256_max_pd(wd, _mm256_setzero_pd()), _mm256_set1_pd(1.0));
  *wi = _mm256_cvtpd_ps(wd);
  *rel = _mm_sub_epi32(c, _mm_set1_epi32((int)s->c0));
}

static inline void
sw__pos(const sw__span *s, long u, sw__vi *rel, sw__vf *wi)
{
  __m128i r0, r1;
  __m128 w0, w1;
  sw__pos4(s, u, &r0, &w0);
  sw__pos4(s, u + 4, &r1, &w1);
  *rel = _mm256_set_m128i(r1, r0);
  *wi = _mm256_set_m128(w1, w0);
}
#define SW__POS(s, u, rel, wi) sw__pos(s, u, rel, wi)

/* The lanes' table entries, unshaded (composite_lanes256.h). */
#define SW__TAB_LANES(tab, idx, m, ch, out) sw__tab_lanes8(tab, _mm256_and_si256(idx, m), ch, out)

#include "composite_simd.h"

#define SW__ROWS_NAME sw__composite_rows_avx2
#define SW__ROWS_LINKAGE
#define SW__SPAN sw__span_vec
#include "composite_int.h"
#endif
