/* mip.c: maximum and minimum intensity projection in the shear-warp
 * renderer (sw_mip.h): the every-cell encoding, the per-slice max (min)
 * loop, its classification table and the combination of partial images.
 *
 * The loop keeps a key per intermediate pixel, the code for MIP and minus
 * the code for MinIP, so both modes take a maximum.  Keys only grow, which
 * is what makes skipping safe: every scanline keeps, per tile of
 * SW__MIP_TILE pixels, a floor no larger than the smallest key in the tile
 * (exact after a pass over the whole tile, a stale and so still lower bound
 * otherwise).  A bilinear sample lies between the smallest and the largest
 * of the codes it reads (each lerp of two floats with a weight in [0, 1]
 * stays between them, rounding included), so when the codes of the columns
 * a tile's pixels read cannot beat the tile's floor, no pixel of the tile
 * can change and the tile is passed over.
 */
#include "sw_mip.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#define SW__MIP_TILE 32

static const char *const sw__mode_names[SW_MODE_LAST] = { "composite", "mip", "minip" };

const char *
sw_mode_name(int mode)
{
  return mode >= 0 && mode < SW_MODE_LAST ? sw__mode_names[mode] : NULL;
}

int
sw_mode_parse(const char *s, int *out, sw_diag *diag)
{
  for (int m = 0; m < SW_MODE_LAST; m++)
    if (s != NULL && strcmp(s, sw__mode_names[m]) == 0) {
      *out = m;
      return 0;
    }
  return sw_diag_set(diag, SW_EINVAL, "expected composite, mip or minip, got '%s'",
                     s != NULL ? s : "(null)");
}

int
sw_mip_encoding_build(sw_encoding **out, const sw_volume *vol, const sw_classifier *c, int axis,
                      int depth, int threads, sw_encode_cache *cache, sw_diag *diag)
{
  *out = NULL;
  /* The builder drops a cell when all its codes sit in one zero-alpha run
   * of bins (c->zrun); with no such run anywhere it keeps every cell, one
   * run per row: what a projection that must see every value needs. */
  int32_t *zrun = malloc(((size_t)c->qmax + 1) * sizeof *zrun);
  if (zrun == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "mip: out of memory");
  for (size_t q = 0; q <= c->qmax; q++)
    zrun[q] = -1;
  sw_classifier all = *c;
  all.zrun = zrun;
  int err = sw_encoding_build_mt(out, vol, &all, axis, depth, 0, threads, cache, diag);
  free(zrun);
  return err;
}

void
sw_mip_table(const sw_classifier *c, float *tab)
{
  const size_t ch = (size_t)c->channels;
  for (size_t b = 0; b < c->bins; b++) {
    float *t = tab + b * (1 + ch);
    t[0] = (float)c->alpha[b];
    for (size_t k = 0; k < ch; k++)
      t[1 + k] = (float)(c->alpha[b] * (double)c->color[b * ch + k]);
  }
}

/* Bilinear interpolation of columns c and c+1 of a top side t and a
 * bottom side b, in the compositing loop's lerp form. */
static inline float
sw__mip_bilerp(const uint16_t *t, const uint16_t *b, float wi, float wj)
{
  float top = (float)t[0] + wi * ((float)t[1] - (float)t[0]);
  float bot = (float)b[0] + wi * ((float)b[1] - (float)b[0]);
  return top + wj * (bot - top);
}

/* One sample plane's placement in a row: what the pixels of a run read. */
typedef struct {
  double o0, inv0;
  int unit;            /* one intermediate pixel per voxel along i: */
  long ubase;          /* pixel u reads cell u + ubase */
  float uw;            /* at this weight */
  long c0, c1;
  float wj, wk;
  int depth;
  float sgn;
} sw__mip_span;

/* The cell pixel u reads and its weight: the compositing loop's rule
 * (sw_composite_cell), so both modes sample alike. */
static inline long
sw__mip_cell(const sw__mip_span *s, long u, float *wi)
{
  return sw_composite_cell(s->inv0, s->o0, s->c0, s->c1, u, wi);
}

/* The largest key any sample of pixels [a, e] can have: over the codes of
 * the columns they read, in each of the run's sides (col[], sw_classify.h). */
static float
sw__mip_bound(const sw__mip_span *s, const uint16_t *const *col, long a, long e)
{
  float w;
  const long ca = s->unit ? a + s->ubase : sw__mip_cell(s, a, &w);
  const long ce = s->unit ? e + s->ubase : sw__mip_cell(s, e, &w);
  const size_t n = (size_t)(ce - ca + 2);
  uint16_t b = s->sgn > 0 ? 0 : 65535;
  for (int side = 0; side < 2 * s->depth; side++) {
    const uint16_t *p = col[side] + (size_t)(ca - s->c0);
    if (s->sgn > 0)
      for (size_t i = 0; i < n; i++)
        b = p[i] > b ? p[i] : b;
    else
      for (size_t i = 0; i < n; i++)
        b = p[i] < b ? p[i] : b;
  }
  return s->sgn > 0 ? (float)b : -(float)b;
}

/* Pixels [a, e] of one run: each key raised to its sample's; returns the
 * smallest key among them.  DEPTH and UNIT are constants in each caller:
 * with one pixel per voxel (UNIT) every pixel reads cell u + ubase at the
 * plane's one weight uw, so the loop is a plain pass over the columns. */
static inline __attribute__((always_inline)) float
sw__mip_pixels_d(const sw__mip_span *s, const uint16_t *const *col, long a, long e, float *K,
                 const int DEPTH, const int UNIT)
{
  const float sgn = s->sgn, wj = s->wj, wk = s->wk;
  float mn = INFINITY;
  for (long u = a; u <= e; u++) {
    float wi = s->uw;
    const long c = UNIT ? u + s->ubase : sw__mip_cell(s, u, &wi);
    const size_t x = (size_t)(c - s->c0);
    float q = sw__mip_bilerp(col[0] + x, col[1] + x, wi, wj);
    if (DEPTH == 2)
      q += wk * (sw__mip_bilerp(col[2] + x, col[3] + x, wi, wj) - q);
    const float key = sgn * q;
    const float k = key > K[u] ? key : K[u];
    K[u] = k;
    mn = k < mn ? k : mn;
  }
  return mn;
}

#if defined(__SSE2__)
/* The unit, depth-1 loop four pixels at a time: the same operations in the
 * same order as sw__mip_pixels_d, lane by lane (max and min are exact, and
 * _mm_max_ps (x, y) is x > y ? x : y), so the image is the scalar loop's bit
 * for bit.  Four columns of each side are four uint16, widened. */
static inline __m128
sw__mip_u16x4(const uint16_t *p)
{
  return _mm_cvtepi32_ps(_mm_unpacklo_epi16(_mm_loadl_epi64((const __m128i *)(const void *)p),
                                            _mm_setzero_si128()));
}

static float
sw__mip_pixels_sse2(const sw__mip_span *s, const uint16_t *const *col, long a, long e, float *K)
{
  const size_t x0 = (size_t)(a + s->ubase - s->c0);
  const uint16_t *tp = col[0] + x0, *bp = col[1] + x0;
  const __m128 wi = _mm_set1_ps(s->uw), wj = _mm_set1_ps(s->wj), sgn = _mm_set1_ps(s->sgn);
  __m128 mn4 = _mm_set1_ps(INFINITY);
  long u = a;
  for (; u + 3 <= e; u += 4, tp += 4, bp += 4) {
    const __m128 tl = sw__mip_u16x4(tp), tr = sw__mip_u16x4(tp + 1);
    const __m128 bl = sw__mip_u16x4(bp), br = sw__mip_u16x4(bp + 1);
    const __m128 top = _mm_add_ps(tl, _mm_mul_ps(wi, _mm_sub_ps(tr, tl)));
    const __m128 bot = _mm_add_ps(bl, _mm_mul_ps(wi, _mm_sub_ps(br, bl)));
    const __m128 q = _mm_add_ps(top, _mm_mul_ps(wj, _mm_sub_ps(bot, top)));
    const __m128 k = _mm_max_ps(_mm_mul_ps(sgn, q), _mm_loadu_ps(K + u));
    _mm_storeu_ps(K + u, k);
    mn4 = _mm_min_ps(k, mn4);
  }
  float m[4];
  _mm_storeu_ps(m, mn4);
  float mn = fminf(fminf(m[0], m[1]), fminf(m[2], m[3]));
  if (u <= e) {
    const float t = sw__mip_pixels_d(s, col, u, e, K, 1, 1);
    mn = t < mn ? t : mn;
  }
  return mn;
}
#endif

static float
sw__mip_pixels(const sw__mip_span *s, const uint16_t *const *col, long a, long e, float *K)
{
#if defined(__SSE2__)
  if (s->unit && s->depth == 1)
    return sw__mip_pixels_sse2(s, col, a, e, K);
#endif
  if (s->unit)
    return s->depth == 2 ? sw__mip_pixels_d(s, col, a, e, K, 2, 1)
                         : sw__mip_pixels_d(s, col, a, e, K, 1, 1);
  return s->depth == 2 ? sw__mip_pixels_d(s, col, a, e, K, 2, 0)
                       : sw__mip_pixels_d(s, col, a, e, K, 1, 0);
}

/* Scanlines [v0, v0 + nv) through every layer in range: keys into K (nv *
 * width), tile floors in fl (nv * tiles). */
static void
sw__mip_block(const sw_composite_job *job, long v0, int nv, float *K, float *fl,
              sw_composite_stats *st)
{
  const sw_factor *f = job->f;
  const sw_encoding *e = job->enc;
  const long W = f->width;
  const long tiles = (W + SW__MIP_TILE - 1) / SW__MIP_TILE;
  const long layers = (long)e->layers;
  const long nj = (long)f->n[1], ni = (long)f->n[0];
  const double S0 = f->scale[0];
  const int depth = e->depth;
  const int nsub = depth == 1 ? 1 : job->substeps;
  uint64_t run_pixels = 0, samples = 0;

  for (size_t i = 0; i < (size_t)nv * (size_t)W; i++)
    K[i] = -INFINITY;
  for (size_t i = 0; i < (size_t)nv * (size_t)tiles; i++)
    fl[i] = -INFINITY;

  sw__mip_span s;
  memset(&s, 0, sizeof s);
  s.depth = depth;
  s.sgn = job->mode == SW_MODE_MINIP ? -1.0f : 1.0f;
  s.unit = S0 == 1.0;
  const long lo = (long)job->layer_lo, hi = job->layer_hi ? (long)job->layer_hi : layers;
  const long rlo = (long)job->row_lo, rhi = job->row_hi ? (long)job->row_hi : nj;
  /* The order of the layers does not matter to a maximum: ascending. */
  for (long k = lo; k < hi && k < layers; k++) {
    const sw_slice_place *p = &job->place[k];
    const int nsamp = nsub + (depth == 2 && k == layers - 1);
    for (int m = 0; m < nsamp; m++) {
      /* Slab k is sampled at k + m / nsub; the last slab also at k + 1. */
      const double fk = depth == 1 ? 0.0 : (double)m / nsub;
      const double o0 = p->o[0] + fk * f->sh[0], o1 = p->o[1] + fk * f->sh[1];
      s.o0 = o0;
      s.inv0 = p->inv[0];
      s.wk = (float)fk;
      if (s.unit) {
        s.ubase = (long)floor(o0 + SW_FACTOR_SNAP);
        const double wd = o0 - (double)s.ubase;
        s.uw = wd <= 0.0 ? 0.0f : (wd >= 1.0 ? 1.0f : (float)wd);
      }
      for (int b = 0; b < nv; b++) {
        const long v = v0 + b;
        /* Cell row r, as the compositing loop finds it: r = nj-1 is the
         * doubled last row, valid only exactly on it (the box is closed). */
        const double y = (double)v * p->inv[1] + o1;
        const long r = (long)(y + SW_FACTOR_SNAP + 1.0) - 1;
        const double wjd = y - (double)r;
        if (r < 0 || r > nj - 1 || (r == nj - 1 && wjd > SW_FACTOR_SNAP))
          continue;
        if (r < rlo || r >= rhi)
          continue;
        /* Clip planes narrow the scanline to one interval, as in the
         * compositing loop (the same samples are kept). */
        long cla = 0, clb = (long)W - 1;
        if (job->nclip > 0 && !sw_composite_clip_span(job, v, (double)k + fk, (long)W, &cla, &clb))
          continue;
        const sw_enc_row *er = &e->rows[(size_t)k * (size_t)nj + (size_t)r];
        s.wj = wjd > 0.0 ? (float)wjd : 0.0f;
        float *Kb = K + (size_t)b * (size_t)W, *flb = fl + (size_t)b * (size_t)tiles;
        size_t colx = 0;
        for (uint32_t ri = 0; ri < er->nruns; colx += er->runs[ri].len + 1, ri++) {
          const sw_run *run = &er->runs[ri];
          s.c0 = run->start;
          s.c1 = (long)run->start + (long)run->len - 1;
          if (s.c1 > ni - 1)
            s.c1 = ni - 1;
          long ua = (long)ceil(((double)s.c0 - SW_FACTOR_SNAP - o0) * S0);
          long ub = s.c1 == ni - 1 ? (long)floor(((double)s.c1 + SW_FACTOR_SNAP - o0) * S0)
                                   : (long)ceil(((double)s.c1 + 1.0 - SW_FACTOR_SNAP - o0) * S0) - 1;
          if (s.unit) {
            /* Rounding must never take u + ubase out of the run's cells. */
            ua = ua < s.c0 - s.ubase ? s.c0 - s.ubase : ua;
            ub = ub > s.c1 - s.ubase ? s.c1 - s.ubase : ub;
          }
          ua = ua < cla ? cla : ua;
          ub = ub > clb ? clb : ub;
          if (ua > ub)
            continue;
          run_pixels += (uint64_t)(ub - ua + 1);
          const uint16_t *col[4];
          for (int side = 0; side < 2 * depth; side++)
            col[side] = er->codes + sw_enc_side(er, ri, colx, side, depth);
          for (long t = ua / SW__MIP_TILE; t <= ub / SW__MIP_TILE; t++) {
            const long t0 = t * SW__MIP_TILE;
            const long t1 = t0 + SW__MIP_TILE - 1 < W - 1 ? t0 + SW__MIP_TILE - 1 : W - 1;
            const long a = ua > t0 ? ua : t0, z = ub < t1 ? ub : t1;
            if (flb[t] > -INFINITY && sw__mip_bound(&s, col, a, z) <= flb[t])
              continue;   /* nothing here can beat the tile's smallest key */
            const float mn = sw__mip_pixels(&s, col, a, z, Kb);
            samples += (uint64_t)(z - a + 1);
            if (a == t0 && z == t1)
              flb[t] = mn;   /* the whole tile: its floor is exact again */
          }
        }
      }
    }
  }
  st->run_pixels += run_pixels;
  st->samples += samples;
  st->composited += samples;
}

void
sw_mip_rows(const sw_composite_job *job, int v0, int v1, float *inter, float *alpha,
            sw_composite_scratch *scratch, sw_composite_stats *st)
{
  const size_t W = (size_t)job->f->width;
  const size_t ch = (size_t)job->channels;
  const float sgn = job->mode == SW_MODE_MINIP ? -1.0f : 1.0f;
  const float tscale = job->tscale;
  float *K = scratch->alpha;
  /* The bitmap scratch (SW_COMPOSITE_BLOCK * (width + 1) words) holds the
   * tile floors, far fewer. */
  float *fl = (float *)(void *)scratch->next;
  for (int v = v0; v < v1; v += SW_COMPOSITE_BLOCK) {
    const int nv = v1 - v < SW_COMPOSITE_BLOCK ? v1 - v : SW_COMPOSITE_BLOCK;
    sw__mip_block(job, v, nv, K, fl, st);
    /* The transfer function, once per pixel, on its extreme code. */
    for (size_t i = 0; i < (size_t)nv * W; i++) {
      float *C = inter + ((size_t)v * W + i) * ch;
      float code = SW_MIP_NONE;
      if (K[i] > -INFINITY) {
        code = sgn * K[i];
        const float *t = job->tab_full + (size_t)(int)(code * tscale + 0.5f) * (1 + ch);
        for (size_t c = 0; c < ch; c++)
          C[c] = t[1 + c];
      } else {
        for (size_t c = 0; c < ch; c++)
          C[c] = 0.0f;
      }
      if (alpha != NULL)
        alpha[(size_t)v * W + i] = code;
    }
  }
}

/* Whether code x beats code y in this mode (a missing code never does). */
static inline int
sw__mip_beats(int mode, float x, float y)
{
  if (x < 0.0f)
    return 0;
  if (y < 0.0f)
    return 1;
  return mode == SW_MODE_MINIP ? x < y : x > y;
}

void
sw_mip_select(int mode, float *dst_c, float *dst_k, const float *a_c, const float *a_k,
              const float *b_c, const float *b_k, size_t npix, int channels)
{
  const size_t ch = (size_t)channels;
  for (size_t i = 0; i < npix; i++) {
    const int take_b = sw__mip_beats(mode, b_k[i], a_k[i]);
    const float *src = take_b ? b_c + i * ch : a_c + i * ch;
    const float k = take_b ? b_k[i] : a_k[i];
    for (size_t c = 0; c < ch; c++)
      dst_c[i * ch + c] = src[c];
    dst_k[i] = k;
  }
}

void
sw_mip_select_packed(int mode, float *dst_c, float *dst_k, const float *packed, size_t npix,
                     int channels)
{
  const size_t ch = (size_t)channels;
  for (size_t i = 0; i < npix; i++) {
    const float *q = packed + i * (ch + 1);
    if (!sw__mip_beats(mode, q[ch], dst_k[i]))
      continue;
    for (size_t c = 0; c < ch; c++)
      dst_c[i * ch + c] = q[c];
    dst_k[i] = q[ch];
  }
}
