/* composite_int.h: the compositing loop's body, private to composite*.c.
 *
 * The loop is written once and compiled once per instruction set: each of
 * composite.c (portable), composite_avx2.c and composite_avx512.c defines
 * SW__ROWS_NAME (the name of its sw_composite_rows; SW__ROWS_LINKAGE empty
 * to export it) and SW__SPAN (how it
 * composites one run's pixels on one scanline: sw__span_scalar, or its own
 * vector kernel, which must give sw__span_scalar's result bit for bit) and
 * then includes this file.  Everything here is static, so each file gets
 * its own copy built with its own flags.
 *
 * The walk: every scanline of a block keeps a bitmap of its open pixels
 * (rays still below stop_alpha), its count of them and the first and last
 * words that still have one.  A cell row is first tested whole against the
 * bitmap (its extent, a word or two), then walked by open pixels and runs
 * together (sw__walk_row), and the pixels of a run are found a 64-bit word
 * at a time, so terminated pixels cost a bit each, a closed scanline costs
 * nothing, and a block stops when all of its scanlines are closed.  The
 * block's rows, runs and codes of the next layers are prefetched: they are
 * scattered through the encoding, and their cache misses were most of the
 * walk's time (README "Issue 13: the walk").
 */
#ifndef SW_COMPOSITE_INT_H
#define SW_COMPOSITE_INT_H

#include "sw_composite.h"
#include "sw_rowext.h"

#include <math.h>
#include <string.h>

#if defined(__GNUC__)
#define SW__INLINE static inline __attribute__((always_inline))
#else
#define SW__INLINE static inline
#endif

/* The loop as each vector file compiles it (composite.c calls them only
 * where sw_composite_isa_available says so). */
void sw__composite_rows_avx2(const sw_composite_job *job, int v0, int v1, float *inter,
                             float *alpha, sw_composite_scratch *scratch,
                             sw_composite_stats *st);
void sw__composite_rows_avx512(const sw_composite_job *job, int v0, int v1, float *inter,
                               float *alpha, sw_composite_scratch *scratch,
                               sw_composite_stats *st);

/* One run of one scanline in one sample plane: what a span kernel reads. */
typedef struct {
  /* The run's first column in each of its 2 * depth sides (top and bottom
   * of the slice, then of the next at depth 2; sw_classify.h): codes,
   * gradient directions and lengths (those NULL unshaded). */
  const uint16_t *col[4];
  const uint16_t *norm[4];
  const uint8_t *glen[4];
  long c0, c1;            /* the run's cells, c1 clipped to the last cell */
  int unit;               /* one intermediate pixel per voxel along i */
  long ubase;             /* unit: pixel u lies in cell u + ubase ... */
  float uw;               /* ... at weight uw */
  double o0, inv0;        /* else pixel u is at index u * inv0 + o0 */
  float wj, wk;           /* row weight, plane weight in the slab (depth 2) */
  float gw[4];            /* the corners' weights for the gradients */
  const float *tab;       /* opacity-corrected table for this plane */
  float tscale, stop;
  const float *eye;
  float *C, *A;           /* the scanline's colour and opacity */
  uint64_t *open;         /* the scanline's open-pixel bitmap */
  uint64_t samples, composited, opaque;
} sw__span;

/* Bits lo..hi (0 <= lo <= hi <= 63) of a word. */
SW__INLINE uint64_t
sw__bits(unsigned lo, unsigned hi)
{
  return (~(uint64_t)0 << lo) & (~(uint64_t)0 >> (63 - hi));
}

/* ceil and floor of x, exactly, for |x| < 2^62: no libm call in the walk. */
SW__INLINE long
sw__ceil(double x)
{
  long t = (long)x;
  return (double)t < x ? t + 1 : t;
}

SW__INLINE long
sw__floor(double x)
{
  long t = (long)x;
  return (double)t > x ? t - 1 : t;
}

/* The pixels [*ua, *ub] of this sample plane whose position falls in cells
 * c0..c1 of a run (closed at the last sample: c1 = ni - 1 keeps the pixel
 * exactly on it); *ua > *ub when there are none.  c1 is at most ni - 1. */
SW__INLINE void
sw__run_px(const sw__span *s, long c0, long c1, long ni, double S0, long *ua, long *ub)
{
  if (s->unit) {
    *ua = c0 - s->ubase;
    *ub = c1 - s->ubase - (c1 == ni - 1 && s->uw > 0.0f);
  } else {
    *ua = sw__ceil(((double)c0 - SW_FACTOR_SNAP - s->o0) * S0);
    *ub = c1 == ni - 1 ? sw__floor(((double)c1 + SW_FACTOR_SNAP - s->o0) * S0)
                       : sw__ceil(((double)c1 + 1.0 - SW_FACTOR_SNAP - s->o0) * S0) - 1;
  }
}

/* The first open pixel of [a, b] in a scanline's bitmap, or -1, with
 * word a >> 6 given as `first` (a copy read earlier: only its bits from a
 * on count). */
SW__INLINE long
sw__next_open_w(const uint64_t *open, uint64_t first, long a, long b)
{
  long w = a >> 6;
  const long we = b >> 6;
  uint64_t m = first & (~(uint64_t)0 << (a & 63));
  while (m == 0) {
    if (++w > we)
      return -1;
    m = open[w];
  }
  const long u = w * 64 + __builtin_ctzll(m);
  return u <= b ? u : -1;
}

/* The first open pixel of [a, b] in a scanline's bitmap, or -1. */
SW__INLINE long
sw__next_open(const uint64_t *open, long a, long b)
{
  return sw__next_open_w(open, open[a >> 6], a, b);
}

/* The first of runs[i .. n) whose last cell is at least cell c (n if
 * none), adding the columns of the runs passed to *colx. */
SW__INLINE uint32_t
sw__run_from(const sw_run *runs, uint32_t i, uint32_t n, long c, size_t *colx)
{
  size_t x = *colx;
  while (i < n && (long)runs[i].start + (long)runs[i].len <= c) {
    x += runs[i].len + 1;
    i++;
  }
  *colx = x;
  return i;
}

/* Bilinear interpolation of columns c and c+1 (at t and b: top and bottom
 * side). */
SW__INLINE float
sw__bilerp(const uint16_t *t, const uint16_t *b, float wi, float wj)
{
  float top = (float)t[0] + wi * ((float)t[1] - (float)t[0]);
  float bot = (float)b[0] + wi * ((float)b[1] - (float)b[0]);
  return top + wj * (bot - top);
}

/* Points s's sides at run r of row er (its first column colx of the row's). */
SW__INLINE void
sw__span_cols(sw__span *s, const sw_enc_row *er, uint32_t r, size_t colx, const int SHADE,
              const int DEPTH)
{
  for (int side = 0; side < 2 * DEPTH; side++) {
    const size_t x = sw_enc_side(er, r, colx, side, DEPTH);
    s->col[side] = er->codes + x;
    if (SHADE) {
      s->norm[side] = er->norm + x;
      s->glen[side] = er->glen + x;
    }
  }
}

/* 1 / sqrt(x) for a positive normal float, without a square root or a
 * division: the classic estimate from the bits (within 0.18%), then one
 * Newton step (within 5e-6, so a shading factor within 4e-6). */
SW__INLINE float
sw__rsqrt(float x)
{
  uint32_t i;
  memcpy(&i, &x, sizeof i);
  i = 0x5f375a86u - (i >> 1);
  float y;
  memcpy(&y, &i, sizeof y);
  const float h = 0.5f * x;
  return y * (1.5f - h * y * y);
}

typedef struct {
  float x, y, z;
} sw__vec3;

/* One sample's gradient code, decoded (sw_classify.h), weighted, added to g. */
SW__INLINE void
sw__grad_add(sw__vec3 *g, uint16_t n, uint8_t l, float w)
{
  float v[3];
  sw_grad_decode(n, v);
  const float s = w * sw_grad_len[l];
  g->x += s * v[0];
  g->y += s * v[1];
  g->z += s * v[2];
}

/* The gradient of column x of the span's run at the sample's row and
 * plane: its 2 * depth corners (top and bottom of each plane) blended with
 * weights w. */
SW__INLINE sw__vec3
sw__col_grad(const sw__span *s, size_t x, int depth, const float w[4])
{
  sw__vec3 g = { 0.0f, 0.0f, 0.0f };
  sw__grad_add(&g, s->norm[0][x], s->glen[0][x], w[0]);
  sw__grad_add(&g, s->norm[1][x], s->glen[1][x], w[1]);
  if (depth == 2) {
    sw__grad_add(&g, s->norm[2][x], s->glen[2][x], w[2]);
    sw__grad_add(&g, s->norm[3][x], s->glen[3][x], w[3]);
  }
  return g;
}

/* The headlight's factor for the gradient interpolated between the cell's
 * two columns (g0, g1) with weight wi, as SCENE.md interpolates it; a zero
 * gradient gives 1. */
SW__INLINE float
sw__shade_factor(sw__vec3 g0, sw__vec3 g1, float wi, const float eye[3])
{
  const float gx = g0.x + wi * (g1.x - g0.x), gy = g0.y + wi * (g1.y - g0.y),
              gz = g0.z + wi * (g1.z - g0.z);
  float len2 = gx * gx + gy * gy + gz * gz;
  if (!(len2 > 1e-30f))
    return 1.0f;
  float dot = gx * eye[0] + gy * eye[1] + gz * eye[2];
  return 0.3f + 0.7f * fabsf(dot) * sw__rsqrt(len2);
}

/* The cell c and weight wi of pixel u, not unit (sw_composite_cell). */
SW__INLINE long
sw__cell(const sw__span *s, long u, float *wi)
{
  return sw_composite_cell(s->inv0, s->o0, s->c0, s->c1, u, wi);
}

/* What the scalar kernel keeps from pixel to pixel: the columns' gradients
 * of the last cell shaded (a pixel's right column is the next one's left). */
typedef struct {
  long gc;   /* cell whose columns g0, g1 hold, or -2 */
  sw__vec3 g0, g1;
} sw__gcache;

/* The reference for one open pixel u. */
SW__INLINE void
sw__pixel_scalar(sw__span *s, long u, sw__gcache *gk, const int CH, const int SHADE,
                 const int DEPTH)
{
  float *C = s->C, *A = s->A;
  long c;
  float wi;
  if (s->unit) {
    c = u + s->ubase;
    wi = s->uw;
  } else {
    c = sw__cell(s, u, &wi);
  }
  const size_t x = (size_t)(c - s->c0);
  float q = sw__bilerp(s->col[0] + x, s->col[1] + x, wi, s->wj);
  if (DEPTH == 2)
    q += s->wk * (sw__bilerp(s->col[2] + x, s->col[3] + x, wi, s->wj) - q);
  const float *t = s->tab + (size_t)(int)(q * s->tscale + 0.5f) * (size_t)(1 + CH);
  s->samples++;
  s->composited += t[0] > 0.0f;
  /* Unshaded, a zero-alpha sample adds zeros: compositing it costs less
   * than the mispredicted branch that would skip it.  Shaded, the branch
   * saves the normal. */
  if (!SHADE || t[0] > 0.0f) {
    float T = 1.0f - A[u];
    float fac = 1.0f;
    if (SHADE) {
      if (c != gk->gc) {
        gk->g0 = c == gk->gc + 1 ? gk->g1 : sw__col_grad(s, x, DEPTH, s->gw);
        gk->g1 = sw__col_grad(s, x + 1, DEPTH, s->gw);
        gk->gc = c;
      }
      fac = sw__shade_factor(gk->g0, gk->g1, wi, s->eye);
    }
    for (int ch = 0; ch < CH; ch++)
      C[(size_t)u * CH + ch] += T * t[1 + ch] * fac;
    A[u] += T * t[0];
    if (A[u] >= s->stop) {
      s->open[u >> 6] &= ~((uint64_t)1 << (u & 63));
      s->opaque++;
    }
  }
}

/* The reference kernel: the open pixels of [ua, ub] one at a time. */
SW__INLINE void
sw__span_scalar(sw__span *s, long ua, long ub, const int CH, const int SHADE,
                const int DEPTH)
{
  sw__gcache gk = { -2, { 0.0f, 0.0f, 0.0f }, { 0.0f, 0.0f, 0.0f } };
  for (long w = ua >> 6; w <= ub >> 6; w++) {
    uint64_t m = s->open[w] & sw__bits(w == ua >> 6 ? (unsigned)(ua & 63) : 0,
                                       w == ub >> 6 ? (unsigned)(ub & 63) : 63);
    while (m) {
      const long u = w * 64 + __builtin_ctzll(m);
      m &= m - 1;
      sw__pixel_scalar(s, u, &gk, CH, SHADE, DEPTH);
    }
  }
}

#endif

/* ---- The template: compiled once per file that includes this one. ---- */
#if defined(SW__ROWS_NAME) && defined(SW__SPAN)

/* One cell row on one scanline: its runs' open pixels in [lo, rb], p the
 * first open one (the caller has tested the row's extent against the
 * bitmap: a row over closed pixels never gets here), composited run by run
 * in order.  The walk goes by open pixels and runs together: each step
 * jumps to the next open pixel and to the first run that can hold it (a
 * run that ends before it costs a compare), so closed stretches cost
 * neither a visit per run nor a test per pixel.  Returns the pixels of the
 * runs it reached: every run's when no ray terminates (sw_partition_costs). */
SW__INLINE uint64_t
sw__walk_row(sw__span *s, const sw_enc_row *er, long ni, double S0, long lo, long rb, long p,
             const int CH, const int SHADE, const int DEPTH)
{
  const sw_run *runs = er->runs;
  const uint32_t n = er->nruns;
  uint64_t px = 0;
  size_t colx = 0;
  uint32_t i = 0;
  for (;;) {
    /* Pass the runs that end before pixel p's cell, with a cell to spare:
     * the exact test is the run's own pixels, below. */
    const long cp = s->unit ? p + s->ubase : (long)((double)p * s->inv0 + s->o0);
    i = sw__run_from(runs, i, n, cp - 1, &colx);
    if (i == n)
      break;
    const sw_run *run = &runs[i];
    const long c0 = run->start;
    long c1 = (long)run->start + (long)run->len - 1;
    if (c1 > ni - 1)
      c1 = ni - 1;
    const size_t x = colx;
    colx += run->len + 1;
    i++;
    long ua, ub;
    sw__run_px(s, c0, c1, ni, S0, &ua, &ub);
    ua = ua < lo ? lo : ua;
    ub = ub > rb ? rb : ub;
    if (ua > rb)
      break;
    if (ua > ub)
      continue;
    px += (uint64_t)(ub - ua) + 1;
    if (ub < p)
      continue;
    if (ua > p && (p = sw__next_open(s->open, ua, rb)) < 0)
      break;
    if (p > ub)
      continue;
    sw__span_cols(s, er, i - 1, x, SHADE, DEPTH);
    s->c0 = c0;
    s->c1 = c1;
    /* Unshaded, the word after the span is read before the span writes
     * the bitmap: its bits from ub + 1 on stay, and reading it after made
     * the next run wait for the span's last store (composite_simd.h's
     * groups say why that costs).  Shaded, a span is long enough for the
     * store to be done, and the copy held across it cost more (2%). */
    const uint64_t after = !SHADE && ub < rb ? s->open[(ub + 1) >> 6] : 0;
    SW__SPAN(s, p, ub, CH, SHADE, DEPTH);
    if (ub >= rb ||
        (p = sw__next_open_w(s->open, SHADE ? s->open[(ub + 1) >> 6] : after, ub + 1, rb)) < 0)
      break;
  }
  return px;
}

/* Cells *c0 .. *c1 of layer k's row r that its runs cover (*c0 > *c1 when
 * none), from the job's index when it has one (a cache line holds a
 * block's rows), else from the row's first and last runs. */
SW__INLINE void
sw__row_cells(const sw_composite_job *job, size_t idx, long ni, long *c0, long *c1)
{
  if (job->ext != NULL) {
    const sw_rowext_span x = job->ext->row[idx];
    *c0 = x.c0;
    *c1 = x.c1;
    return;
  }
  sw_rowext_of(&job->enc->rows[idx], ni - 1, c0, c1);
}

/* The block's cell rows of layer k (those its scanlines [v0, v0 + nv) can
 * read; one more below for the bilinear row) are asked of the cache ahead
 * of need: the block visits a few rows per layer, scattered through the
 * encoding, too short a stream for the hardware prefetcher.  Stage 0 asks
 * for the rows' headers (and their index entries), stage 1 (a layer later)
 * for their runs and side offsets, stage 2 (a layer later again) for the
 * first codes of each side, where the offsets say they are; unshaded,
 * stage 3 (a layer after stage 0) for the runs and codes at once.  Rows
 * the index shows empty are left out.  No image depends on it. */
SW__INLINE void
sw__prefetch_layer(const sw_composite_job *job, long k, long v0, int nv, int stage)
{
  const sw_encoding *e = job->enc;
  const long nj = (long)job->f->n[1];
  const sw_slice_place *p = &job->place[k];
  long r0 = (long)((double)v0 * p->inv[1] + p->o[1]) - 1;
  long r1 = (long)((double)(v0 + nv - 1) * p->inv[1] + p->o[1]) + 1;
  const sw_rowext *x = job->ext;
  long lo = 0, hi = nj - 1;
  if (x != NULL) {
    lo = x->layer[k].c0;
    hi = x->layer[k].c1;
  }
  r0 = r0 < lo ? lo : r0;
  r1 = r1 > hi ? hi : r1;
  if (r0 > r1)
    return;
  const size_t base = (size_t)k * (size_t)nj;
  const sw_enc_row *row = &e->rows[base];
  if (stage == 0) {
    for (const char *a = (const char *)&row[r0]; a <= (const char *)&row[r1]; a += 64)
      __builtin_prefetch(a);
    __builtin_prefetch(&row[r1]);
    if (x != NULL) {
      __builtin_prefetch(&x->row[base + (size_t)r0]);
      __builtin_prefetch(&x->row[base + (size_t)r1]);
    }
    return;
  }
  const int depth = e->depth;
  for (long r = r0; r <= r1; r++) {
    if (x != NULL ? x->row[base + (size_t)r].c0 > x->row[base + (size_t)r].c1
                  : row[r].nruns == 0)
      continue;
    if (stage == 3) {
      /* Unshaded rows keep their sides one after another (off NULL): the
       * runs and up to 4 lines of the codes in one pass, as before the
       * shaded rows took offsets (a third pass over the block's rows was
       * a tenth of cthead ct-bone's instructions). */
      __builtin_prefetch(row[r].runs);
      const char *cp = (const char *)(row[r].codes + sw_enc_side(&row[r], 0, 0, 0, depth));
      const size_t nb = (size_t)row[r].ncols * 2 * (size_t)depth * sizeof *row[r].codes;
      /* Four asks, each clamped to the codes' last byte, without a loop:
       * a short row asks for its last line again, which costs less than
       * the loop's branch (a tenth of the walk's mispredicts here). */
      const size_t last = nb > 0 ? nb - 1 : 0;
      __builtin_prefetch(cp);
      __builtin_prefetch(cp + (last < 64 ? last : 64));
      __builtin_prefetch(cp + (last < 128 ? last : 128));
      __builtin_prefetch(cp + (last < 192 ? last : 192));
      continue;
    }
    if (stage == 1) {
      __builtin_prefetch(row[r].runs);
      if (row[r].off != NULL)
        __builtin_prefetch(row[r].off);
      continue;
    }
    /* Up to 2 lines of each side's codes: a run's codes are read in
     * order, but the block's rows are too short a stream for the hardware
     * prefetcher, and fewer lines left soft-tissue scenes stalled on the
     * first load of each vector group (2 to 16 lines measured).  Shaded,
     * the rest of the side's codes and its gradient codes, up to 512 bytes
     * of directions a side: as scattered, and read as soon as a sample has
     * alpha; their misses were a fifth of a shaded frame. */
    const size_t ns = 2 * (size_t)row[r].ncols;   /* bytes of a side's codes */
    for (int side = 0; side < 2 * depth; side++) {
      const size_t ix = sw_enc_side(&row[r], 0, 0, side, depth);
      const char *cp = (const char *)(row[r].codes + ix);
      const size_t nb = ns < 2 * 64 ? ns : 2 * 64;
      for (size_t o = 0; o < nb; o += 64)
        __builtin_prefetch(cp + o);
      if (row[r].norm != NULL) {
        const size_t lim = ns < 512 ? ns : 512;
        const char *cn = (const char *)(row[r].norm + ix), *cl = (const char *)(row[r].glen + ix);
        for (size_t o = 2 * 64; o < lim; o += 64)
          __builtin_prefetch(cp + o);
        for (size_t o = 0; o < lim; o += 64)
          __builtin_prefetch(cn + o);
        for (size_t o = 0; o < lim / 2; o += 64)
          __builtin_prefetch(cl + o);
      }
    }
  }
}

/* Scanlines [v0, v0 + nv) (nv <= SW_COMPOSITE_BLOCK) through every layer,
 * front to back, layer by layer: for each layer the block reads a few
 * consecutive rows of the encoding, which lie next to each other in memory,
 * while the block's accumulators stay in the first-level cache.  Depth 1
 * samples each slice once; depth 2 samples each slab at `substeps` evenly
 * spaced points (exact trilinear samples of the volume) and the last slice
 * once more.  The first and last sample of the ray take half a step
 * (trapezoid rule). */
SW__INLINE void
sw__composite_block(const sw_composite_job *job, long v0, int nv, float *C0,
                    sw_composite_scratch *scr, sw_composite_stats *st,
                    const int CH, const int SHADE, const int DEPTH)
{
  const sw_factor *f = job->f;
  const sw_encoding *e = job->enc;
  const uint32_t W = (uint32_t)f->width;
  const size_t nw = ((size_t)W + 63) / 64;   /* bitmap words per scanline */
  const long layers = (long)e->layers;
  const size_t nj = f->n[1];
  const long ni = (long)f->n[0];
  const double S0 = f->scale[0];
  const int nsub = DEPTH == 1 ? 1 : job->substeps;
  const int unit = S0 == 1.0;            /* one intermediate pixel per voxel */
  const int unit_j = f->scale[1] == 1.0;
  uint64_t run_pixels = 0;
  int open_rows = nv;                    /* scanlines with a ray still open */
  long nopen[SW_COMPOSITE_BLOCK];        /* open pixels of each scanline */
  long wlo[SW_COMPOSITE_BLOCK], whi[SW_COMPOSITE_BLOCK];   /* words that may have one */
  uint64_t *bm = (uint64_t *)(void *)scr->next;

  for (int b = 0; b < nv; b++) {
    uint64_t *open = bm + (size_t)b * nw;
    for (size_t w = 0; w < nw; w++)
      open[w] = ~(uint64_t)0;
    if (W & 63u)
      open[nw - 1] = sw__bits(0, (W & 63u) - 1);
    nopen[b] = (long)W;
    wlo[b] = 0;
    whi[b] = (long)nw - 1;
  }
  memset(scr->alpha, 0, (size_t)nv * W * sizeof *scr->alpha);
  memset(C0, 0, (size_t)nv * W * (size_t)CH * sizeof *C0);

  sw__span s;
  memset(&s, 0, sizeof s);
  s.tscale = job->tscale;
  s.stop = job->stop_alpha;
  s.eye = job->eye;
  s.unit = unit;
  const long lo = (long)job->layer_lo, hi = job->layer_hi ? (long)job->layer_hi : layers;
  const long rlo = (long)job->row_lo, rhi = job->row_hi ? (long)job->row_hi : (long)nj;
  for (long li = 0; li < layers && open_rows > 0; li++) {
    const long k = f->k_step > 0 ? li : layers - 1 - li;
    if (k < lo || k >= hi)
      continue;
    /* Shaded, rows three layers ahead, their runs and offsets two, their
     * codes one; unshaded, rows two ahead, their runs and codes one. */
    if (SHADE) {
      if (li + 3 < layers)
        sw__prefetch_layer(job, f->k_step > 0 ? li + 3 : layers - 4 - li, v0, nv, 0);
      if (li + 2 < layers)
        sw__prefetch_layer(job, f->k_step > 0 ? li + 2 : layers - 3 - li, v0, nv, 1);
      if (li + 1 < layers)
        sw__prefetch_layer(job, f->k_step > 0 ? li + 1 : layers - 2 - li, v0, nv, 2);
    } else {
      if (li + 2 < layers)
        sw__prefetch_layer(job, f->k_step > 0 ? li + 2 : layers - 3 - li, v0, nv, 0);
      if (li + 1 < layers)
        sw__prefetch_layer(job, f->k_step > 0 ? li + 1 : layers - 2 - li, v0, nv, 3);
    }
    /* The layer's rows that hold anything, within the job's. */
    long rmin = rlo, rmax = rhi < (long)nj ? rhi - 1 : (long)nj - 1;
    if (job->ext != NULL) {
      const sw_rowext_span lr = job->ext->layer[k];
      rmin = rmin > lr.c0 ? rmin : lr.c0;
      rmax = rmax < lr.c1 ? rmax : lr.c1;
    }
    if (rmin > rmax)
      continue;
    const sw_slice_place *p = &job->place[k];
    const int last = li == layers - 1;
    const int nsamp = nsub + (DEPTH == 2 && last);
    for (int m = 0; m < nsamp; m++) {
      /* Position in the slab, 0 at slice k, 1 at slice k+1, in ray order. */
      const double fk = DEPTH == 1 ? 0.0
                        : (f->k_step > 0 ? (double)m / nsub : 1.0 - (double)m / nsub);
      const int end = DEPTH == 1 ? (k == 0 || k == layers - 1)
                                 : ((li == 0 && m == 0) || (last && m == nsub));
      s.tab = end ? job->tab_half : job->tab_full;
      const double o0 = p->o[0] + fk * f->sh[0], o1 = p->o[1] + fk * f->sh[1];
      s.o0 = o0;
      s.inv0 = p->inv[0];
      s.wk = (float)fk;
      /* With one pixel per voxel every pixel of this sample plane has the
       * same cell offset and weight. */
      if (unit) {
        s.ubase = (long)(o0 + SW_FACTOR_SNAP + 1e6) - 1000000;
        double wd = o0 - (double)s.ubase;
        s.uw = wd <= 0.0 ? 0.0f : (wd >= 1.0 ? 1.0f : (float)wd);
      }
      /* With one pixel per voxel along j too, the rows of this plane are
       * v + rbase with one weight. */
      long rbase = 0;
      double rw = 0.0;
      if (unit_j) {
        rbase = (long)(o1 + SW_FACTOR_SNAP + 1e6) - 1000000;
        rw = o1 - (double)rbase;
      }
      /* The scanlines whose rows can hold anything: with one row per
       * scanline, those of the layer's non-empty rows, found without
       * visiting the others. */
      int b0 = 0, b1 = nv - 1;
      if (unit_j) {
        const long f0 = rmin - rbase - v0, f1 = rmax - rbase - v0;
        b0 = f0 > 0 ? (int)(f0 < nv ? f0 : nv) : 0;
        b1 = f1 < nv - 1 ? (int)(f1 < 0 ? -1 : f1) : nv - 1;
      }
      for (int b = b0; b <= b1; b++) {
        if (nopen[b] == 0)
          continue;   /* every ray of this scanline has terminated */
        const long v = v0 + b;
        /* Cell row r and its weight; r = nj-1 is the doubled last row,
         * valid only exactly on that row (the box is closed). */
        long r;
        double wjd;
        if (unit_j) {
          r = v + rbase;
          wjd = rw;
        } else {
          double y = (double)v * p->inv[1] + o1;
          r = (long)(y + SW_FACTOR_SNAP + 1.0) - 1;
          wjd = y - (double)r;
        }
        if (r < rmin || r > rmax || (r == (long)nj - 1 && wjd > SW_FACTOR_SNAP))
          continue;
        const size_t ri = (size_t)k * nj + (size_t)r;
        long rc0, rc1;
        sw__row_cells(job, ri, ni, &rc0, &rc1);
        if (rc0 > rc1)
          continue;
        /* Clip planes narrow the scanline to one interval of pixels. */
        long cla = 0, clb = (long)W - 1;
        if (job->nclip > 0 && !sw_composite_clip_span(job, v, (double)k + fk, (long)W, &cla, &clb))
          continue;
        /* Pixels outside the words that still have an open one are done. */
        long plo = wlo[b] * 64, phi = whi[b] * 64 + 63;
        plo = plo < cla ? cla : plo;
        phi = phi > clb ? clb : phi;
        /* The row's extent against the open pixels: a row over closed ones
         * costs a word test or two, and its runs are not read. */
        uint64_t *open = bm + (size_t)b * nw;
        long ra, rb, pa;
        sw__run_px(&s, rc0, rc1, ni, S0, &ra, &rb);
        ra = ra < plo ? plo : ra;
        rb = rb > phi ? phi : rb;
        if (ra > rb || (pa = sw__next_open(open, ra, rb)) < 0)
          continue;
        s.wj = wjd > 0.0 ? (float)wjd : 0.0f;
        s.C = C0 + (size_t)b * W * (size_t)CH;
        s.A = scr->alpha + (size_t)b * W;
        s.open = open;
        if (SHADE) {
          /* The gradients' corner weights: only shading reads them. */
          const float wj = s.wj, wk = s.wk;
          s.gw[0] = DEPTH == 1 ? 1.0f - wj : (1.0f - wk) * (1.0f - wj);
          s.gw[1] = DEPTH == 1 ? wj : (1.0f - wk) * wj;
          s.gw[2] = wk * (1.0f - wj);
          s.gw[3] = wk * wj;
        }
        const uint64_t opaque0 = s.opaque;
        run_pixels += sw__walk_row(&s, &e->rows[ri], ni, S0, plo, rb, pa, CH, SHADE, DEPTH);
        const long closed = (long)(s.opaque - opaque0);
        if (closed > 0) {
          nopen[b] -= closed;
          if (nopen[b] == 0) {
            open_rows--;
          } else {
            while (open[wlo[b]] == 0)
              wlo[b]++;
            while (open[whi[b]] == 0)
              whi[b]--;
          }
        }
      }
    }
  }
  st->run_pixels += run_pixels;
  st->samples += s.samples;
  st->composited += s.composited;
  st->opaque_rays += s.opaque;
}

/* composite.c's copy is its own; the vector files' are the functions above. */
#ifndef SW__ROWS_LINKAGE
#define SW__ROWS_LINKAGE static
#endif
SW__ROWS_LINKAGE void
SW__ROWS_NAME(const sw_composite_job *job, int v0, int v1, float *inter, float *alpha,
              sw_composite_scratch *scratch, sw_composite_stats *st)
{
  const size_t W = (size_t)job->f->width;
  const size_t row_floats = W * (size_t)job->channels;
  const int variant = (job->channels == 3) * 4 + (job->shade != 0) * 2 + (job->enc->depth == 2);
  for (int v = v0; v < v1; v += SW_COMPOSITE_BLOCK) {
    int nv = v1 - v < SW_COMPOSITE_BLOCK ? v1 - v : SW_COMPOSITE_BLOCK;
    float *C = inter + (size_t)v * row_floats;
    switch (variant) {
    case 0: sw__composite_block(job, v, nv, C, scratch, st, 1, 0, 1); break;
    case 1: sw__composite_block(job, v, nv, C, scratch, st, 1, 0, 2); break;
    case 2: sw__composite_block(job, v, nv, C, scratch, st, 1, 1, 1); break;
    case 3: sw__composite_block(job, v, nv, C, scratch, st, 1, 1, 2); break;
    case 4: sw__composite_block(job, v, nv, C, scratch, st, 3, 0, 1); break;
    case 5: sw__composite_block(job, v, nv, C, scratch, st, 3, 0, 2); break;
    case 6: sw__composite_block(job, v, nv, C, scratch, st, 3, 1, 1); break;
    default: sw__composite_block(job, v, nv, C, scratch, st, 3, 1, 2); break;
    }
    if (alpha != NULL)
      memcpy(alpha + (size_t)v * W, scratch->alpha, (size_t)nv * W * sizeof *alpha);
  }
}

#endif
