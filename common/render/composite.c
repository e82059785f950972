/* composite.c: front-to-back compositing of run-length-encoded slices.
 *
 * One loop body serves every variant (gray or RGB, shaded or not): it is
 * force-inlined into four callers with constant arguments, so each variant is
 * compiled without the branches it does not need.
 */
#include "sw_composite.h"

#include <math.h>
#include <string.h>

#if defined(__GNUC__)
#define SW__INLINE static inline __attribute__((always_inline))
#else
#define SW__INLINE static inline
#endif

/* First non-opaque pixel at or after u; links are halved as they are walked. */
SW__INLINE uint32_t
sw__next_open(uint32_t *next, uint32_t u)
{
  while (next[u] != u) {
    next[u] = next[next[u]];
    u = next[u];
  }
  return u;
}

/* Bilinear interpolation of one (top, bottom) pair of columns c and c+1;
 * `stride` is the distance between columns. */
SW__INLINE float
sw__bilerp(const uint16_t *p, size_t stride, float wi, float wj)
{
  float top = (float)p[0] + wi * ((float)p[stride] - (float)p[0]);
  float bot = (float)p[1] + wi * ((float)p[stride + 1] - (float)p[1]);
  return top + wj * (bot - top);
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

/* The gradient of one column at the sample's row and plane: its 2 * depth
 * samples' gradient codes (top and bottom of each plane, beside the codes)
 * decoded (direction times length, sw_classify.h) and blended with weights
 * w (top, bottom of the first plane, then of the second). */
typedef struct {
  float x, y, z;
} sw__vec3;

/* One sample's gradient, weighted, added to g. */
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

SW__INLINE sw__vec3
sw__col_grad(const uint16_t *n, const uint8_t *l, int depth, const float w[4])
{
  sw__vec3 g = { 0.0f, 0.0f, 0.0f };
  sw__grad_add(&g, n[0], l[0], w[0]);
  sw__grad_add(&g, n[1], l[1], w[1]);
  if (depth == 2) {
    sw__grad_add(&g, n[2], l[2], w[2]);
    sw__grad_add(&g, n[3], l[3], w[3]);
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
  const long layers = (long)e->layers;
  const size_t nj = f->n[1];
  const long ni = (long)f->n[0];
  const double S0 = f->scale[0];
  const int nsub = DEPTH == 1 ? 1 : job->substeps;
  const float tscale = job->tscale, stop = job->stop_alpha;
  const int stride = 1 + CH;
  const size_t cw = 2 * (size_t)DEPTH;   /* codes per column */
  const int unit = S0 == 1.0;            /* one intermediate pixel per voxel */
  uint64_t samples = 0, composited = 0, opaque = 0, run_pixels = 0;
  int open_rows = nv;                    /* scanlines with a ray still open */
  uint8_t row_open[SW_COMPOSITE_BLOCK];

  for (int b = 0; b < nv; b++) {
    uint32_t *next = scr->next + (size_t)b * (W + 1);
    for (uint32_t u = 0; u <= W; u++)
      next[u] = u;
    row_open[b] = 1;
  }
  memset(scr->alpha, 0, (size_t)nv * W * sizeof *scr->alpha);
  memset(C0, 0, (size_t)nv * W * (size_t)CH * sizeof *C0);

  const long lo = (long)job->layer_lo, hi = job->layer_hi ? (long)job->layer_hi : layers;
  const long rlo = (long)job->row_lo, rhi = job->row_hi ? (long)job->row_hi : (long)nj;
  for (long li = 0; li < layers; li++) {
    const long k = f->k_step > 0 ? li : layers - 1 - li;
    if (k < lo || k >= hi)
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
      const float *tab = end ? job->tab_half : job->tab_full;
      const double o0 = p->o[0] + fk * f->sh[0], o1 = p->o[1] + fk * f->sh[1];
      const double inv0 = p->inv[0];
      const float wk = (float)fk;
      /* With one pixel per voxel every pixel of this sample plane has the
       * same cell offset and weight. */
      long ubase = 0;
      float uw = 0.0f;
      if (unit) {
        ubase = (long)(o0 + SW_FACTOR_SNAP + 1e6) - 1000000;
        double wd = o0 - (double)ubase;
        uw = wd <= 0.0 ? 0.0f : (wd >= 1.0 ? 1.0f : (float)wd);
      }
      /* With one pixel per voxel along j too, the rows of this plane are
       * v + rbase with one weight. */
      const int unit_j = f->scale[1] == 1.0;
      long rbase = 0;
      double rw = 0.0;
      if (unit_j) {
        rbase = (long)(o1 + SW_FACTOR_SNAP + 1e6) - 1000000;
        rw = o1 - (double)rbase;
      }
      for (int b = 0; b < nv; b++) {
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
        if (r < 0 || r > (long)nj - 1 || (r == (long)nj - 1 && wjd > SW_FACTOR_SNAP))
          continue;
        if (r < rlo || r >= rhi)
          continue;
        const sw_enc_row *er = &e->rows[(size_t)k * nj + (size_t)r];
        if (er->nruns == 0)
          continue;
        if (!row_open[b])
          continue;   /* every ray of this scanline has terminated */
        const float wj = wjd > 0.0 ? (float)wjd : 0.0f;
        float *C = C0 + (size_t)b * W * (size_t)CH;
        float *A = scr->alpha + (size_t)b * W;
        uint32_t *next = scr->next + (size_t)b * (W + 1);
        const sw_run *run = er->runs;
        const sw_run *run_end = run + er->nruns;
        size_t colx = 0;
        for (; run < run_end; colx += run->len + 1, run++) {
          const long c0 = run->start;
          long c1 = (long)run->start + (long)run->len - 1;
          if (c1 > ni - 1)
            c1 = ni - 1;
          /* Pixels whose position falls in cells c0..c1 (closed at the last sample). */
          long ua, ub;
          if (unit) {
            ua = c0 - ubase;
            ub = c1 - ubase - (c1 == ni - 1 && uw > 0.0f);
          } else {
            ua = (long)ceil(((double)c0 - SW_FACTOR_SNAP - o0) * S0);
            ub = c1 == ni - 1 ? (long)floor(((double)c1 + SW_FACTOR_SNAP - o0) * S0)
                              : (long)ceil(((double)c1 + 1.0 - SW_FACTOR_SNAP - o0) * S0) - 1;
          }
          if (ua < 0)
            ua = 0;
          if (ub > (long)W - 1)
            ub = (long)W - 1;
          if (ua > ub)
            continue;
          run_pixels += (uint64_t)(ub - ua) + 1;
          /* Columns of this run: cell c uses columns c - c0 and c - c0 + 1. */
          const uint16_t *col = er->codes + cw * colx;
          const uint16_t *norm = SHADE ? er->norm + cw * colx : NULL;
          const uint8_t *glen = SHADE ? er->glen + cw * colx : NULL;
          /* Column gradients at this row and plane: a pixel's right column
           * is the next pixel's left one, so each is decoded once. */
          long gc = -2;           /* cell whose columns g0, g1 hold */
          const float gw[4] = { DEPTH == 1 ? 1.0f - wj : (1.0f - wk) * (1.0f - wj),
                                DEPTH == 1 ? wj : (1.0f - wk) * wj, wk * (1.0f - wj), wk * wj };
          sw__vec3 g0 = { 0.0f, 0.0f, 0.0f }, g1 = { 0.0f, 0.0f, 0.0f };
          uint32_t u = sw__next_open(next, (uint32_t)ua);
          const uint32_t u1 = (uint32_t)ub;
          while (u <= u1) {
            long c;
            float wi;
            if (unit) {
              c = (long)u + ubase;
              wi = uw;
            } else {
              double x = (double)u * inv0 + o0;
              c = (long)(x + SW_FACTOR_SNAP + 1.0) - 1;
              double wd = x - (double)c;
              wi = wd <= 0.0 ? 0.0f : (wd >= 1.0 ? 1.0f : (float)wd);
              if (c < c0 || c > c1) {   /* rounding at a run's end: clamp to it */
                wd = x - (double)(c < c0 ? c0 : c1);
                c = c < c0 ? c0 : c1;
                wi = wd <= 0.0 ? 0.0f : (wd >= 1.0 ? 1.0f : (float)wd);
              }
            }
            const uint16_t *cp = col + cw * (size_t)(c - c0);
            float q = sw__bilerp(cp, cw, wi, wj);
            if (DEPTH == 2)
              q += wk * (sw__bilerp(cp + 2, cw, wi, wj) - q);
            const float *t = tab + (size_t)(int)(q * tscale + 0.5f) * (size_t)stride;
            samples++;
            composited += t[0] > 0.0f;
            /* Unshaded, a zero-alpha sample adds zeros: compositing it costs
             * less than the mispredicted branch that would skip it.  Shaded,
             * the branch saves the normal. */
            if (!SHADE || t[0] > 0.0f) {
              float T = 1.0f - A[u];
              float fac = 1.0f;
              if (SHADE) {
                if (c != gc) {
                  const size_t x = cw * (size_t)(c - c0);
                  g0 = c == gc + 1 ? g1 : sw__col_grad(norm + x, glen + x, DEPTH, gw);
                  g1 = sw__col_grad(norm + x + cw, glen + x + cw, DEPTH, gw);
                  gc = c;
                }
                fac = sw__shade_factor(g0, g1, wi, job->eye);
              }
              for (int ch = 0; ch < CH; ch++)
                C[(size_t)u * CH + ch] += T * t[1 + ch] * fac;
              A[u] += T * t[0];
              if (A[u] >= stop) {
                next[u] = u + 1;
                opaque++;
              }
            }
            u = sw__next_open(next, u + 1);
          }
        }
        if (sw__next_open(next, 0) >= W) {
          row_open[b] = 0;
          open_rows--;
        }
      }
    }
    if (open_rows == 0)
      break;   /* every ray of the block has terminated */
  }
  st->run_pixels += run_pixels;
  st->samples += samples;
  st->composited += composited;
  st->opaque_rays += opaque;
}

void
sw_composite_rows(const sw_composite_job *job, int v0, int v1, float *inter,
                  float *alpha, sw_composite_scratch *scratch,
                  sw_composite_stats *st)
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
