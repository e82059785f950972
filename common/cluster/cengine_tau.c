/* cengine_tau.c: where a frame's samples were really composited, for the
 * next frames' strip costs (sw_planes_tau).
 *
 * The cost model counts every run's pixels as samples; early ray
 * termination and the skipping of opaque pixels leave 10-20% of them on
 * cthead `ct-bone`, more where the bone is thin, fewer behind a skull
 * wall.  The fit prices the frame's mean share, so a strip of the image's
 * thin part cost less than its time and one of its thick part more: on the
 * lab, 20% of a strip that a quota change moved, and the speeds measured
 * on the old strips no longer held for the new ones (issue 11).  Each
 * worker reports the samples it composited in its STRIP; a frame whose
 * scanlines all came back once gives one factor per strip, its share over
 * the frame's, and the axis's next frames weigh their samples by it while
 * the view stays within SW__TAU_DEG of that frame's (an orbit of bench's 24
 * views moves 15 degrees a frame: the counts as they are). */
#include "cengine_int.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define SW__TAU_DEG 5.0
#define SW__TAU_DH 32   /* the height may change by 2 + a 32nd */

/* How far apart two angles are, in degrees (0..180). */
static double
sw__deg_apart(double a, double b)
{
  double d = fmod(fabs(a - b), 360.0);
  return d > 180.0 ? 360.0 - d : d;
}

void
sw__cengine_tau_plan(sw_cengine *ce)
{
  sw__cframe *F = ce->fr;
  const int axis = F->f.axis, H = F->f.height;
  F->tau_mean = 0.0;
  const sw_planes_tau *t = &ce->tau[axis];
  const sw_view *a = &F->view, *b = &ce->tau_view[axis];
  /* A view a few degrees on: the intermediate image a few scanlines
   * taller or shorter, its content where it was (the segments clipped). */
  const int dh = abs(ce->tau_height[axis] - H);
  if (ce->method != SW_PARTITION_WEIGHTED || !ce->o.tau || t->n == 0 ||
      dh > 2 + H / SW__TAU_DH || a->width != b->width || a->height != b->height ||
      a->zoom != b->zoom || sw__deg_apart(a->azimuth, b->azimuth) > SW__TAU_DEG ||
      fabs(a->elevation - b->elevation) > SW__TAU_DEG)
    return;
  sw_planes_tau c = { .rest = t->rest };
  for (int i = 0; i < t->n; i++) {
    const int v0 = t->v0[i], v1 = t->v1[i] < H ? t->v1[i] : H;
    if (v0 < v1) {
      c.v0[c.n] = v0;
      c.v1[c.n] = v1;
      c.tau[c.n++] = t->tau[i];
    }
  }
  if (sw_planes_frame_tau(&F->pf, &c) == 0)   /* m4's given costs keep the counts */
    F->tau_mean = ce->tau_mean[axis];
}

/* A strip's speed sample, when its scanlines changed owner since the
 * factors were measured, would count them at another strip's factor: a
 * worker given the thin part of the old one's looked faster than it is
 * for the 200 ms of its window (bonsai, lab1 from 25% to 100%: its share
 * 0.05 over the target for 20 frames).  Its own report says what it
 * composited, in the weighed samples' units once divided by the share
 * they count at 1. */
double
sw__cengine_tau_cost(const sw_cengine *ce, int v0, int v1, double cost, uint64_t samples)
{
  const sw__cframe *F = ce->fr;
  if (!(F->tau_mean > 0))
    return cost;
  const double est = sw_planes_samples_weighed(&F->pf, v0, v1);
  if (!(est >= 0))
    return cost;
  const double qs = (double)F->pf.model.q[SW_COST_SAMPLES] / SW_COST_ONE;
  const double c = cost + qs * ((double)samples / F->tau_mean - est);
  return c > 0 ? c : cost;
}

static int
sw__cmp_strip(const void *x, const void *y)
{
  const sw__strip *a = *(const sw__strip *const *)x, *b = *(const sw__strip *const *)y;
  return (a->v0 > b->v0) - (a->v0 < b->v0);
}

void
sw__cengine_tau_measure(sw_cengine *ce)
{
  const sw__cframe *F = ce->fr;
  const int axis = F->f.axis;
  if (ce->method != SW_PARTITION_WEIGHTED || !ce->o.tau ||
      F->nstrips < 1 || F->nstrips > SW_PLANES_TAU_SEGS)
    return;
  const sw__strip *s[SW_PLANES_TAU_SEGS];
  int n = 0;
  for (int i = 0; i < F->nstrips; i++) {
    const sw__strip *x = &F->strips[i];
    if (x->mode != SW_FRAME_SHEARED || x->reissued || !x->arrived || x->owner < 0)
      return;   /* a scanline twice or not reported: this frame says nothing */
    if (x->v1 > x->v0)
      s[n++] = x;
  }
  qsort(s, (size_t)n, sizeof *s, sw__cmp_strip);
  double counted[SW_PLANES_TAU_SEGS], got = 0.0, all = 0.0;
  for (int i = 0; i < n; i++) {
    if (s[i]->v0 != (i ? s[i - 1]->v1 : 0))
      return;   /* a gap or an overlap */
    counted[i] = sw_planes_samples(&F->pf, s[i]->v0, s[i]->v1);
    if (counted[i] < 0)
      return;   /* per-scanline costs: not split by term */
    got += (double)s[i]->samples;
    all += counted[i];
  }
  if (n == 0 || s[n - 1]->v1 != F->f.height || !(got > 0) || !(all > 0))
    return;
  sw_planes_tau t = { .n = n, .rest = SW_PLANES_TAU_ONE };
  const double mean = got / all;
  for (int i = 0; i < n; i++) {
    double r = counted[i] > 0 ? (double)s[i]->samples / counted[i] / mean : 1.0;
    r = round(r * SW_PLANES_TAU_ONE);
    t.v0[i] = s[i]->v0;
    t.v1[i] = s[i]->v1;
    t.tau[i] = r < 1 ? 1 : r > SW_PLANES_TAU_MAX ? SW_PLANES_TAU_MAX : (int32_t)r;
  }
  for (int i = 0; i < n; i++)
    sw__cengine_trace("tau frame=%u axis=%d [%d, %d) got=%llu counted=%.0f tau=%d\n", F->frame_id,
                      axis, t.v0[i], t.v1[i], (unsigned long long)s[i]->samples, counted[i],
                      t.tau[i]);
  ce->tau[axis] = t;
  ce->tau_mean[axis] = mean;
  ce->tau_view[axis] = F->view;
  ce->tau_height[axis] = F->f.height;
}
