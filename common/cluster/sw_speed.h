/* sw_speed.h: one worker's sustained speed, from the timings of its work.
 *
 * Each frame gives one sample: the cost of the worker's strips that came
 * back since the previous frame finished and the wall ms they took it (so a
 * CPU quota's stalls count).  Under a quota with a period of a few ms, a
 * strip shorter than a period runs at full speed or waits for the next
 * period, so one frame's cost per ms swings 5-10x (issue 11): a median of
 * per-frame ratios swings with it.  The speed is instead a sum of costs over
 * a sum of ms: the newest samples back to SW_SPEED_WINDOW_MS of the worker's
 * time, long enough to span many quota periods.
 *
 * A lasting change (a quota set mid-run, another job on that machine) would
 * take a whole window to show, so a change detector drops the older samples
 * when the newest ones agree on another level: a slowdown when the newest
 * samples over at least SW_SPEED_DOWN_MS, at least 2 of them, and the
 * newest alone, run SW_SPEED_JUMP times slower than the window before them
 * (under a quota no stretch that long can run that much slower than the
 * quota's average, and one slow frame is noise), a speed-up when each of the
 * newest SW_SPEED_UP_N samples ran SW_SPEED_JUMP times faster (a single
 * strip that fits in a quota period is fast by itself, but a worker kept
 * busy under a quota stalls in one of a few strips in a row; and a worker
 * with a small share has too little time to judge a sum on).  After a
 * change the level judged on the newest samples weighs as SW_SPEED_PRIOR_MS
 * of time until that much has been measured: a window of a few ms would
 * swing with every strip.
 *
 * The detector compares like with like: each sample has a kind (the
 * engine's: the frame's principal axis), and only the newest samples of
 * the newest one's kind, and the window of that kind right before them,
 * are judged.  A worker whose region of the image costs 2x more per counted
 * sample on another axis (bonsai on the lab: the cost model's error per
 * region) is not a worker that slowed down; before this rule such an axis
 * switch reset the window at half the speed (measured on the lab, issue 11).
 *
 * A known change (sw_speed_known: the worker reported another CPU quota)
 * is a change too: the samples before it describe another machine.  They
 * leave the window, and the speed scaled by the expected factor stands as
 * the prior for SW_SPEED_KNOWN_MS, as a detected level does for
 * SW_SPEED_PRIOR_MS (shorter: the samples that replace it are the
 * worker's CPU time under a quota it reported, steadier than the wall
 * times a detected change is judged on; 12 ms is 2-5 frames on the lab).  Only
 * rescaling them (sw_speed_rescale) kept a guess in the window for a whole
 * window: on the lab the factor from the share of a core the worker got
 * before was 1.73x where 2.3x came true, and the share crept to it over
 * 20-25 frames.
 *
 * A worker's first SW_SPEED_WARM_N samples are cold: its first frames
 * wait for rows, fault in pages and fill caches (a 2x-4x slower rate
 * measured here), and a worker with a small share would carry them in its
 * window for a hundred frames.  They count until as many more samples are
 * in, then leave the window.
 *
 * The caller owns the struct (no allocation); every function is O(samples)
 * at most.  tests/test_speed.c drives it with synthetic quota timings.
 */
#ifndef SW_SPEED_H
#define SW_SPEED_H

#define SW_SPEED_SAMPLES 96         /* samples kept (a window of small frames needs many) */
#define SW_SPEED_WINDOW_MS 200.0    /* the speed's window of the worker's time */
#define SW_SPEED_DOWN_MS 8.0        /* the newest time a slowdown is judged on */
#define SW_SPEED_UP_N 3             /* the newest samples a speed-up is judged on */
#define SW_SPEED_JUMP 2.0           /* how far the newest must be off the window */
#define SW_SPEED_BEFORE_N 4         /* samples before them a change needs (and twice their ms) */
#define SW_SPEED_PRIOR_MS 50.0      /* after a change, its level stands for this much time */
#define SW_SPEED_KNOWN_MS 12.0      /* after a known change, its expected level stands this long */
#define SW_SPEED_WARM_N 2           /* first samples dropped once as many more are in */

typedef struct sw_speed {
  double cost[SW_SPEED_SAMPLES], ms[SW_SPEED_SAMPLES];   /* a ring, oldest at head */
  int kind[SW_SPEED_SAMPLES];   /* each sample's kind of work (the detector compares within one) */
  int strips[SW_SPEED_SAMPLES]; /* the strips each sample's cost was done in */
  double prior_strip;  /* the mean cost of a strip when a known change emptied the window */
  int head, n;
  double seed;      /* the speed before any sample (a calibration), 0: none */
  double prior;     /* the level judged at the last change, 0: none */
  double prior_ms;  /* the time it stands for (SW_SPEED_PRIOR_MS or SW_SPEED_KNOWN_MS) */
  double since_ms;  /* the time measured since it (the samples it kept, and later ones) */
  int changes;      /* times the detector dropped the older samples */
  int added;        /* samples added since sw_speed_init */
} sw_speed;

/* Empty, with `seed` (<= 0: none) as the speed until the first sample. */
void sw_speed_init(sw_speed *s, double seed);
/* One frame's sample: `cost` done in `ms`.  A sample with no time, no cost
 * or a value that is not finite is ignored.  Returns 1 when it made the
 * detector drop the older samples, 0 otherwise. */
int sw_speed_add(sw_speed *s, double cost, double ms);
/* The same, for work of kind `kind` (sw_speed_add's is 0): the detector
 * judges the newest samples of one kind against that kind's before them. */
int sw_speed_add_kind(sw_speed *s, double cost, double ms, int kind);
/* The same, for a sample of `strips` strips (sw_speed_add_kind's is one;
 * < 1 counts as one): sw_speed_strip_cost's count. */
int sw_speed_add_strips(sw_speed *s, double cost, double ms, int kind, int strips);
/* The mean cost of a strip over the window (the fixed part's weight in
 * its rate, sw_fixed below); after a known change and before any sample,
 * the window's before it; 0 when none. */
double sw_speed_strip_cost(const sw_speed *s);
/* A known change of speed by `factor` (> 0, finite; else nothing): the
 * worker reported another CPU quota (issue 11).  The kept samples, the
 * seed and the last change's level are scaled as if measured at the new
 * speed, so the window keeps its length and its noise averaging, and the
 * speed follows on the first sample after the change, not after the
 * detector has seen enough time at the new level. */
void sw_speed_rescale(sw_speed *s, double factor);
/* A known change of speed by `factor` (> 0, finite; else nothing) that
 * the samples cannot have measured yet: the window is emptied and the
 * speed times factor stands as the prior level for SW_SPEED_KNOWN_MS of
 * new samples.  Not counted in `changes` (the detector's). */
void sw_speed_known(sw_speed *s, double factor);
/* Cost per ms: over the window, or the seed before the first sample. */
double sw_speed_get(const sw_speed *s);
/* The ms the samples in the window span (0 before the first). */
double sw_speed_window_ms(const sw_speed *s);

/* ---- The fixed part of a strip's time (issue 11) ----
 *
 * A strip's time is a part per strip (the previous strip's encoding, the
 * messages, the pool's start: 67-86% of a small cthead strip's time on the
 * lab, r^2 0.17-0.36) plus its cost over the speed.  Split by speed alone,
 * a slow worker's rate falls with its share and the shares walk to a fixed
 * point for 20-30 frames after a change.  This fits, per worker, the line
 * ms = alpha + beta * cost over its last SW_FIXED_STRIPS strips (least
 * squares; costs in units of the worker's general speed: sw_fixed_fit) and keeps
 * A = alpha / beta, the fixed part in cost: under a quota both alpha and
 * beta scale by one factor, so A holds across a quota change, and the
 * fixed time at speed s is A / s.  A fit is taken only on a spread of
 * costs (their spread at least SW_FIXED_SPREAD of their mean: a worker
 * given the same strip frame after frame says nothing of the line), a
 * positive slope known within SW_FIXED_SE of itself (its standard error
 * from the residuals: on the loaded lab a line of r^2 near 0 moved A by
 * 10x from frame to frame and the shares with it), and an intercept of at
 * least SW_FIXED_MIN of the mean time (below it the fit is 0: exact
 * proportional timings give 0, not rounding); A is at most SW_FIXED_MAX
 * times the mean cost; otherwise the last A stands.  After the first fit
 * each moves A by SW_FIXED_GAIN of the way (fits of overlapping windows,
 * each noisy). */
#define SW_FIXED_STRIPS 96
#define SW_FIXED_MIN_N 8
#define SW_FIXED_SPREAD 0.1
#define SW_FIXED_MIN 0.05
#define SW_FIXED_MAX 4.0
#define SW_FIXED_SE 0.25    /* the slope's standard error, of the slope, at most */
#define SW_FIXED_GAIN 0.1   /* how far each fit moves A after the first */

#define SW_FIXED_KINDS 3

typedef struct sw_fixed {
  double cost[SW_FIXED_STRIPS], ms[SW_FIXED_STRIPS];   /* a ring, oldest at head */
  int kind[SW_FIXED_STRIPS];
  int head, n;
  double A;   /* the fixed part in cost units, 0: none */
  int fitted; /* a fit has set A */
} sw_fixed;

void sw_fixed_init(sw_fixed *f);
/* One strip of kind `kind` (0 .. SW_FIXED_KINDS - 1): `cost` done in `ms`.
 * Ignored unless both are > 0 and finite and the kind is in range. */
void sw_fixed_add(sw_fixed *f, double cost, double ms, int kind);
/* Fits the kept strips, each strip's cost divided by unit[its kind] (the
 * engine's kind factors as they are now, so that strips of every kind are
 * on one line even when they were taken before a factor settled); A is in
 * those units.  A unit that is not > 0 counts as 1. */
void sw_fixed_fit(sw_fixed *f, const double *unit);
/* The worker's speed changed by `factor` (a reported quota): the kept times
 * are scaled as if measured at the new speed (A, a ratio, stays). */
void sw_fixed_rescale(sw_fixed *f, double factor);
/* The fixed part in cost units (0 while none is known). */
double sw_fixed_get(const sw_fixed *f);

#endif
