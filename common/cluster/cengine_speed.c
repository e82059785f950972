/* cengine_speed.c: the coordinator engine's worker speeds (see sw_cengine.h,
 * cengine_int.h): each frame's strip timings become one sample per worker,
 * its general speed the sustained rate over a window of its recent work
 * (sw_speed.h); the speed a frame is planned and judged with is that times
 * the factor of its kind of work.
 *
 * The kind: everything that sets the time per counted sample and is fixed
 * for a scene (shading, substeps, supersampling, stop opacity: the engine
 * has one) is in every sample; what changes between frames is the
 * principal axis (another encoding: other runs, other early termination),
 * and the output size does not reach the workers (they render the
 * intermediate image).  So the engine keeps, per axis, the last frames'
 * rates over the workers' general speeds before them (the workers' costs
 * over their ms weighted by those speeds): a factor common to every
 * worker, which calibrates expected times (deadlines, the straggler rule)
 * and never moves the shares, while a quota that slows one worker moves
 * its general speed, for every axis (the change detector of sw_speed.h).
 */
#include "cengine_int.h"

#include "sw_cpus.h"
#include "sw_now.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* SHEARWARP_SPEED_TRACE=FILE: one line per strip timing, folded sample and
 * plan, to see on the lab how a speed follows a change (issue 11).  Opened
 * once, on the first line; appended to, never closed (a diagnostic). */
void
sw__cengine_trace(const char *fmt, ...)
{
  static FILE *f;
  static int tried;
  if (!tried) {
    tried = 1;
    const char *path = getenv("SHEARWARP_SPEED_TRACE");
    if (path != NULL && *path)
      f = fopen(path, "a");
  }
  if (f == NULL)
    return;
  va_list ap;
  va_start(ap, fmt);
  vfprintf(f, fmt, ap);
  va_end(ap);
  fflush(f);
}

double
sw_cengine_speed(const sw_cengine *ce, int id)
{
  return id >= 0 && id < ce->nworkers ? ce->w[id].speed : 0.0;
}

void
sw_cengine_set_speed(sw_cengine *ce, int id, double speed)
{
  if (id >= 0 && id < ce->nworkers) {
    sw__cworker *w = &ce->w[id];
    w->speed = w->general = speed;   /* a seed: measurements start again */
    sw_speed_init(&w->est, speed);
    sw_fixed_init(&w->fix);
    w->fcost = w->fms = w->fgen = w->fgen_ms = 0.0;
    w->fn = 0;
    w->share = w->acpu = w->awall = w->avail_hi = 0.0;
  }
}

/* A sample whose strips came from frames of two axes (frames in flight
 * across an axis switch): a kind of its own, which the change detector
 * never judges against either axis (sw_speed.h).  Traced on the lab: the
 * first sample after bonsai's switch held the new axis's strips under the
 * old axis's label, 8x slower per counted sample, and reset the window. */
#define SW__KIND_MIXED 3

/* How far a reported quota must move to count as a change of speed: the
 * quota files are exact, so this only keeps rounding from rescaling. */
#define SW__SHARE_JUMP 1.1
/* The weight a strip's CPU and wall times keep per newer strip. */
#define SW__AVAIL_DECAY 0.9

/* The share of a core worker w's render got under its last quota: its
 * render threads' CPU over the wall time of those renders, on the
 * worker's own clock (decayed over its recent strips), the quota at most;
 * before any strip at this quota, what it got before its quota last went
 * down, or the quota.  A strip that fits in one quota slice runs at full
 * speed (CPU = wall) and the stall comes after it, so this only says
 * whether the machine, not the quota, is what holds it back. */
static double
sw__core_got(const sw__cworker *w)
{
  double got = w->awall > 0 && w->acpu > 0 ? w->acpu / w->awall
               : w->avail_hi > 0           ? w->avail_hi
                                           : w->share;
  return got < w->share ? got : w->share;
}

/* The factor a quota change from w->share to q makes of w's speed.  Its
 * speed is its CPU rate times the share of a core it gets, and that is the
 * quota only when the quota binds: on a busy machine a worker at a 100%
 * quota may get 40% of a core, and a 25% quota then costs it 0.625x, not
 * 0.25x.  So the share it got says which: within 10% of the old quota, the
 * quota bound and the new one will (going up, up to the share it got
 * before the quota last went down, when known); below it, the machine
 * bound and the new quota binds only if smaller. */
static double
sw__quota_factor(sw__cworker *w, double q)
{
  double got = sw__core_got(w);
  double next;
  if (q < w->share) {
    w->avail_hi = got;
    next = q < got ? q : got;
  } else {
    next = got >= 0.9 * w->share ? q : got;
    if (w->avail_hi > got && w->avail_hi < next)
      next = w->avail_hi;
  }
  return got > 0 && next > 0 ? next / got : q / w->share;
}

static double sw__median_of(const double *v, int n);

/* The factor of axis's kind of work: its cost per ms over the workers'
 * general speeds (1 before any frame of it). */
static double
sw__kind_factor(const sw_cengine *ce, int axis)
{
  return ce->nkind[axis] > 0 ? sw__median_of(ce->kind[axis], ce->nkind[axis]) : 1.0;
}

/* The fixed part every worker's split uses: the mean of the live workers'
 * fits.  The same code on the same kind of CPU has the same fixed part in
 * cost (a quota scales both parts), and on the loaded lab each worker's
 * own fit, from its own noisy strips, differed enough between the two to
 * give the slower one the larger share, flipping with the axis. */
static double
sw__fixed_common(const sw_cengine *ce)
{
  double sum = 0.0;
  int n = 0;
  for (int i = 0; i < ce->nworkers; i++)
    if (ce->w[i].alive && ce->w[i].fix.fitted) {
      sum += sw_fixed_get(&ce->w[i].fix);
      n++;
    }
  return n > 0 ? sum / n : 0.0;
}

/* The speed a worker is planned with is its sustained rate, the fixed
 * part of its strips included (sw_speed.h): over its window its strips
 * cost u on average (general units) and took (u + A) / g each at the
 * speed g of the part proportional to cost, so g = rate * (u + A) / u (in
 * any units), and a strip takes A / g besides: A / (u + A) of its mean
 * strip's ms, u over its general rate.  Without a fixed part or a strip
 * cost (nothing measured yet) the rate is the speed. */
double
sw_cengine_split_speed(const sw_cengine *ce, int id, double rate, double *fixed_ms)
{
  *fixed_ms = 0.0;
  if (id < 0 || id >= ce->nworkers || !(rate > 0) || !ce->o.fixed)
    return rate;
  const sw__cworker *w = &ce->w[id];
  const double A = sw__fixed_common(ce), u = sw_speed_strip_cost(&w->est);
  if (!(A > 0) || !(u > 0) || !(w->general > 0))
    return rate;
  *fixed_ms = A / (u + A) * (u / w->general);   /* that share of its mean strip's ms */
  return rate * (u + A) / u;
}

int
sw__cengine_weigh(sw_cengine *ce, const int *ids, const double *speed, int p, int v0, int v1,
                  int whole, double *weight, sw_strip *split, int *have, sw_diag *diag)
{
  *have = 0;
  double prop[SW_CENGINE_MAX_WORKERS], fixed[SW_CENGINE_MAX_WORKERS];
  for (int k = 0; k < p; k++)
    prop[k] = sw_cengine_split_speed(ce, ids[k], speed[k], &fixed[k]);
  int err = sw_partition_fixed_speeds(weight, prop, fixed, p, sw_planes_cost(&ce->fr->pf, v0, v1));
  if (err)
    return sw_diag_set(diag, err, "cluster: weighing %d workers failed", p);
  /* A frame's whole split (not a re-plan of lost scanlines) keeps its
   * shares while moving them gains less than it costs. */
  return whole ? sw__cengine_hold_shares(ce, ids, weight, prop, fixed, p, split, have, diag) : 0;
}

/* One more strip's timing of worker id for the frame being measured: its
 * cost, the wall ms of its render on the worker's own clock (the time on
 * the link and in the queues is not the worker's speed), and what the
 * worker reported of its CPU quota (issue 11).  Under a quota the strip's
 * time is its CPU time over the share of a core it gets (sw__core_got):
 * a strip that fits in one quota slice runs at full speed and the stall
 * comes later, outside its render, so its wall time says too little, and
 * its CPU time says the same whatever the slice did.  A new share is a
 * new speed at once (sw__quota_factor): without it the change detector
 * needs a few frames of samples at the new level, on top of the frames
 * already planned.  That factor is a guess (the share of a core the worker
 * will get), so it is a prior that the next ~50 ms of samples replace
 * (sw_speed_known), not a window of old samples rescaled. */
static void
sw__measure(sw_cengine *ce, int id, int axis, double cost, double ms, double cpu_ms,
            double cpu_share)
{
  if (ce->method == SW_PARTITION_M4 || !(cost > 0.0) || !(ms > 0.0) || !isfinite(cost) ||
      !isfinite(ms))
    return;   /* m4 does not weigh by speed; no samples or no time says nothing */
  sw__cworker *w = &ce->w[id];
  const double wall = ms;
  double rescale = 1.0;
  if (cpu_share > 0.0 && isfinite(cpu_share)) {
    double r = w->share > 0.0 ? cpu_share / w->share : 1.0;
    if (r > SW__SHARE_JUMP || r * SW__SHARE_JUMP < 1.0) {
      r = rescale = sw__quota_factor(w, cpu_share);
      sw_speed_known(&w->est, r);   /* the old samples are another machine's */
      sw_fixed_rescale(&w->fix, r);
      w->general *= r;
      w->speed *= r;
      w->fcost *= r;   /* the frame measured so far ran at the old share */
      w->fgen *= r;
      w->acpu = w->awall = 0.0;
    }
    w->share = cpu_share;   /* (a strip without a report, a late one, keeps it) */
    if (cpu_ms > 0.0 && isfinite(cpu_ms)) {
      w->acpu = SW__AVAIL_DECAY * w->acpu + cpu_ms;
      w->awall = SW__AVAIL_DECAY * w->awall + (ms > cpu_ms ? ms : cpu_ms);
      ms = cpu_ms / sw__core_got(w);
    }
  }
  w->fkind = w->fms > 0.0 && w->fkind != axis ? SW__KIND_MIXED : axis;
  w->fcost += cost;
  w->fms += ms;
  if (ce->nkind[axis] > 0) {   /* an axis not yet factored has no general units */
    w->fgen += cost / sw__kind_factor(ce, axis);
    w->fgen_ms += ms;
  }
  w->fn++;
  sw_fixed_add(&w->fix, cost, ms, axis);   /* fitted at the fold, in general units */
  sw__cengine_trace("strip t=%.3f frame=%u w=%d cost=%.0f wall=%.3f cpu=%.3f quota=%.3f got=%.3f "
                    "ms=%.3f rescale=%.3f\n",
                    sw_now_ms(), ce->fr->frame_id, id, cost, wall, cpu_ms, cpu_share,
                    sw__core_got(w), ms, rescale);
}

void
sw__cengine_measure(sw_cengine *ce, int id, double cost, double ms, double cpu_ms,
                    double cpu_share)
{
  /* A frame planned before its axis's fit landed counts in the fit's
   * units, as the kind factor it is folded with. */
  sw__measure(ce, id, ce->fr->f.axis, sw__cengine_cost_now(ce, cost), ms, cpu_ms, cpu_share);
}

static int
sw__cmp_double(const void *a, const void *b)
{
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* The median of the last samples v[0..n) (n >= 1), left in order. */
static double
sw__median_of(const double *v, int n)
{
  double sorted[SW_CENGINE_KINDS];
  memcpy(sorted, v, (size_t)n * sizeof *sorted);
  qsort(sorted, (size_t)n, sizeof *sorted, sw__cmp_double);
  return n % 2 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
}

/* Appends x to the last SW_CENGINE_KINDS values v[0..*n). */
static void
sw__push(double *v, int *n, double x)
{
  if (*n == SW_CENGINE_KINDS) {
    memmove(v, v + 1, (SW_CENGINE_KINDS - 1) * sizeof *v);
    (*n)--;
  }
  v[(*n)++] = x;
}

void
sw__cengine_speeds_for(sw_cengine *ce, int axis)
{
  double k = sw__kind_factor(ce, axis);
  for (int i = 0; i < ce->nworkers; i++) {
    sw__cworker *w = &ce->w[i];
    if (w->alive && w->general > 0)
      w->speed = w->general * k;
  }
}

/* The frame measured so far becomes one sample of the kind of work (the
 * frame's axis): the workers' costs over their ms times their general
 * speeds before it (measured ones, not calibration seeds), so a worker
 * with little work, whose few ms swing most under a quota, weighs little;
 * then one sample of each worker that rendered in it, its cost divided by
 * the kind's factor, so that the general speed does not swing as frames
 * change axis.  The factor, common to all, never moves the shares. */
void
sw__cengine_fold_rates(sw_cengine *ce)
{
  const int axis = ce->fr->f.axis;
  /* Each worker's strip line with the kind factors as they are now: the
   * strips of every axis on one line of general units (sw_fixed_fit). */
  double unit[SW_FIXED_KINDS];
  for (int a = 0; a < SW_FIXED_KINDS; a++)
    unit[a] = sw__kind_factor(ce, a);
  for (int i = 0; i < ce->nworkers; i++)
    if (ce->w[i].fn > 0)
      sw_fixed_fit(&ce->w[i].fix, unit);
  /* The factor from the workers whose strips since the last fold were all
   * of this axis (the others' costs are in two axes' units). */
  double cost = 0.0, expect = 0.0;
  for (int i = 0; i < ce->nworkers; i++) {
    const sw__cworker *w = &ce->w[i];
    if (w->fms > 0.0 && w->fkind == axis && w->est.n > 0 && w->general > 0) {
      cost += w->fcost;
      expect += w->fms * w->general;
    }
  }
  if (expect > 0)
    sw__push(ce->kind[axis], &ce->nkind[axis], cost / expect);
  const double k = sw__kind_factor(ce, axis);
  for (int i = 0; i < ce->nworkers; i++) {
    sw__cworker *w = &ce->w[i];
    sw_cengine_speed_rec *rec = &ce->fr->rec[i];
    /* Its sample in general units: this axis's strips over the factor as
     * it is now (as before issue 11's mixed frames), else each strip's
     * over its own axis's when it came. */
    const int mine = w->fkind == axis;
    const double gc = mine ? w->fcost / k : w->fgen, gm = mine ? w->fms : w->fgen_ms;
    rec->cost = gc;
    rec->ms = gm;
    rec->general = w->general;
    rec->quota = w->share;
    if (!(gm > 0.0) || !(gc > 0.0)) {
      w->fcost = w->fms = w->fgen = w->fgen_ms = 0.0;
      w->fn = 0;
      continue;
    }
    int reset = sw_speed_add_strips(&w->est, gc, gm, w->fkind, w->fn);
    sw__cengine_trace("fold t=%.3f frame=%u w=%d cost=%.0f ms=%.3f rate=%.2f k=%.4f general=%.2f "
                      "reset=%d window=%.1f n=%d\n",
                      sw_now_ms(), ce->fr->frame_id, i, w->fcost, w->fms, w->fcost / w->fms, k,
                      sw_speed_get(&w->est), reset, sw_speed_window_ms(&w->est), w->est.n);
    sw__cengine_trace("fixed t=%.3f frame=%u w=%d A=%.2f strips=%d strip_cost=%.2f\n",
                      sw_now_ms(), ce->fr->frame_id, i, sw_fixed_get(&w->fix), w->fn,
                      sw_speed_strip_cost(&w->est));
    w->fcost = w->fms = w->fgen = w->fgen_ms = 0.0;
    w->fn = 0;
    w->general = rec->general = sw_speed_get(&w->est);
  }
  sw__cengine_speeds_for(ce, axis);
}

void
sw__cengine_note_plan(sw_cengine *ce)
{
  sw__cframe *F = ce->fr;
  memset(F->rec, 0, sizeof F->rec);
  F->planned = 0.0;
  for (int i = 0; i < ce->nworkers; i++)
    F->rec[i].speed = ce->w[i].alive ? ce->w[i].speed : 0.0;
  for (int i = 0; i < F->nstrips; i++) {
    double c = sw_cengine_strip_cost(ce, i);
    if (F->strips[i].owner >= 0)
      F->rec[F->strips[i].owner].planned += c;
    F->planned += c;
  }
  for (int i = 0; i < ce->nworkers; i++)
    sw__cengine_trace("plan t=%.3f frame=%u w=%d speed=%.2f held=%.2f share=%.4f held_n=%llu\n",
                      sw_now_ms(), F->frame_id, i, F->rec[i].speed, ce->w[i].held,
                      F->planned > 0 ? F->rec[i].planned / F->planned : 0.0,
                      (unsigned long long)ce->shares_held);
}

int
sw_cengine_speed_record(const sw_cengine *ce, int id, sw_cengine_speed_rec *out)
{
  memset(out, 0, sizeof *out);
  if (id < 0 || id >= ce->nworkers || ce->fr == NULL)
    return SW_EINVAL;
  *out = ce->fr->rec[id];
  return 0;
}

double
sw_cengine_planned(const sw_cengine *ce)
{
  return ce->fr != NULL ? ce->fr->planned : 0.0;
}

/* The strips of the frame that ends that have not come back: remembered
 * (sw_cengine_late_strip), the older ones forgotten. */
int
sw__cengine_keep_late(sw_cengine *ce)
{
  ce->nlate = 0;
  for (int i = 0; i < ce->fr->nstrips; i++) {
    const sw__strip *s = &ce->fr->strips[i];
    if (!s->sent || s->arrived || s->owner < 0 || s->mode != SW_FRAME_SHEARED)
      continue;
    if (ce->nlate == ce->late_cap) {
      size_t cap = (size_t)ce->late_cap;
      if (sw_grow((void **)&ce->late, &cap, cap ? 2 * cap : 16, sizeof *ce->late))
        return SW_ENOMEM;
      ce->late_cap = (int)cap;
    }
    double c = sw__cengine_cost_now(ce, sw_planes_cost(&ce->fr->pf, s->v0, s->v1));
    ce->late[ce->nlate++] = (sw__late){ ce->fr->frame_id, s->owner, s->v0, s->v1, ce->fr->f.axis,
                                        c };
  }
  return 0;
}

int
sw_cengine_late_strip(sw_cengine *ce, int id, uint32_t frame_id, uint32_t v0, uint32_t v1,
                      double render_ms)
{
  for (int i = 0; i < ce->nlate; i++) {
    sw__late *l = &ce->late[i];
    if (l->owner == id && l->frame == frame_id && l->v0 == (int)v0 && l->v1 == (int)v1) {
      if (id >= 0 && id < ce->nworkers && ce->w[id].alive)
        sw__measure(ce, id, l->axis, l->cost, render_ms, 0.0, 0.0);
      *l = ce->late[--ce->nlate];
      return 1;
    }
  }
  return 0;
}

/* ---- links: rows stored or deflated ---- */

/* Before any row is deflated: what one thread did here on bonsai (shaded,
 * level 1, Z_RLE), and the ratio the rows of the shared scans deflate at
 * (1.03-1.5: cthead, engine, bonsai, shaded or not). */
#define SW__ZSPEED_GUESS 40000.0   /* raw bytes per ms per thread */
#define SW__ZRATIO_GUESS 1.3

void
sw_cengine_set_link(sw_cengine *ce, int id, double bytes_per_ms)
{
  if (id >= 0 && id < ce->nworkers)
    ce->w[id].link = bytes_per_ms > 0 ? bytes_per_ms : 0.0;
}

int
sw__cengine_store(const sw_cengine *ce, int id)
{
  double link = sw__cengine_link(&ce->w[id]);
  if (!(link > 0))
    return 1;   /* not measured yet: at these ratios only a slow link gains */
  double z = sw_rowz_speed(&ce->rowz), ratio = sw_rowz_ratio(&ce->rowz);
  if (!(z > 0)) {
    int t = ce->rowz.threads > 0 ? ce->rowz.threads : sw_cpus_allowed(NULL);
    z = SW__ZSPEED_GUESS * (t > SW_ROWZ_THREADS ? SW_ROWZ_THREADS : t);
  }
  if (!(ratio > 1))
    ratio = SW__ZRATIO_GUESS;
  /* Raw bytes n: stored n / link against deflated n / z + n / (ratio link). */
  return link > z * (1.0 - 1.0 / ratio);
}
