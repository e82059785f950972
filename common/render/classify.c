/* classify.c: transfer-function tables and the gradient codes (the
 * encodings that use them are built in encode.c). */
#include "sw_classify.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

int
sw_classifier_init(sw_classifier *c, const sw_volume *vol, const sw_tf *tf,
                   size_t bins, sw_diag *diag)
{
  memset(c, 0, sizeof *c);
  if (tf->channels != 1 && tf->channels != 3)
    return sw_diag_set(diag, SW_EINVAL, "classify: transfer function has %d channels",
                       tf->channels);
  if (bins == 0)
    bins = SW_CLASSIFY_DEFAULT_BINS;
  if (bins < 2 || bins > SW_CLASSIFY_MAX_BINS)
    return sw_diag_set(diag, SW_ERANGE, "classify: table size %zu is outside [2, %d]",
                       bins, SW_CLASSIFY_MAX_BINS);
  double range = vol->vmax - vol->vmin;
  if (!isfinite(range) || range < 0)
    return sw_diag_set(diag, SW_ERANGE, "classify: volume value range is not finite");
  c->channels = tf->channels;
  c->vmin = vol->vmin;
  if (vol->type != SW_TYPE_FLOAT32 && range <= 65535.0)
    c->qscale = 1.0;   /* integer data: codes are the values themselves, exactly */
  else
    c->qscale = range > 0 ? 65535.0 / range : 1.0;
  c->qmax = (uint32_t)lrint(range * c->qscale);
  if (c->qmax == 0)
    bins = 1;
  c->bins = bins;
  c->tscale = c->qmax ? (float)((double)(bins - 1) / c->qmax) : 0.0f;

  c->alpha = malloc(bins * sizeof *c->alpha);
  c->color = malloc(bins * (size_t)c->channels * sizeof *c->color);
  if (!c->alpha || !c->color) {
    sw_classifier_destroy(c);
    return sw_diag_set(diag, SW_ENOMEM, "classify: out of memory for %zu bins", bins);
  }
  for (size_t b = 0; b < bins; b++) {
    double q = c->tscale > 0 ? (double)b / c->tscale : 0.0;
    double v = c->vmin + q / c->qscale;
    double col[3];
    sw_tf_eval(tf, v, &c->alpha[b], col);
    for (int ch = 0; ch < c->channels; ch++)
      c->color[b * (size_t)c->channels + (size_t)ch] = (float)col[ch];
  }
  return sw_classifier_finish(c, diag);
}

int
sw_classifier_finish(sw_classifier *c, sw_diag *diag)
{
  size_t bins = c->bins;
  c->nz_prefix = malloc((bins + 1) * sizeof *c->nz_prefix);
  /* Per-code views of the prefix counts, so that testing a cell is two
   * loads, and zero runs: maximal runs of bins with alpha 0, numbered in
   * order (a code whose bin has alpha > 0 gets -1). */
  c->nz_lo = malloc(((size_t)c->qmax + 1) * sizeof *c->nz_lo);
  c->nz_hi = malloc(((size_t)c->qmax + 1) * sizeof *c->nz_hi);
  c->zrun = malloc(((size_t)c->qmax + 1) * sizeof *c->zrun);
  if (!c->nz_prefix || !c->nz_lo || !c->nz_hi || !c->zrun) {
    sw_classifier_destroy(c);
    return sw_diag_set(diag, SW_ENOMEM, "classify: out of memory for %u codes", c->qmax + 1);
  }
  c->nz_prefix[0] = 0;
  for (size_t b = 0; b < bins; b++)
    c->nz_prefix[b + 1] = c->nz_prefix[b] + (c->alpha[b] > 0.0);
  for (uint32_t q = 0; q <= c->qmax; q++) {
    /* bin(q) exactly as the compositor rounds its samples; the clamp only
     * guards the bounds against a tscale from outside. */
    uint32_t b = (uint32_t)((float)q * c->tscale + 0.5f);
    if (b > bins - 1)
      b = (uint32_t)(bins - 1);
    c->nz_lo[q] = c->nz_prefix[b];
    c->nz_hi[q] = c->nz_prefix[b + 1];
    /* Bins below b with alpha > 0 separate the zero runs before b. */
    c->zrun[q] = c->alpha[b] > 0.0 ? -1 : (int32_t)c->nz_prefix[b];
  }
  return 0;
}

void
sw_classifier_destroy(sw_classifier *c)
{
  free(c->alpha);
  free(c->color);
  free(c->nz_prefix);
  free(c->nz_lo);
  free(c->nz_hi);
  free(c->zrun);
  c->zrun = NULL;
  c->nz_lo = NULL;
  c->nz_hi = NULL;
  c->alpha = NULL;
  c->color = NULL;
  c->nz_prefix = NULL;
}

void
sw_classifier_tables(const sw_classifier *c, double delta, float *full, float *half)
{
  size_t stride = 1 + (size_t)c->channels;
  for (size_t b = 0; b < c->bins; b++) {
    double a = c->alpha[b];
    double l = a < 1.0 ? log1p(-a) : -INFINITY;
    double af = a > 0 ? -expm1(delta * l) : 0.0;
    double ah = a > 0 ? -expm1(0.5 * delta * l) : 0.0;
    float *f = full + b * stride, *h = half + b * stride;
    f[0] = (float)af;
    h[0] = (float)ah;
    for (size_t ch = 0; ch < stride - 1; ch++) {
      double col = c->color[b * (stride - 1) + ch];
      f[1 + ch] = (float)(af * col);
      h[1 + ch] = (float)(ah * col);
    }
  }
}

/* The midpoints of the SW_GRAD_STEPS log steps of an octave, 2^((i+0.5)/8)
 * rounded to float: a length's mantissa at or above mid[i] is past step i.
 * One table for the scalar, SSE2 and AVX2 coders, which give the same codes. */
static const float sw__grad_mid[SW_GRAD_STEPS] = {
  1.04427378f, 1.13878863f, 1.24185781f, 1.35425555f,
  1.47682651f, 1.61049033f, 1.75625216f, 1.91520656f,
};

void
sw_grad_code(float gx, float gy, float gz, double scale, uint16_t *dir, uint8_t *len)
{
  float l1 = fabsf(gx) + fabsf(gy) + fabsf(gz);
  if (!(l1 > 0.0f)) {
    *dir = 0;
    *len = 0;
    return;
  }
  float x = gx / l1, y = gy / l1;
  if (gz < 0.0f) {   /* the lower half folds over the diamond's corners */
    float fx = (1.0f - fabsf(y)) * (x < 0.0f ? -1.0f : 1.0f);
    float fy = (1.0f - fabsf(x)) * (y < 0.0f ? -1.0f : 1.0f);
    x = fx;
    y = fy;
  }
  /* Rounded to nearest, ties to even, as lrintf does, without its call:
   * for |v| < 2^22, adding and taking away 2^23 leaves v rounded. */
  const float r23 = 8388608.0f;
  long iu = (long)(((x + 1.0f) * 127.5f + r23) - r23), iv = (long)(((y + 1.0f) * 127.5f + r23) - r23);
  iu = iu < 0 ? 0 : (iu > 255 ? 255 : iu);
  iv = iv < 0 ? 0 : (iv > 255 ? 255 : iv);
  *dir = (uint16_t)(iu | iv << 8);
  /* Length on the caller's scale, to the nearest of SW_GRAD_STEPS log steps
   * per octave: the exponent, and the mantissa against the steps' midpoints. */
  float lq = (float)(l1 * scale);
  long code;
  if (!(lq >= 1.17549435e-38f)) {   /* below the normal floats: the smallest code */
    code = 1;
  } else if (!(lq < 3.0e38f)) {
    code = 255;
  } else {
    uint32_t bits;
    memcpy(&bits, &lq, sizeof bits);
    long e = (long)(bits >> 23) - 127;
    uint32_t mb = (bits & 0x7fffffu) | 0x3f800000u;
    float m;
    memcpy(&m, &mb, sizeof m);
    long k = 0;
    for (int i = 0; i < SW_GRAD_STEPS; i++)
      k += m >= sw__grad_mid[i];
    code = SW_GRAD_STEPS * e + k + SW_GRAD_BIAS;
  }
  *len = (uint8_t)(code < 1 ? 1 : (code > 255 ? 255 : code));
}

void
sw_grad_code4(const float g[3][4], double scale, uint32_t out[4])
{
#if defined(__SSE2__)
  /* sw_grad_code's operations lane by lane, in the same order and
   * precision (no contraction: SSE2 has no fused multiply-add), so that
   * every code is the same bit for bit; the special cases are masks. */
  const __m128 gx = _mm_loadu_ps(g[0]), gy = _mm_loadu_ps(g[1]), gz = _mm_loadu_ps(g[2]);
  const __m128 sign = _mm_set1_ps(-0.0f), zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f);
  const __m128 l1 = _mm_add_ps(_mm_add_ps(_mm_andnot_ps(sign, gx), _mm_andnot_ps(sign, gy)),
                               _mm_andnot_ps(sign, gz));
  const __m128 nz = _mm_cmpgt_ps(l1, zero);
  __m128 x = _mm_div_ps(gx, l1), y = _mm_div_ps(gy, l1);
  /* Folded: (1 - |y|) times -1 where x < 0, which flips the sign bit. */
  const __m128 fx = _mm_xor_ps(_mm_sub_ps(one, _mm_andnot_ps(sign, y)),
                               _mm_and_ps(_mm_cmplt_ps(x, zero), sign));
  const __m128 fy = _mm_xor_ps(_mm_sub_ps(one, _mm_andnot_ps(sign, x)),
                               _mm_and_ps(_mm_cmplt_ps(y, zero), sign));
  const __m128 fold = _mm_cmplt_ps(gz, zero);
  x = _mm_or_ps(_mm_and_ps(fold, fx), _mm_andnot_ps(fold, x));
  y = _mm_or_ps(_mm_and_ps(fold, fy), _mm_andnot_ps(fold, y));
  const __m128 r23 = _mm_set1_ps(8388608.0f), h = _mm_set1_ps(127.5f);
  __m128i iu = _mm_cvttps_epi32(_mm_sub_ps(_mm_add_ps(_mm_mul_ps(_mm_add_ps(x, one), h), r23), r23));
  __m128i iv = _mm_cvttps_epi32(_mm_sub_ps(_mm_add_ps(_mm_mul_ps(_mm_add_ps(y, one), h), r23), r23));
  const __m128i z = _mm_setzero_si128(), c255 = _mm_set1_epi32(255);
  iu = _mm_and_si128(iu, _mm_cmpgt_epi32(iu, z));
  iv = _mm_and_si128(iv, _mm_cmpgt_epi32(iv, z));
  __m128i big = _mm_cmpgt_epi32(iu, c255);
  iu = _mm_or_si128(_mm_andnot_si128(big, iu), _mm_and_si128(big, c255));
  big = _mm_cmpgt_epi32(iv, c255);
  iv = _mm_or_si128(_mm_andnot_si128(big, iv), _mm_and_si128(big, c255));
  const __m128i dir = _mm_or_si128(iu, _mm_slli_epi32(iv, 8));
  /* The length: (float)(l1 * scale) in double, two lanes at a time. */
  const __m128d sc = _mm_set1_pd(scale);
  const __m128 lq = _mm_movelh_ps(_mm_cvtpd_ps(_mm_mul_pd(_mm_cvtps_pd(l1), sc)),
                                  _mm_cvtpd_ps(_mm_mul_pd(_mm_cvtps_pd(_mm_movehl_ps(l1, l1)), sc)));
  const __m128i bits = _mm_castps_si128(lq);
  const __m128i e = _mm_sub_epi32(_mm_srli_epi32(bits, 23), _mm_set1_epi32(127));
  const __m128 m = _mm_castsi128_ps(_mm_or_si128(_mm_and_si128(bits, _mm_set1_epi32(0x7fffff)),
                                                 _mm_set1_epi32(0x3f800000)));
  __m128i code = _mm_add_epi32(_mm_slli_epi32(e, 3), _mm_set1_epi32(SW_GRAD_BIAS));
  for (int i = 0; i < SW_GRAD_STEPS; i++)   /* a true compare is -1 */
    code = _mm_sub_epi32(code, _mm_castps_si128(_mm_cmpge_ps(m, _mm_set1_ps(sw__grad_mid[i]))));
  const __m128i c1 = _mm_set1_epi32(1);
  __m128i low = _mm_cmplt_epi32(code, c1);
  code = _mm_or_si128(_mm_andnot_si128(low, code), _mm_and_si128(low, c1));
  big = _mm_cmpgt_epi32(code, c255);
  code = _mm_or_si128(_mm_andnot_si128(big, code), _mm_and_si128(big, c255));
  /* Below the normal floats the smallest code, from 3e38 on the largest. */
  low = _mm_castps_si128(_mm_cmpnge_ps(lq, _mm_set1_ps(1.17549435e-38f)));
  code = _mm_or_si128(_mm_andnot_si128(low, code), _mm_and_si128(low, c1));
  big = _mm_castps_si128(_mm_cmpnlt_ps(lq, _mm_set1_ps(3.0e38f)));
  code = _mm_or_si128(_mm_andnot_si128(big, code), _mm_and_si128(big, c255));
  const __m128i v = _mm_and_si128(_mm_or_si128(dir, _mm_slli_epi32(code, 16)), _mm_castps_si128(nz));
  _mm_storeu_si128((__m128i *)(void *)out, v);
#else
  for (int i = 0; i < 4; i++) {
    uint16_t dir;
    uint8_t len;
    sw_grad_code(g[0][i], g[1][i], g[2][i], scale, &dir, &len);
    out[i] = (uint32_t)dir | (uint32_t)len << 16;
  }
#endif
}

#if defined(__x86_64__) && defined(__SSE2__)
#include <immintrin.h>
#define SW__GRAD8_AVX2 1
/* sw_grad_code4's operations at eight lanes (AVX2 without FMA: the same
 * roundings, so the same codes bit for bit); the compares keep SSE's
 * predicates (ordered, NaN false; cmpnge and cmpnlt unordered, NaN true). */
__attribute__((target("avx2"))) static void
sw__grad_code8_avx2(const float g[3][8], double scale, uint32_t out[8])
{
  const __m256 gx = _mm256_loadu_ps(g[0]), gy = _mm256_loadu_ps(g[1]), gz = _mm256_loadu_ps(g[2]);
  const __m256 sign = _mm256_set1_ps(-0.0f), zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f);
  const __m256 l1 = _mm256_add_ps(_mm256_add_ps(_mm256_andnot_ps(sign, gx), _mm256_andnot_ps(sign, gy)),
                                  _mm256_andnot_ps(sign, gz));
  const __m256 nz = _mm256_cmp_ps(l1, zero, _CMP_GT_OQ);
  __m256 x = _mm256_div_ps(gx, l1), y = _mm256_div_ps(gy, l1);
  const __m256 fx = _mm256_xor_ps(_mm256_sub_ps(one, _mm256_andnot_ps(sign, y)),
                                  _mm256_and_ps(_mm256_cmp_ps(x, zero, _CMP_LT_OQ), sign));
  const __m256 fy = _mm256_xor_ps(_mm256_sub_ps(one, _mm256_andnot_ps(sign, x)),
                                  _mm256_and_ps(_mm256_cmp_ps(y, zero, _CMP_LT_OQ), sign));
  const __m256 fold = _mm256_cmp_ps(gz, zero, _CMP_LT_OQ);
  x = _mm256_blendv_ps(x, fx, fold);
  y = _mm256_blendv_ps(y, fy, fold);
  const __m256 r23 = _mm256_set1_ps(8388608.0f), h = _mm256_set1_ps(127.5f);
  __m256i iu = _mm256_cvttps_epi32(_mm256_sub_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_add_ps(x, one), h), r23), r23));
  __m256i iv = _mm256_cvttps_epi32(_mm256_sub_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_add_ps(y, one), h), r23), r23));
  /* The clamps to [0, 255] as sw_grad_code4's (min and max of int32s). */
  const __m256i z = _mm256_setzero_si256(), c255 = _mm256_set1_epi32(255);
  iu = _mm256_min_epi32(_mm256_max_epi32(iu, z), c255);
  iv = _mm256_min_epi32(_mm256_max_epi32(iv, z), c255);
  const __m256i dir = _mm256_or_si256(iu, _mm256_slli_epi32(iv, 8));
  const __m256d sc = _mm256_set1_pd(scale);
  const __m128 lql = _mm256_cvtpd_ps(_mm256_mul_pd(_mm256_cvtps_pd(_mm256_castps256_ps128(l1)), sc));
  const __m128 lqh = _mm256_cvtpd_ps(_mm256_mul_pd(_mm256_cvtps_pd(_mm256_extractf128_ps(l1, 1)), sc));
  const __m256 lq = _mm256_insertf128_ps(_mm256_castps128_ps256(lql), lqh, 1);
  const __m256i bits = _mm256_castps_si256(lq);
  const __m256i e = _mm256_sub_epi32(_mm256_srli_epi32(bits, 23), _mm256_set1_epi32(127));
  const __m256 m = _mm256_castsi256_ps(_mm256_or_si256(_mm256_and_si256(bits, _mm256_set1_epi32(0x7fffff)),
                                                       _mm256_set1_epi32(0x3f800000)));
  __m256i code = _mm256_add_epi32(_mm256_slli_epi32(e, 3), _mm256_set1_epi32(SW_GRAD_BIAS));
  for (int i = 0; i < SW_GRAD_STEPS; i++)   /* a true compare is -1 */
    code = _mm256_sub_epi32(code, _mm256_castps_si256(_mm256_cmp_ps(m, _mm256_set1_ps(sw__grad_mid[i]), _CMP_GE_OQ)));
  const __m256i c1 = _mm256_set1_epi32(1);
  code = _mm256_min_epi32(_mm256_max_epi32(code, c1), c255);
  const __m256i low = _mm256_castps_si256(_mm256_cmp_ps(lq, _mm256_set1_ps(1.17549435e-38f), _CMP_NGE_UQ));
  code = _mm256_blendv_epi8(code, c1, low);
  const __m256i big = _mm256_castps_si256(_mm256_cmp_ps(lq, _mm256_set1_ps(3.0e38f), _CMP_NLT_UQ));
  code = _mm256_blendv_epi8(code, c255, big);
  const __m256i v = _mm256_and_si256(_mm256_or_si256(dir, _mm256_slli_epi32(code, 16)), _mm256_castps_si256(nz));
  _mm256_storeu_si256((__m256i *)(void *)out, v);
}
#endif

void
sw_grad_code8(const float g[3][8], double scale, uint32_t out[8])
{
#ifdef SW__GRAD8_AVX2
  static int avx2 = -1;   /* every thread finds the same */
  int a = __atomic_load_n(&avx2, __ATOMIC_RELAXED);
  if (a < 0) {
    a = __builtin_cpu_supports("avx2") ? 1 : 0;
    __atomic_store_n(&avx2, a, __ATOMIC_RELAXED);
  }
  if (a) {
    sw__grad_code8_avx2(g, scale, out);
    return;
  }
#endif
  float h[3][4];
  for (int k = 0; k < 2; k++) {
    for (int a3 = 0; a3 < 3; a3++)
      memcpy(h[a3], g[a3] + 4 * k, sizeof h[a3]);
    sw_grad_code4((const float (*)[4])h, scale, out + 4 * k);
  }
}

/* 2^((c - SW_GRAD_BIAS) / SW_GRAD_STEPS), rounded to float; 0 for code 0. */
const float sw_grad_len[256] = {
  0.0f, 0.000266237243f, 0.000290333759f, 0.000316611229f,
  0.000345266977f, 0.000376516313f, 0.000410593959f, 0.000447755883f,
  0.00048828125f, 0.000532474485f, 0.000580667518f, 0.000633222458f,
  0.000690533954f, 0.000753032626f, 0.000821187918f, 0.000895511766f,
  0.0009765625f, 0.00106494897f, 0.00116133504f, 0.00126644492f,
  0.00138106791f, 0.00150606525f, 0.00164237584f, 0.00179102353f,
  0.001953125f, 0.00212989794f, 0.00232267007f, 0.00253288983f,
  0.00276213582f, 0.0030121305f, 0.00328475167f, 0.00358204707f,
  0.00390625f, 0.00425979588f, 0.00464534014f, 0.00506577967f,
  0.00552427163f, 0.00602426101f, 0.00656950334f, 0.00716409413f,
  0.0078125f, 0.00851959176f, 0.00929068029f, 0.0101315593f,
  0.0110485433f, 0.012048522f, 0.0131390067f, 0.0143281883f,
  0.015625f, 0.0170391835f, 0.0185813606f, 0.0202631187f,
  0.0220970865f, 0.024097044f, 0.0262780134f, 0.0286563765f,
  0.03125f, 0.0340783671f, 0.0371627212f, 0.0405262373f,
  0.0441941731f, 0.048194088f, 0.0525560267f, 0.0573127531f,
  0.0625f, 0.0681567341f, 0.0743254423f, 0.0810524747f,
  0.0883883461f, 0.0963881761f, 0.105112053f, 0.114625506f,
  0.125f, 0.136313468f, 0.148650885f, 0.162104949f,
  0.176776692f, 0.192776352f, 0.210224107f, 0.229251012f,
  0.25f, 0.272626936f, 0.297301769f, 0.324209899f,
  0.353553385f, 0.385552704f, 0.420448214f, 0.458502024f,
  0.5f, 0.545253873f, 0.594603539f, 0.648419797f,
  0.707106769f, 0.771105409f, 0.840896428f, 0.917004049f,
  1.0f, 1.09050775f, 1.18920708f, 1.29683959f,
  1.41421354f, 1.54221082f, 1.68179286f, 1.8340081f,
  2.0f, 2.18101549f, 2.37841415f, 2.59367919f,
  2.82842708f, 3.08442163f, 3.36358571f, 3.6680162f,
  4.0f, 4.36203098f, 4.75682831f, 5.18735838f,
  5.65685415f, 6.16884327f, 6.72717142f, 7.33603239f,
  8.0f, 8.72406197f, 9.51365662f, 10.3747168f,
  11.3137083f, 12.3376865f, 13.4543428f, 14.6720648f,
  16.0f, 17.4481239f, 19.0273132f, 20.7494335f,
  22.6274166f, 24.6753731f, 26.9086857f, 29.3441296f,
  32.0f, 34.8962479f, 38.0546265f, 41.498867f,
  45.2548332f, 49.3507462f, 53.8173714f, 58.6882591f,
  64.0f, 69.7924957f, 76.1092529f, 82.9977341f,
  90.5096664f, 98.7014923f, 107.634743f, 117.376518f,
  128.0f, 139.584991f, 152.218506f, 165.995468f,
  181.019333f, 197.402985f, 215.269485f, 234.753036f,
  256.0f, 279.169983f, 304.437012f, 331.990936f,
  362.038666f, 394.805969f, 430.538971f, 469.506073f,
  512.0f, 558.339966f, 608.874023f, 663.981873f,
  724.077332f, 789.611938f, 861.077942f, 939.012146f,
  1024.0f, 1116.67993f, 1217.74805f, 1327.96375f,
  1448.15466f, 1579.22388f, 1722.15588f, 1878.02429f,
  2048.0f, 2233.35986f, 2435.49609f, 2655.92749f,
  2896.30933f, 3158.44775f, 3444.31177f, 3756.04858f,
  4096.0f, 4466.71973f, 4870.99219f, 5311.85498f,
  5792.61865f, 6316.89551f, 6888.62354f, 7512.09717f,
  8192.0f, 8933.43945f, 9741.98438f, 10623.71f,
  11585.2373f, 12633.791f, 13777.2471f, 15024.1943f,
  16384.0f, 17866.8789f, 19483.9688f, 21247.4199f,
  23170.4746f, 25267.582f, 27554.4941f, 30048.3887f,
  32768.0f, 35733.7578f, 38967.9375f, 42494.8398f,
  46340.9492f, 50535.1641f, 55108.9883f, 60096.7773f,
  65536.0f, 71467.5156f, 77935.875f, 84989.6797f,
  92681.8984f, 101070.328f, 110217.977f, 120193.555f,
  131072.0f, 142935.031f, 155871.75f, 169979.359f,
  185363.797f, 202140.656f, 220435.953f, 240387.109f,
  262144.0f, 285870.062f, 311743.5f, 339958.719f,
  370727.594f, 404281.312f, 440871.906f, 480774.219f,
  524288.0f, 571740.125f, 623487.0f, 679917.438f,
  741455.188f, 808562.625f, 881743.812f, 961548.438f,
};

uint16_t
sw_classifier_code(const sw_classifier *c, double v)
{
  double q = (v - c->vmin) * c->qscale;
  if (!(q > 0))
    return 0;
  if (q >= c->qmax)
    return (uint16_t)c->qmax;
  return (uint16_t)lrint(q);
}
