/* speed.c: a worker's sustained speed over a window of its recent work,
 * with a change detector (sw_speed.h). */
#include "sw_speed.h"

#include <math.h>
#include <string.h>

void
sw_speed_init(sw_speed *s, double seed)
{
  memset(s, 0, sizeof *s);
  s->seed = seed > 0 && isfinite(seed) ? seed : 0.0;
}

/* Sample k counted from the newest (0). */
static int
sw__at(const sw_speed *s, int k)
{
  return (s->head + s->n - 1 - k) % SW_SPEED_SAMPLES;
}

/* Sums samples from the k-th newest towards the oldest until they span
 * min_ms and number min_n, or run out, or (kind >= 0) one of another kind
 * comes; returns the index past the last one summed. */
static int
sw__sum_of(const sw_speed *s, int k, double min_ms, int min_n, int kind, double *cost,
           double *ms)
{
  *cost = *ms = 0.0;
  int first = k;
  while (k < s->n && (*ms < min_ms || k - first < min_n)) {
    int i = sw__at(s, k);
    if (kind >= 0 && s->kind[i] != kind)
      break;
    k++;
    *cost += s->cost[i];
    *ms += s->ms[i];
  }
  return k;
}

static int
sw__sum(const sw_speed *s, int k, double min_ms, int min_n, double *cost, double *ms)
{
  return sw__sum_of(s, k, min_ms, min_n, -1, cost, ms);
}

/* The newest sample's kind. */
static int
sw__kind(const sw_speed *s)
{
  return s->kind[sw__at(s, 0)];
}

/* The rate of the window before the k newest samples (which span
 * recent_ms); 0 when it holds too little to call them a change: fewer
 * than SW_SPEED_BEFORE_N samples, or less than twice their time. */
static double
sw__before(const sw_speed *s, int k, double recent_ms)
{
  double oc, om;
  int end = sw__sum_of(s, k, SW_SPEED_WINDOW_MS, 1, sw__kind(s), &oc, &om);
  return end - k >= SW_SPEED_BEFORE_N && om >= 2 * recent_ms && oc > 0 ? oc / om : 0.0;
}

/* A slowdown: the newest samples over SW_SPEED_DOWN_MS, at least 2 of
 * them, ran SW_SPEED_JUMP times slower than the window before them, and so
 * did the newest alone (one slow frame followed by a normal one is noise).
 * Returns how many newest samples that was, 0 for none. */
static int
sw__slower(const sw_speed *s)
{
  double rc, rm;
  int k = sw__sum_of(s, 0, SW_SPEED_DOWN_MS, 2, sw__kind(s), &rc, &rm);
  if (rm < SW_SPEED_DOWN_MS || k < 2 || k >= s->n)
    return 0;
  double before = sw__before(s, k, rm);
  int i = sw__at(s, 0);
  return before > 0 && rc / rm * SW_SPEED_JUMP < before &&
                 s->cost[i] / s->ms[i] * SW_SPEED_JUMP < before
             ? k
             : 0;
}

/* A speed-up: each of the newest SW_SPEED_UP_N samples ran SW_SPEED_JUMP
 * times faster than the window before them (a worker with a small share
 * has little time to judge on; a single strip that fits in a quota
 * period is fast by itself, and a worker busy under a quota stalls in one
 * of a few strips in a row). */
static int
sw__faster(const sw_speed *s)
{
  const int k = SW_SPEED_UP_N;
  if (s->n <= k)
    return 0;
  double ms = 0.0;
  for (int j = 0; j < k; j++) {
    if (s->kind[sw__at(s, j)] != sw__kind(s))
      return 0;
    ms += s->ms[sw__at(s, j)];
  }
  double before = sw__before(s, k, ms);
  if (!(before > 0))
    return 0;
  for (int j = 0; j < k; j++) {
    int i = sw__at(s, j);
    if (!(s->cost[i] > SW_SPEED_JUMP * before * s->ms[i]))
      return 0;
  }
  return k;
}

int
sw_speed_add(sw_speed *s, double cost, double ms)
{
  return sw_speed_add_kind(s, cost, ms, 0);
}

int
sw_speed_add_kind(sw_speed *s, double cost, double ms, int kind)
{
  return sw_speed_add_strips(s, cost, ms, kind, 1);
}

int
sw_speed_add_strips(sw_speed *s, double cost, double ms, int kind, int strips)
{
  if (!(cost > 0) || !(ms > 0) || !isfinite(cost) || !isfinite(ms))
    return 0;
  if (s->n == SW_SPEED_SAMPLES) {
    s->head = (s->head + 1) % SW_SPEED_SAMPLES;
    s->n--;
  }
  int i = (s->head + s->n) % SW_SPEED_SAMPLES;
  s->cost[i] = cost;
  s->ms[i] = ms;
  s->kind[i] = kind < 0 ? 0 : kind;
  s->strips[i] = strips < 1 ? 1 : strips;
  s->n++;
  s->since_ms += ms;
  /* The cold samples leave once as many warm ones are in (unless a change
   * has already dropped them). */
  if (++s->added == 2 * SW_SPEED_WARM_N && s->changes == 0 && s->n == s->added) {
    s->head = (s->head + SW_SPEED_WARM_N) % SW_SPEED_SAMPLES;
    s->n -= SW_SPEED_WARM_N;
  }
  int keep = sw__slower(s);
  if (keep == 0)
    keep = sw__faster(s);
  if (keep > 0) {
    /* A new level: the samples before it describe another machine.  The
     * level judged on the newest stands for SW_SPEED_PRIOR_MS until that
     * much time has been measured at it, so that one strip that fits in a
     * quota slice does not swing a window of a few ms. */
    s->head = (s->head + s->n - keep) % SW_SPEED_SAMPLES;
    s->n = keep;
    s->changes++;
    double kc;
    sw__sum(s, 0, SW_SPEED_WINDOW_MS, 1, &kc, &s->since_ms);
    s->prior = kc / s->since_ms;
    s->prior_ms = SW_SPEED_PRIOR_MS;
    return 1;
  }
  return 0;
}

void
sw_speed_rescale(sw_speed *s, double factor)
{
  if (!(factor > 0) || !isfinite(factor))
    return;
  for (int k = 0; k < s->n; k++)
    s->cost[sw__at(s, k)] *= factor;
  s->seed *= factor;
  s->prior *= factor;
}

void
sw_speed_known(sw_speed *s, double factor)
{
  if (!(factor > 0) || !isfinite(factor))
    return;
  double level = sw_speed_get(s) * factor;
  double u = sw_speed_strip_cost(s);
  s->seed *= factor;
  s->prior_strip = u;
  if (!(level > 0) || !isfinite(level))
    return;   /* nothing measured nor seeded: nothing to scale */
  s->head = (s->head + s->n) % SW_SPEED_SAMPLES;
  s->n = 0;
  s->prior = level;
  s->prior_ms = SW_SPEED_KNOWN_MS;
  s->since_ms = 0.0;
}

double
sw_speed_get(const sw_speed *s)
{
  if (s->n == 0)
    return s->prior > 0 ? s->prior : s->seed;   /* a known change's level, before any sample */
  double cost, ms;
  sw__sum(s, 0, SW_SPEED_WINDOW_MS, 1, &cost, &ms);
  /* The level of the last change, for the time not yet measured since. */
  double w = s->prior_ms - s->since_ms;
  if (s->prior > 0 && w > 0) {
    cost += s->prior * w;
    ms += w;
  }
  return ms > 0 ? cost / ms : s->seed;
}

double
sw_speed_strip_cost(const sw_speed *s)
{
  if (s->n == 0)
    return s->prior_strip;
  double cost = 0.0, ms = 0.0, n = 0.0;
  int k = 0;
  while (k < s->n && ms < SW_SPEED_WINDOW_MS) {   /* the window sw_speed_get sums */
    int i = sw__at(s, k++);
    cost += s->cost[i];
    ms += s->ms[i];
    n += s->strips[i];
  }
  /* The prior's time as sw_speed_get weighs it, in strips of the mean cost
   * it had: the same mix as the rate, or the two disagree for a few frames
   * after a change. */
  double w = s->prior_ms - s->since_ms;
  if (s->prior > 0 && w > 0 && s->prior_strip > 0) {
    cost += s->prior * w;
    n += s->prior * w / s->prior_strip;
  }
  return n > 0 ? cost / n : 0.0;
}

double
sw_speed_window_ms(const sw_speed *s)
{
  double cost, ms;
  sw__sum(s, 0, SW_SPEED_WINDOW_MS, 1, &cost, &ms);
  return ms;
}

void
sw_fixed_init(sw_fixed *f)
{
  memset(f, 0, sizeof *f);
}

/* The line's fit over the kept strips (costs over unit[kind]): A when the
 * rules of sw_speed.h take it, else the last one. */
static double
sw__fixed_fit(const sw_fixed *f, const double *unit)
{
  if (f->n < SW_FIXED_MIN_N)
    return f->A;
  double u[SW_FIXED_STRIPS], mc = 0.0, mm = 0.0;
  for (int k = 0; k < f->n; k++) {
    int i = (f->head + k) % SW_FIXED_STRIPS;
    double d = unit != NULL && unit[f->kind[i]] > 0 ? unit[f->kind[i]] : 1.0;
    u[k] = f->cost[i] / d;
    mc += u[k];
    mm += f->ms[i];
  }
  mc /= f->n;
  mm /= f->n;
  double scc = 0.0, scm = 0.0;
  for (int k = 0; k < f->n; k++) {
    int i = (f->head + k) % SW_FIXED_STRIPS;
    scc += (u[k] - mc) * (u[k] - mc);
    scm += (u[k] - mc) * (f->ms[i] - mm);
  }
  if (!(scc > SW_FIXED_SPREAD * SW_FIXED_SPREAD * mc * mc * f->n) || !(scm > 0.0))
    return f->A;
  const double beta = scm / scc, alpha = mm - beta * mc;
  /* The slope's standard error from the residuals: a line the times do
   * not hold (on a loaded machine r^2 can be near 0) says nothing. */
  double sse = 0.0;
  for (int k = 0; k < f->n; k++) {
    double e = f->ms[(f->head + k) % SW_FIXED_STRIPS] - alpha - beta * u[k];
    sse += e * e;
  }
  if (!(sqrt(sse / (f->n - 2) / scc) <= SW_FIXED_SE * beta))
    return f->A;
  double A = alpha >= SW_FIXED_MIN * mm ? alpha / beta : 0.0;   /* else proportional */
  if (!isfinite(A))
    return f->A;
  A = A < SW_FIXED_MAX * mc ? A : SW_FIXED_MAX * mc;
  /* Fits of overlapping windows, each noisy: followed, not jumped to. */
  return f->fitted ? f->A + SW_FIXED_GAIN * (A - f->A) : A;
}

void
sw_fixed_add(sw_fixed *f, double cost, double ms, int kind)
{
  if (!(cost > 0) || !(ms > 0) || !isfinite(cost) || !isfinite(ms) || kind < 0 ||
      kind >= SW_FIXED_KINDS)
    return;
  if (f->n == SW_FIXED_STRIPS) {
    f->head = (f->head + 1) % SW_FIXED_STRIPS;
    f->n--;
  }
  int i = (f->head + f->n) % SW_FIXED_STRIPS;
  f->cost[i] = cost;
  f->ms[i] = ms;
  f->kind[i] = kind;
  f->n++;
}

void
sw_fixed_fit(sw_fixed *f, const double *unit)
{
  double A = sw__fixed_fit(f, unit);
  f->fitted |= A != f->A;
  f->A = A;
}

void
sw_fixed_rescale(sw_fixed *f, double factor)
{
  if (!(factor > 0) || !isfinite(factor))
    return;
  for (int k = 0; k < f->n; k++)
    f->ms[(f->head + k) % SW_FIXED_STRIPS] /= factor;
}

double
sw_fixed_get(const sw_fixed *f)
{
  return f->A;
}
