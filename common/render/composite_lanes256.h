/* composite_lanes256.h: the 256-bit lane macros the AVX2 kernel
 * (composite_avx2.c) and the 8-lane AVX-512VL copy (composite_avx512.c)
 * share: widths, constants, arithmetic and conversions, the same
 * intrinsics in both.  Each includer defines the rest (masks, compares,
 * permutes, loads), which differ: AVX2 masks are vectors, AVX-512VL's are
 * __mmask8.  composite_avx512.c #undefs them all before its 16-lane
 * macros, so this header has no include guard. */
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
