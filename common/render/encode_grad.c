/* encode_grad.c: the gradient codes the shaded encodings carry
 * (encode_int.h): a voxel's central differences, coded by sw_grad_code,
 * four or eight voxels at a time through sw_grad_code4 and sw_grad_code8
 * (bit for bit the same), once per voxel for all three axes' encodings.
 */
#include "encode_int.h"
#include "sw_classify.h"

#include <string.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

/* The difference of two samples' codes (their offset cancels). */
static inline __attribute__((always_inline)) double
sw__dval(const sw__src *s, size_t hi, size_t lo, const int kind)
{
  switch (kind) {
  case 0: return (double)((long)s->q[hi] - (long)s->q[lo]);
  case 1: return (double)((long)((const uint8_t *)s->raw)[hi] - (long)((const uint8_t *)s->raw)[lo]);
  case 2: return (double)((long)((const int16_t *)s->raw)[hi] - (long)((const int16_t *)s->raw)[lo]);
  default:
    return (double)((long)((const uint16_t *)s->raw)[hi] - (long)((const uint16_t *)s->raw)[lo]);
  }
}

#if defined(__SSE2__)
/* Four consecutive samples' values from idx on, as 32-bit lanes (codes for
 * the code volume): their differences are exact, as sw__dval's. */
static inline __attribute__((always_inline)) __m128i
sw__load4(const sw__src *s, size_t idx, const int kind)
{
  const __m128i z = _mm_setzero_si128();
  switch (kind) {
  case 0: return _mm_unpacklo_epi16(_mm_loadl_epi64((const __m128i *)(const void *)(s->q + idx)), z);
  case 1: {
    int32_t w;
    memcpy(&w, (const uint8_t *)s->raw + idx, sizeof w);
    return _mm_unpacklo_epi16(_mm_unpacklo_epi8(_mm_cvtsi32_si128(w), z), z);
  }
  case 2: {
    const __m128i v = _mm_loadl_epi64((const __m128i *)(const void *)((const int16_t *)s->raw + idx));
    return _mm_srai_epi32(_mm_unpacklo_epi16(v, v), 16);
  }
  default:
    return _mm_unpacklo_epi16(_mm_loadl_epi64((const __m128i *)(const void *)((const uint16_t *)s->raw + idx)), z);
  }
}

/* (float)(d * f) lane by lane, the product in double as sw__dval's callers
 * take it: the same floats bit for bit. */
static inline __attribute__((always_inline)) __m128
sw__scale4(__m128i d, __m128d flo, __m128d fhi)
{
  const __m128d lo = _mm_mul_pd(_mm_cvtepi32_pd(d), flo);
  const __m128d hi = _mm_mul_pd(_mm_cvtepi32_pd(_mm_shuffle_epi32(d, 0xee)), fhi);
  return _mm_movelh_ps(_mm_cvtpd_ps(lo), _mm_cvtpd_ps(hi));
}
#endif

void
sw__gctx_init(sw__gctx *g, const sw_volume *vol, const sw__src *q, double qscale,
              uint32_t *grads)
{
  g->vol = vol;
  g->q = q;
  g->grads = grads;
  g->st[0] = 1;
  g->st[1] = vol->dims[0];
  g->st[2] = vol->dims[0] * vol->dims[1];
  /* SCENE.md: central differences divided by the spacing (qscale codes per
   * value unit), one-sided on the border, zero along a single-sample axis. */
  for (int a = 0; a < 3; a++) {
    double sp = vol->spacing[a];
    g->f1[a] = vol->dims[a] < 2 ? 0.0 : 1.0 / (sp * qscale);
    g->f2[a] = vol->dims[a] < 2 ? 0.0 : 1.0 / (2.0 * sp * qscale);
  }
  /* Lengths in codes per smallest spacing: a central difference of one
   * code is then 1/2 or more (less only across anisotropic spacings), a
   * full-range jump below 3 * 2^16, both well inside the length codes. */
  double minsp = vol->spacing[0];
  for (int a = 1; a < 3; a++)
    if (vol->spacing[a] < minsp)
      minsp = vol->spacing[a];
  g->gscale = qscale * minsp;
}

/* Voxel x's gradient (world axes; index base), as SCENE.md defines it. */
static inline __attribute__((always_inline)) void
sw__grad_vec_kind(const sw__gctx *g, const size_t x[3], size_t base, const int kind, float gv[3])
{
  const size_t *dims = g->vol->dims;
  for (int a = 0; a < 3; a++) {
    size_t lo = g->st[a], hi = g->st[a];
    double f = g->f2[a];
    if (x[a] == 0 || x[a] == dims[a] - 1) {
      f = g->f1[a];
      lo = x[a] == 0 ? 0 : lo;
      hi = x[a] == dims[a] - 1 ? 0 : hi;
    }
    gv[a] = dims[a] < 2 ? 0.0f : (float)(sw__dval(g->q, base + hi, base - lo, kind) * f);
  }
}

static inline __attribute__((always_inline)) uint32_t
sw__grad_make_kind(const sw__gctx *g, const size_t x[3], size_t base, const int kind)
{
  float gv[3];
  sw__grad_vec_kind(g, x, base, kind, gv);
  uint16_t dir;
  uint8_t len;
  sw_grad_code(gv[0], gv[1], gv[2], g->gscale, &dir, &len);
  uint32_t v = (uint32_t)dir | (uint32_t)len << 16 | SW__GRAD_MADE;
  __atomic_store_n(&g->grads[base], v, __ATOMIC_RELAXED);
  return v;
}

/* sw__grad_many (encode_int.h), four voxels at a time (sw_grad_code4). */
static inline __attribute__((always_inline)) void
sw__grad_many_kind(const sw__gctx *g, size_t n, const size_t (*x)[3], const size_t *base,
                   uint32_t *v, const int kind)
{
  for (size_t i = 0; i < n; i += 4) {
    float gv[3][4] = { { 0 } }, t[3];
    uint32_t c[4];
    const size_t m = n - i < 4 ? n - i : 4;
    for (size_t l = 0; l < m; l++) {
      sw__grad_vec_kind(g, x[i + l], base[i + l], kind, t);
      for (int a = 0; a < 3; a++)
        gv[a][l] = t[a];
    }
    sw_grad_code4((const float (*)[4])gv, g->gscale, c);
    for (size_t l = 0; l < m; l++) {
      v[i + l] = c[l] | SW__GRAD_MADE;
      __atomic_store_n(&g->grads[base[i + l]], v[i + l], __ATOMIC_RELAXED);
    }
  }
}

void
sw__grad_many(const sw__gctx *g, size_t n, const size_t (*x)[3], const size_t *base, uint32_t *v)
{
  switch (g->q->kind) {
  case 0: sw__grad_many_kind(g, n, x, base, v, 0); break;
  case 1: sw__grad_many_kind(g, n, x, base, v, 1); break;
  case 2: sw__grad_many_kind(g, n, x, base, v, 2); break;
  default: sw__grad_many_kind(g, n, x, base, v, 3); break;
  }
}

/* The gradient codes of voxels xa .. xb of the volume's row (y, z), all of
 * them, four at a time through sw_grad_code4: the same values as
 * sw__grad_make_kind's, which makes the row's two ends (one-sided). */
static inline __attribute__((always_inline)) void
sw__grad_xrow_kind(const sw__gctx *g, size_t y, size_t z, size_t xa, size_t xb, const int kind)
{
  const size_t *dims = g->vol->dims;
  const size_t pos[2] = { y, z };
  size_t lo[3] = { 1, 0, 0 }, hi[3] = { 1, 0, 0 };
  double f[3] = { g->f2[0], 0.0, 0.0 };
  for (int a = 1; a < 3; a++) {   /* the y and z terms are the row's own */
    const size_t p = pos[a - 1];
    lo[a] = hi[a] = g->st[a];
    f[a] = g->f2[a];
    if (p == 0 || p == dims[a] - 1) {
      f[a] = g->f1[a];
      lo[a] = p == 0 ? 0 : lo[a];
      hi[a] = p == dims[a] - 1 ? 0 : hi[a];
    }
  }
  const size_t rowbase = y * g->st[1] + z * g->st[2];
  size_t x = xa;
  for (; x <= xb && (x == 0 || dims[0] < 3); x++) {
    const size_t c[3] = { x, y, z };
    sw__grad_make_kind(g, c, rowbase + x, kind);
  }
  const size_t xin = dims[0] - 1 < xb + 1 ? dims[0] - 1 : xb + 1;   /* interior ends */
  while (x < xin) {
    /* Eight interior voxels a step (sw_grad_code8), four when fewer are
     * left; a stretch's last ones are the last eight's or four's, the ones
     * before them made again, to the same values (several threads may
     * store a voxel's codes; a scalar tail was a sixth of the calls on
     * cthead's short stretches). */
    const size_t w = xin - x >= 8 || (xin - x > 4 && xin >= 9) ? 8 : 4;
    size_t xv = x;
    if (xv + w > xin) {
      if (xin < w + 1)
        break;
      xv = xin - w;
    }
    float gv[3][8];
    uint32_t v[8];
    for (size_t h = 0; h < w; h += 4) {
#if defined(__SSE2__)
      for (int a = 0; a < 3; a++) {
        const size_t b = rowbase + xv + h;
        const __m128d fa = _mm_set1_pd(f[a]);
        _mm_storeu_ps(gv[a] + h, sw__scale4(_mm_sub_epi32(sw__load4(g->q, b + hi[a], kind),
                                                          sw__load4(g->q, b - lo[a], kind)),
                                            fa, fa));
      }
#else
      for (int a = 0; a < 3; a++)
        for (size_t l = h; l < h + 4; l++) {
          const size_t b = rowbase + xv + l;
          gv[a][l] = (float)(sw__dval(g->q, b + hi[a], b - lo[a], kind) * f[a]);
        }
#endif
    }
    for (int a = 1; a < 3; a++)
      if (dims[a] < 2)
        memset(gv[a], 0, sizeof gv[a]);
    if (w == 8) {
      sw_grad_code8((const float (*)[8])gv, g->gscale, v);
    } else {
      float g4[3][4];
      for (int a = 0; a < 3; a++)
        memcpy(g4[a], gv[a], sizeof g4[a]);
      sw_grad_code4((const float (*)[4])g4, g->gscale, v);
    }
    for (size_t l = 0; l < w; l++)
      __atomic_store_n(&g->grads[rowbase + xv + l], v[l] | SW__GRAD_MADE, __ATOMIC_RELAXED);
    x = xv + w;
  }
  for (; x <= xb; x++) {
    const size_t c[3] = { x, y, z };
    sw__grad_make_kind(g, c, rowbase + x, kind);
  }
}

/* sw__grad_xrow (encode_int.h): a stretch of unmade voxels at a time. */
void
sw__grad_xrow(const sw__gctx *g, size_t y, size_t z, size_t xa, size_t xb)
{
  const uint32_t *gr = g->grads + y * g->st[1] + z * g->st[2];
  size_t x = xa;
  while (x <= xb) {
    while (x <= xb && (__atomic_load_n(&gr[x], __ATOMIC_RELAXED) & SW__GRAD_MADE))
      x++;
    if (x > xb)
      break;
    size_t e = x + 1;
    while (e <= xb && !(__atomic_load_n(&gr[e], __ATOMIC_RELAXED) & SW__GRAD_MADE))
      e++;
    switch (g->q->kind) {
    case 0: sw__grad_xrow_kind(g, y, z, x, e - 1, 0); break;
    case 1: sw__grad_xrow_kind(g, y, z, x, e - 1, 1); break;
    case 2: sw__grad_xrow_kind(g, y, z, x, e - 1, 2); break;
    default: sw__grad_xrow_kind(g, y, z, x, e - 1, 3); break;
    }
    x = e;
  }
}
