/* composite_avx512.c: the compositing loop with the AVX-512 span kernel
 * (composite_simd.h), 16 lanes, and 8 (AVX-512VL) for a group with at most
 * 8 pixels of its run left.  This file alone is compiled with
 * -mavx512f -mavx512bw -mavx512vl -mavx512dq -mbmi2 and -ffp-contract=off
 * (the Makefile), and composite.c calls it only on a CPU that has them. */
#include "sw_composite.h"

#if SW_COMPOSITE_X86
#include <immintrin.h>

#include "composite_int.h"

/* The bits of the first n lanes (none for n <= 0), of 16 at most. */
static inline unsigned
sw__mfirst(long n)
{
  return (unsigned)(n >= 16 ? 0xffffu : n <= 0 ? 0u : (1u << n) - 1u);
}
/* Eight lanes' positions (sw__cell): the cell, clamped to the run, and the
 * weight in double as the scalar loop takes it. */
static inline void
sw__pos8(const sw__span *s, long u, __m256i *rel, __m256 *wi)
{
  const __m512d x = _mm512_add_pd(
      _mm512_mul_pd(_mm512_cvtepi32_pd(_mm256_add_epi32(_mm256_set1_epi32((int)u),
                                                        _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7))),
                    _mm512_set1_pd(s->inv0)),
      _mm512_set1_pd(s->o0));
  __m256i c = _mm256_sub_epi32(
      _mm512_cvttpd_epi32(_mm512_add_pd(_mm512_add_pd(x, _mm512_set1_pd(SW_FACTOR_SNAP)),
                                        _mm512_set1_pd(1.0))),
      _mm256_set1_epi32(1));
  c = _mm256_min_epi32(_mm256_max_epi32(c, _mm256_set1_epi32((int)s->c0)),
                       _mm256_set1_epi32((int)s->c1));
  __m512d wd = _mm512_sub_pd(x, _mm512_cvtepi32_pd(c));
  /* max and min return their second operand on ties: -0 becomes +0, as
   * the scalar test wd <= 0 gives. */
  wd = _mm512_min_pd(_mm512_max_pd(wd, _mm512_setzero_pd()), _mm512_set1_pd(1.0));
  *wi = _mm512_cvtpd_ps(wd);
  *rel = _mm256_sub_epi32(c, _mm256_set1_epi32((int)s->c0));
}

/* Gray tables: the (alpha, colour) pairs at float idx of eight lanes in
 * one 64-bit gather, split into alphas and colours (0 where m is off). */
static inline void
sw__gather_ac8(__mmask8 m, const float *tab, __m256i idx, __m256 *a, __m256 *c)
{
  const __m512i g = _mm512_mask_i32gather_epi64(_mm512_setzero_si512(), m, idx, (const void *)tab, 4);
  *a = _mm256_castsi256_ps(_mm512_cvtepi64_epi32(g));
  *c = _mm256_castsi256_ps(_mm512_cvtepi64_epi32(_mm512_srli_epi64(g, 32)));
}

/* The same for sixteen lanes: two gathers of eight. */
static inline void
sw__gather_ac(__mmask16 m, const float *tab, __m512i idx, __m512 *a, __m512 *c)
{
  const __m512i lo = _mm512_mask_i32gather_epi64(_mm512_setzero_si512(), (__mmask8)m,
                                                 _mm512_castsi512_si256(idx), (const void *)tab, 4);
  const __m512i hi = _mm512_mask_i32gather_epi64(_mm512_setzero_si512(), (__mmask8)(m >> 8),
                                                 _mm512_extracti64x4_epi64(idx, 1), (const void *)tab, 4);
  const __m512i ev = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  *a = _mm512_castsi512_ps(_mm512_permutex2var_epi32(lo, ev, hi));
  *c = _mm512_castsi512_ps(_mm512_permutex2var_epi32(lo, _mm512_add_epi32(ev, _mm512_set1_epi32(1)), hi));
}

/* ---- 8 lanes (AVX-512VL): groups with at most 8 pixels of their run
 * left, most of a bone scene's (composite_simd.h). ---- */
#define sw__vf __m256
#define sw__vi __m256i
#define sw__vm __mmask8
#include "composite_lanes256.h"
#define SW__MIN_LANES 3
#define SW__GT(a, b) _mm256_cmp_ps_mask(a, b, _CMP_GT_OQ)
#define SW__GE(a, b) _mm256_cmp_ps_mask(a, b, _CMP_GE_OQ)
#define SW__MAND(a, b) ((sw__vm)((a) & (b)))
#define SW__IEQ(a, b) _mm256_cmpeq_epi32_mask(a, b)
#define SW__PERM(v, idx) _mm256_permutexvar_ps(idx, v)
#define SW__MPERM(m, idx) _mm256_movepi32_mask(_mm256_permutexvar_epi32(idx, _mm256_movm_epi32(m)))
#define SW__PERM_I(v, idx) _mm256_permutexvar_epi32(idx, v)
#define SW__PERM2(a, b, idx) _mm256_permutex2var_ps(a, idx, b)
#define SW__PERM2_I(a, b, idx) _mm256_permutex2var_epi32(a, idx, b)
#define SW__MBITS(m) ((unsigned)(m))
#define SW__MFROM(bits) ((sw__vm)(bits))
#define SW__MFIRST(n) ((sw__vm)sw__mfirst(n))
#define SW__SEL(m, a, b) _mm256_mask_blend_ps(m, a, b)
#define SW__LOAD_F(p) _mm256_loadu_ps(p)
#define SW__STORE_F(p, v) _mm256_storeu_ps(p, v)
#define SW__LOAD_F_M(m, p) _mm256_maskz_loadu_ps(m, p)
#define SW__STORE_F_M(m, p, v) _mm256_mask_storeu_ps(p, m, v)
#define SW__STORE_I(p, v) _mm256_storeu_si256((__m256i *)(void *)(p), v)
#define SW__LOAD_I_M(m, p) _mm256_maskz_loadu_epi32(m, (const void *)(p))
#define SW__LOAD_C16(m, p, n) ((void)(n), _mm256_cvtepu16_epi32(_mm_maskz_loadu_epi16(m, (const void *)(p))))
#define SW__LOAD_C8(m, p, n) ((void)(n), _mm256_cvtepu8_epi32(_mm_maskz_loadu_epi8((__mmask16)(m), (const void *)(p))))
#define SW__GATHER_F(m, base, idx, scale) \
  _mm256_mmask_i32gather_ps(_mm256_setzero_ps(), m, idx, (const void *)(base), scale)
#define SW__POS(s, u, rel, wi) sw__pos8(s, u, rel, wi)
#define SW__GATHER_AC(m, tab, idx, a, c) sw__gather_ac8(m, tab, idx, a, c)
/* The unshaded table entries by a load a lane (composite_lanes256.h):
 * two gathers of eight were the 8-lane group's largest wait on cthead
 * ct-bone. */
#define SW__TAB_LANES(tab, idx, m, ch, out) \
  sw__tab_lanes8(tab, _mm256_maskz_mov_epi32(m, idx), ch, out)
#define SW__V(name) name##_8
#include "composite_simd.h"
#undef sw__vf
#undef sw__vi
#undef sw__vm
#undef SW__L
#undef SW__MIN_LANES
#undef SW__LMASK
#undef SW__F1
#undef SW__I1
#undef SW__IOTA
#undef SW__ADD
#undef SW__SUB
#undef SW__MUL
#undef SW__AS_I
#undef SW__AS_F
#undef SW__ABS
#undef SW__NEG
#undef SW__IADD
#undef SW__ISUB
#undef SW__IMUL
#undef SW__IAND
#undef SW__IOR
#undef SW__ISRL
#undef SW__ISLL
#undef SW__CVT_IF
#undef SW__CVTT_FI
#undef SW__GT
#undef SW__GE
#undef SW__MAND
#undef SW__IEQ
#undef SW__PERM
#undef SW__MPERM
#undef SW__PERM_I
#undef SW__PERM2
#undef SW__PERM2_I
#undef SW__MBITS
#undef SW__MFROM
#undef SW__MFIRST
#undef SW__SEL
#undef SW__LOAD_F
#undef SW__STORE_F
#undef SW__LOAD_F_M
#undef SW__STORE_F_M
#undef SW__STORE_I
#undef SW__LOAD_I_M
#undef SW__LOAD_C16
#undef SW__LOAD_C8
#undef SW__GATHER_F
#undef SW__POS
#undef SW__GATHER_AC
#undef SW__TAB_LANES

/* ---- 16 lanes. ---- */
#define sw__vf __m512
#define sw__vi __m512i
#define sw__vm __mmask16

#define SW__L 16
/* Fewer open lanes than this go one pixel at a time (measured). */
#define SW__MIN_LANES 3
#define SW__LMASK 0xffffu
#define SW__F1(x) _mm512_set1_ps(x)
#define SW__I1(x) _mm512_set1_epi32(x)
#define SW__IOTA _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15)
#define SW__ADD(a, b) _mm512_add_ps(a, b)
#define SW__SUB(a, b) _mm512_sub_ps(a, b)
#define SW__MUL(a, b) _mm512_mul_ps(a, b)
#define SW__AS_I(a) _mm512_castps_si512(a)
#define SW__AS_F(a) _mm512_castsi512_ps(a)
#define SW__ABS(a) SW__AS_F(_mm512_and_si512(SW__AS_I(a), SW__I1(INT32_MAX)))
#define SW__NEG(a) SW__AS_F(_mm512_xor_si512(SW__AS_I(a), SW__I1(INT32_MIN)))
#define SW__IADD(a, b) _mm512_add_epi32(a, b)
#define SW__ISUB(a, b) _mm512_sub_epi32(a, b)
#define SW__IMUL(a, b) _mm512_mullo_epi32(a, b)
#define SW__IAND(a, b) _mm512_and_si512(a, b)
#define SW__IOR(a, b) _mm512_or_si512(a, b)
#define SW__ISRL(a, n) _mm512_srli_epi32(a, n)
#define SW__CVT_IF(a) _mm512_cvtepi32_ps(a)
#define SW__CVTT_FI(a) _mm512_cvttps_epi32(a)
#define SW__GT(a, b) _mm512_cmp_ps_mask(a, b, _CMP_GT_OQ)
#define SW__GE(a, b) _mm512_cmp_ps_mask(a, b, _CMP_GE_OQ)
#define SW__MAND(a, b) ((sw__vm)((a) & (b)))
#define SW__IEQ(a, b) _mm512_cmpeq_epi32_mask(a, b)
#define SW__PERM(v, idx) _mm512_permutexvar_ps(idx, v)
#define SW__MPERM(m, idx) _mm512_movepi32_mask(_mm512_permutexvar_epi32(idx, _mm512_movm_epi32(m)))
#define SW__ISLL(a, n) _mm512_slli_epi32(a, n)
#define SW__PERM_I(v, idx) _mm512_permutexvar_epi32(idx, v)
#define SW__PERM2(a, b, idx) _mm512_permutex2var_ps(a, idx, b)
#define SW__PERM2_I(a, b, idx) _mm512_permutex2var_epi32(a, idx, b)
#define SW__MBITS(m) ((unsigned)(m))
#define SW__MFROM(bits) ((sw__vm)(bits))

#define SW__MFIRST(n) ((sw__vm)sw__mfirst(n))
/* m ? b : a */
#define SW__SEL(m, a, b) _mm512_mask_blend_ps(m, a, b)
#define SW__LOAD_F(p) _mm512_loadu_ps(p)
#define SW__STORE_F(p, v) _mm512_storeu_ps(p, v)
#define SW__LOAD_F_M(m, p) _mm512_maskz_loadu_ps(m, p)
#define SW__STORE_F_M(m, p, v) _mm512_mask_storeu_ps(p, m, v)
#define SW__LOAD_I(p) _mm512_loadu_si512((const void *)(p))
#define SW__STORE_I(p, v) _mm512_storeu_si512((void *)(p), v)
/* Masked loads read nothing in the lanes that are off. */
#define SW__LOAD_I_M(m, p) _mm512_maskz_loadu_epi32(m, (const void *)(p))
/* A side's codes (16-bit) or length codes (8-bit), a lane each, masked. */
#define SW__LOAD_C16(m, p, n) ((void)(n), _mm512_cvtepu16_epi32(_mm256_maskz_loadu_epi16(m, (const void *)(p))))
#define SW__LOAD_C8(m, p, n) ((void)(n), _mm512_cvtepu8_epi32(_mm_maskz_loadu_epi8(m, (const void *)(p))))
#define SW__LOAD_U16(p) _mm512_cvtepu16_epi32(_mm256_loadu_si256((const __m256i *)(const void *)(p)))
#define SW__GATHER_I(m, base, idx, scale) \
  _mm512_mask_i32gather_epi32(_mm512_setzero_si512(), m, idx, (const void *)(base), scale)
#define SW__GATHER_F(m, base, idx, scale) \
  _mm512_mask_i32gather_ps(_mm512_setzero_ps(), m, idx, (const void *)(base), scale)

static inline void
sw__pos(const sw__span *s, long u, sw__vi *rel, sw__vf *wi)
{
  __m256i r0, r1;
  __m256 w0, w1;
  sw__pos8(s, u, &r0, &w0);
  sw__pos8(s, u + 8, &r1, &w1);
  *rel = _mm512_inserti64x4(_mm512_castsi256_si512(r0), r1, 1);
  *wi = _mm512_insertf32x8(_mm512_castps256_ps512(w0), w1, 1);
}
#define SW__POS(s, u, rel, wi) sw__pos(s, u, rel, wi)
#define SW__GATHER_AC(m, tab, idx, a, c) sw__gather_ac(m, tab, idx, a, c)

/* The lanes' table entries, unshaded: 1 + ch floats at tab + idx (alpha,
 * then the colour), out[0] the alphas and out[1 + c] channel c.  A load a
 * lane and a transpose, where gathers took four (two) 16-lane gathers:
 * they were the unshaded sample's largest cost on this CPU (README "Issue
 * 13: the walk").  The same floats as the gathers, so the same image.
 * Lanes off in m read entry 0. */
static inline void
sw__tab_lanes(const float *tab, __m512i idx, __mmask16 m, int ch, __m512 out[4])
{
  int32_t r[16];
  _mm512_storeu_si512((void *)r, _mm512_maskz_mov_epi32(m, idx));
  if (ch == 3) {
    /* x[q] holds lane 4j + q's entry in its 128-bit part j. */
    __m512 x[4];
    for (int q = 0; q < 4; q++) {
      const __m256 lo = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(tab + r[q])),
                                             _mm_loadu_ps(tab + r[4 + q]), 1);
      const __m256 hi = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(tab + r[8 + q])),
                                             _mm_loadu_ps(tab + r[12 + q]), 1);
      x[q] = _mm512_insertf32x8(_mm512_castps256_ps512(lo), hi, 1);
    }
    const __m512 t0 = _mm512_unpacklo_ps(x[0], x[1]), t1 = _mm512_unpackhi_ps(x[0], x[1]);
    const __m512 t2 = _mm512_unpacklo_ps(x[2], x[3]), t3 = _mm512_unpackhi_ps(x[2], x[3]);
    out[0] = _mm512_shuffle_ps(t0, t2, _MM_SHUFFLE(1, 0, 1, 0));
    out[1] = _mm512_shuffle_ps(t0, t2, _MM_SHUFFLE(3, 2, 3, 2));
    out[2] = _mm512_shuffle_ps(t1, t3, _MM_SHUFFLE(1, 0, 1, 0));
    out[3] = _mm512_shuffle_ps(t1, t3, _MM_SHUFFLE(3, 2, 3, 2));
    return;
  }
  /* Two floats an entry: lanes 2p and 2p + 1 share a 128-bit load. */
  __m128 e[8];
  for (int p = 0; p < 8; p++)
    e[p] = _mm_castpd_ps(_mm_loadh_pd(_mm_load_sd((const double *)(const void *)(tab + r[2 * p])),
                                      (const double *)(const void *)(tab + r[2 * p + 1])));
  const __m512 y0 = _mm512_insertf32x8(
      _mm512_castps256_ps512(_mm256_insertf128_ps(_mm256_castps128_ps256(e[0]), e[1], 1)),
      _mm256_insertf128_ps(_mm256_castps128_ps256(e[2]), e[3], 1), 1);
  const __m512 y1 = _mm512_insertf32x8(
      _mm512_castps256_ps512(_mm256_insertf128_ps(_mm256_castps128_ps256(e[4]), e[5], 1)),
      _mm256_insertf128_ps(_mm256_castps128_ps256(e[6]), e[7], 1), 1);
  const __m512i even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  out[0] = _mm512_permutex2var_ps(y0, even, y1);
  out[1] = _mm512_permutex2var_ps(y0, _mm512_add_epi32(even, _mm512_set1_epi32(1)), y1);
}
#define SW__TAB_LANES(tab, idx, m, ch, out) sw__tab_lanes(tab, idx, m, ch, out)

#define SW__NARROW 1
#include "composite_simd.h"

#define SW__ROWS_NAME sw__composite_rows_avx512
#define SW__ROWS_LINKAGE
#define SW__SPAN sw__span_vec
#include "composite_int.h"
#endif
