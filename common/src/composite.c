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

SW__INLINE float
sw__shade_factor(const float *g0, const float *g1, float wi, float wj,
                 const float eye[3])
{
  /* g0: column x (top xyz, bottom xyz), g1: column x + 1. */
  float g[3];
  for (int a = 0; a < 3; a++) {
    float top = g0[a] + wi * (g1[a] - g0[a]);
    float bot = g0[3 + a] + wi * (g1[3 + a] - g0[3 + a]);
    g[a] = top + wj * (bot - top);
  }
  float len2 = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
  if (!(len2 > 0.0f))
    return 1.0f;
  float dot = g[0] * eye[0] + g[1] * eye[1] + g[2] * eye[2];
  return 0.3f + 0.7f * fabsf(dot) / sqrtf(len2);
}

SW__INLINE void
sw__composite_row(const sw_composite_job *job, long v, float *C,
                  sw_composite_scratch *scr, sw_composite_stats *st,
                  const int CH, const int SHADE)
{
  const sw_factor *f = job->f;
  const sw_encoding *e = job->enc;
  const uint32_t W = (uint32_t)f->width;
  float *A = scr->alpha;
  uint32_t *next = scr->next;
  const long nk = (long)f->n[2];
  const size_t nj = f->n[1];
  const float tscale = job->tscale, stop = job->stop_alpha;
  const int stride = 1 + CH;
  uint64_t samples = 0, composited = 0, opaque = 0;

  for (uint32_t u = 0; u <= W; u++)
    next[u] = u;
  memset(A, 0, W * sizeof *A);
  memset(C, 0, (size_t)W * (size_t)CH * sizeof *C);

  long k = f->k_step > 0 ? 0 : nk - 1;
  for (long s = 0; s < nk; s++, k += f->k_step) {
    const sw_slice_place *p = &job->place[k];
    long r = v + p->base[1];
    if (r < 0 || r > p->cmax[1])
      continue;
    if (sw__next_open(next, 0) >= W)
      break;   /* every ray of this scanline has terminated */
    const float *tab = (k == 0 || k == nk - 1) ? job->tab_half : job->tab_full;
    size_t row = (size_t)k * nj + (size_t)r;
    const sw_run *run = e->runs + e->row_run[row];
    const sw_run *run_end = e->runs + e->row_run[row + 1];
    size_t colx = e->row_col[row];
    const float wi = p->w[0], wj = p->w[1];
    const long base = p->base[0], cmax = p->cmax[0];
    for (; run < run_end; colx += run->len + 1, run++) {
      long c0 = run->start, c1 = (long)run->start + (long)run->len - 1;
      if (c1 > cmax)
        c1 = cmax;
      if (c0 > c1)
        continue;
      /* Column of cell c is colx + (c - start). */
      const sw_col *col = e->cols + colx;
      const long start = run->start;
      const float *grad = SHADE ? e->grad + 6 * colx : NULL;
      uint32_t u = sw__next_open(next, (uint32_t)(c0 - base));
      const uint32_t u1 = (uint32_t)(c1 - base);
      while (u <= u1) {
        long c = (long)u + base;
        const sw_col *c0p = col + (c - start);
        float top = (float)c0p[0].top + wi * ((float)c0p[1].top - (float)c0p[0].top);
        float bot = (float)c0p[0].bot + wi * ((float)c0p[1].bot - (float)c0p[0].bot);
        float q = top + wj * (bot - top);
        const float *t = tab + (size_t)(int)(q * tscale + 0.5f) * (size_t)stride;
        samples++;
        if (t[0] > 0.0f) {
          float T = 1.0f - A[u];
          float fac = 1.0f;
          if (SHADE)
            fac = sw__shade_factor(grad + 6 * (c - start), grad + 6 * (c - start + 1), wi, wj, job->eye);
          for (int ch = 0; ch < CH; ch++)
            C[(size_t)u * CH + ch] += T * t[1 + ch] * fac;
          A[u] += T * t[0];
          composited++;
          if (A[u] >= stop) {
            next[u] = u + 1;
            opaque++;
          }
        }
        u = sw__next_open(next, u + 1);
      }
    }
  }
  st->samples += samples;
  st->composited += composited;
  st->opaque_rays += opaque;
}

void
sw_composite_rows(const sw_composite_job *job, int v0, int v1, float *inter,
                  sw_composite_scratch *scratch, sw_composite_stats *st)
{
  const size_t row_floats = (size_t)job->f->width * (size_t)job->channels;
  for (int v = v0; v < v1; v++) {
    float *C = inter + (size_t)v * row_floats;
    if (job->channels == 1) {
      if (job->shade)
        sw__composite_row(job, v, C, scratch, st, 1, 1);
      else
        sw__composite_row(job, v, C, scratch, st, 1, 0);
    } else {
      if (job->shade)
        sw__composite_row(job, v, C, scratch, st, 3, 1);
      else
        sw__composite_row(job, v, C, scratch, st, 3, 0);
    }
  }
}
