/* test_speed.c: a worker's sustained speed (common/cluster/sw_speed.h)
 * on synthetic timings: two workers kept busy frame after frame, one of
 * them under a CPU quota simulated as the kernel's CFS bandwidth control
 * does it (a runtime per period; a strip that does not fit in what is left
 * of it waits for the next period), the shares planned from the two
 * estimates as the weighted partition does.  No engine, no sockets. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>

#include "sw_cost.h"
#include "sw_speed.h"

/* One worker's CPU: full speed `rate` samples per ms of CPU, a quota of
 * `quota` ms of runtime per `period` ms (quota >= period: none), and its
 * clock t (ms), kept busy. */
typedef struct {
  double rate, period, quota;
  double t, left, pstart;
} cpu;

static void
cpu_init(cpu *c, double rate, double period)
{
  *c = (cpu){ rate, period, period, 0.0, period, 0.0 };
}

/* The quota as a share of a core, from now. */
static void
cpu_quota(cpu *c, double share)
{
  c->quota = share * c->period;
  if (c->left > c->quota)
    c->left = c->quota;
}

/* Runs `work` samples from its clock on; returns the wall ms they took. */
static double
cpu_run(cpu *c, double work)
{
  double t0 = c->t, left_cpu = work / c->rate;
  while (left_cpu > 1e-12) {
    if (c->t >= c->pstart + c->period) {
      c->pstart = floor(c->t / c->period) * c->period;
      c->left = c->quota;
    }
    if (c->quota >= c->period) {
      c->t += left_cpu;   /* no throttling */
      break;
    }
    if (c->left <= 1e-12) {
      c->t = c->pstart + c->period;
      continue;
    }
    double d = fmin(left_cpu, fmin(c->left, c->pstart + c->period - c->t));
    c->t += d;
    left_cpu -= d;
    c->left -= d;
  }
  return c->t - t0;
}

typedef struct {
  cpu c[2];
  sw_speed s[2];
  double work;        /* a frame's samples */
  double lo1, hi1;    /* worker 1's per-frame rate: the noise the estimate must not follow */
} pair;

static void
pair_init(pair *p, double work)
{
  for (int i = 0; i < 2; i++) {
    cpu_init(&p->c[i], 1000.0, 5.0);   /* 1000 samples/ms, a 5 ms period, as scripts/lab */
    sw_speed_init(&p->s[i], 150000.0);   /* a calibration far off, as a quota slice gives */
  }
  p->work = work;
  p->lo1 = INFINITY;
  p->hi1 = 0.0;
}

/* Worker 1's share as planned from the speeds now. */
static double
pair_share(const pair *p)
{
  double a = sw_speed_get(&p->s[0]), b = sw_speed_get(&p->s[1]);
  return b / (a + b);
}

/* One frame: planned on the speeds now, rendered, each worker's timing one
 * sample.  Returns worker 1's share of it. */
static double
pair_frame(pair *p)
{
  double share1 = pair_share(p), part[2] = { (1.0 - share1) * p->work, share1 * p->work };
  for (int i = 0; i < 2; i++) {
    double ms = cpu_run(&p->c[i], part[i]);
    sw_speed_add(&p->s[i], part[i], ms);
    if (i == 1) {
      p->lo1 = fmin(p->lo1, part[i] / ms);
      p->hi1 = fmax(p->hi1, part[i] / ms);
    }
  }
  return share1;
}

/* Frames until worker 1's share is within 10% of `want` and stays there
 * for `hold` more frames: counted from the first frame planned after the
 * change (0: that one); -1 when not within max frames. */
static int
follow(pair *p, double want, int max, int hold)
{
  int run = 0;
  for (int f = 0; f < max + hold; f++) {
    run = fabs(pair_frame(p) - want) <= 0.1 * want ? run + 1 : 0;
    if (run > hold)
      return f - hold <= max ? f - hold : -1;
  }
  return -1;
}

/* Over n frames, the farthest worker 1's share went from want, relative. */
static double
swing(pair *p, double want, int n)
{
  double worst = 0.0;
  for (int f = 0; f < n; f++)
    worst = fmax(worst, fabs(pair_frame(p) - want) / want);
  return worst;
}

/* A quota of 25% (1.25 ms a 5 ms period) on one of two workers, then back
 * to 100%, with frames of `work` samples: the shares follow each change in
 * at most max_frames frames, and once the window is full stay within 10% of
 * the speeds (0.2 and 0.5),
 * while worker 1's own per-frame rate swings (asserted, so that the noise
 * is there to be ignored). */
static void
quota_steps(double work, double min_noise, int max_frames)
{
  pair p;
  pair_init(&p, work);
  int f = follow(&p, 0.5, 20, 30);
  print_message("  %.0f samples a frame: 100/100 from a burst calibration: %d frames\n", work, f);
  assert_true(f >= 0 && f <= 5);
  cpu_quota(&p.c[1], 0.25);
  f = follow(&p, 0.2, 20, 5);
  /* The noise, once the window holds SW_SPEED_WINDOW_MS after the change
   * (right after it, the estimate stands on the few ms since). */
  for (int k = 0; k < 100; k++)
    pair_frame(&p);
  double sw = swing(&p, 0.2, 300);
  print_message("  100/25: followed in %d frames; then 300 frames within %.1f%% of 0.2; "
                "worker 1's per-frame rate %.0f..%.0f samples/ms (%.1fx); detector %d/%d\n", f,
                100 * sw, p.lo1, p.hi1, p.hi1 / p.lo1, p.s[0].changes, p.s[1].changes);
  assert_true(f >= 0 && f <= max_frames);
  assert_true(sw <= 0.1);
  assert_true(p.hi1 / p.lo1 >= min_noise);
  cpu_quota(&p.c[1], 1.0);
  f = follow(&p, 0.5, 20, 5);
  for (int k = 0; k < 100; k++)
    pair_frame(&p);
  sw = swing(&p, 0.5, 300);
  print_message("  100/100 again: followed in %d frames; then within %.1f%% of 0.5\n", f,
                100 * sw);
  assert_true(f >= 0 && f <= max_frames);
  assert_true(sw <= 0.1);
}

/* cthead-like frames: 4 ms of work, worker 1's strips (0.8 ms under the
 * quota) shorter than its 1.25 ms slice: each runs at full speed or waits
 * out the period.  Five such frames after the change hold 15-25 ms of its
 * time, 3-5 quota periods, and where those periods fall alone makes the
 * rate over them 10-20% off: the share is within 10% in 1 to 10 frames,
 * as the change falls (measured over phases here), and then stays. */
static void
test_quota_small_frames(void **state)
{
  (void)state;
  quota_steps(4000.0, 3.0, 10);
}

/* bonsai-like frames: 40 ms of work, strips spanning several periods:
 * followed in at most 5 frames. */
static void
test_quota_large_frames(void **state)
{
  (void)state;
  quota_steps(40000.0, 1.0, 5);
}

/* The window and the detector on chosen samples: the sum over the sum,
 * not a median; a single fast sample (a strip inside one quota slice)
 * moves nothing much, a slowdown over 8 ms drops the older samples, bad
 * samples are ignored, and the ring keeps the newest. */
static void
test_window_rules(void **state)
{
  (void)state;
  sw_speed s;
  sw_speed_init(&s, 0.0);
  assert_true(sw_speed_get(&s) == 0.0);
  assert_int_equal(sw_speed_add(&s, 0.0, 1.0), 0);
  assert_int_equal(sw_speed_add(&s, 1.0, NAN), 0);
  assert_int_equal(sw_speed_add(&s, -1.0, 1.0), 0);
  assert_int_equal(s.n, 0);
  for (int i = 0; i < 20; i++)
    sw_speed_add(&s, 100.0, 10.0);   /* 10 per ms, 200 ms */
  assert_true(fabs(sw_speed_get(&s) - 10.0) < 1e-9);
  /* A sum, not a median: one sample at 6 per ms over 20 ms, the window
   * 200 ms (a median of the last samples would stay at 10). */
  assert_int_equal(sw_speed_add(&s, 120.0, 20.0), 0);
  assert_true(fabs(sw_speed_get(&s) - (120.0 + 1800.0) / 200.0) < 1e-9);
  /* Over 8 ms and 2 samples at under half the window's rate, the newest
   * too: a slowdown, the older dropped; one slow sample then a normal one
   * is not. */
  assert_int_equal(sw_speed_add(&s, 30.0, 10.0), 0);
  assert_int_equal(sw_speed_add(&s, 100.0, 10.0), 0);
  assert_int_equal(sw_speed_add(&s, 30.0, 10.0), 0);
  assert_int_equal(sw_speed_add(&s, 30.0, 10.0), 1);
  assert_int_equal(s.changes, 1);
  assert_true(fabs(sw_speed_get(&s) - 3.0) < 1e-9);
  /* That level weighs as 50 ms until 50 ms are measured since, then not
   * at all, even when the ring holds less time than that. */
  sw_speed_add(&s, 0.4, 0.1);
  assert_true(fabs(sw_speed_get(&s) - (60.4 + 3.0 * (SW_SPEED_PRIOR_MS - 20.1)) /
                                       SW_SPEED_PRIOR_MS) < 1e-9);
  for (int i = 0; i < 600; i++)
    sw_speed_add(&s, 0.4, 0.1);
  assert_int_equal(s.changes, 1);
  assert_true(fabs(sw_speed_get(&s) - 4.0) < 1e-9);
  /* Two fast samples are not a speed-up; three are. */
  sw_speed_init(&s, 0.0);
  for (int i = 0; i < 40; i++)
    sw_speed_add(&s, 10.0, 10.0);   /* 1 per ms */
  assert_int_equal(sw_speed_add(&s, 10.0, 1.0), 0);
  assert_int_equal(sw_speed_add(&s, 10.0, 1.0), 0);
  assert_true(sw_speed_get(&s) < 1.2);
  assert_int_equal(sw_speed_add(&s, 10.0, 1.0), 1);
  assert_true(fabs(sw_speed_get(&s) - 10.0) < 1e-9);
  /* The ring: more samples than it holds, the newest kept. */
  sw_speed_init(&s, 5.0);
  assert_true(sw_speed_get(&s) == 5.0);
  for (int i = 0; i < 3 * SW_SPEED_SAMPLES; i++)
    sw_speed_add(&s, 30.0, 1.0);
  assert_int_equal(s.n, SW_SPEED_SAMPLES);
  assert_true(fabs(sw_speed_get(&s) - 30.0) < 1e-9);
  assert_true(fabs(sw_speed_window_ms(&s) - SW_SPEED_SAMPLES) < 1e-9);
}

/* A known change (the worker reported another quota): the window keeps
 * its samples, scaled, so the speed is the new level at once and keeps its
 * averaging; nonsense factors change nothing. */
static void
test_rescale(void **state)
{
  (void)state;
  sw_speed s;
  sw_speed_init(&s, 100.0);
  sw_speed_rescale(&s, 0.5);
  assert_true(fabs(sw_speed_get(&s) - 50.0) < 1e-9);   /* the seed too */
  for (int i = 0; i < 20; i++)
    assert_int_equal(sw_speed_add(&s, i % 2 ? 30.0 : 50.0, 1.0), 0);   /* 40 on average */
  assert_true(fabs(sw_speed_get(&s) - 40.0) < 1e-9);
  sw_speed_rescale(&s, 0.25);
  assert_true(fabs(sw_speed_get(&s) - 10.0) < 1e-9);
  /* 18: the first SW_SPEED_WARM_N samples left as cold. */
  assert_true(fabs(sw_speed_window_ms(&s) - (20.0 - SW_SPEED_WARM_N)) < 1e-9);
  /* A sample at the new level moves it by its weight alone. */
  sw_speed_add(&s, 10.0, 1.0);
  assert_true(fabs(sw_speed_get(&s) - 10.0) < 1e-9);
  const double bad[] = { 0.0, -2.0, NAN, INFINITY };
  for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
    sw_speed_rescale(&s, bad[i]);
    assert_true(fabs(sw_speed_get(&s) - 10.0) < 1e-9);
  }
  /* After a detected change the prior level scales as well. */
  sw_speed_init(&s, 0.0);
  for (int i = 0; i < 20; i++)
    sw_speed_add(&s, 40.0, 1.0);
  for (int i = 0; i < 2; i++)
    sw_speed_add(&s, 4.0, 4.0);   /* 40x slower over 8 ms: a change */
  assert_int_equal(s.changes, 1);
  double before = sw_speed_get(&s);
  sw_speed_rescale(&s, 2.0);
  assert_true(fabs(sw_speed_get(&s) - 2.0 * before) < 1e-9 * before);
}

/* Two workers planned by their speeds, frame after frame, worker 1's
 * samples at `rate1` (noise of +-noise, alternating, as strips of two
 * sizes give on the lab), worker 0 steady at 100; each strip takes its
 * share of `work`.  Returns worker 1's share planned for the frame. */
static double
known_frame(sw_speed s[2], double work, double rate1, double noise, int f)
{
  double a = sw_speed_get(&s[0]), b = sw_speed_get(&s[1]), share = b / (a + b);
  double r1 = rate1 * (f % 2 ? 1.0 + noise : 1.0 - noise);
  sw_speed_add(&s[0], (1.0 - share) * work, (1.0 - share) * work / 100.0);
  sw_speed_add(&s[1], share * work, share * work / r1);
  return share;
}

/* Frames from a known change (the worker's quota report) until worker 1's
 * share is within 10% of the one its new rate gives, for 5 frames; the
 * factor expected from the quota is off (on the lab: 1.73x expected,
 * 2.3x true going up; 0.58x expected, 0.33x true going down), known()
 * or rescale() applied as the engine does. */
static int
known_follow(int known, double before, double guess, double truth, double work)
{
  sw_speed s[2];
  sw_speed_init(&s[0], 100.0);
  sw_speed_init(&s[1], before);
  for (int f = 0; f < 200; f++)
    known_frame(s, work, before, 0.2, f);
  if (known)
    sw_speed_known(&s[1], guess / before);
  else
    sw_speed_rescale(&s[1], guess / before);
  double want = truth / (100.0 + truth);
  int run = 0;
  for (int f = 0; f < 200; f++) {
    run = fabs(known_frame(s, work, truth, 0.2, f) - want) <= 0.1 * want ? run + 1 : 0;
    if (run == 5)
      return f - 4;
  }
  return -1;
}

static void
test_known_change(void **state)
{
  (void)state;
  /* bonsai going up (frames of 20 ms of work), cthead going down (4 ms). */
  const struct { double before, guess, truth, work; } c[] = {
    { 25.0, 43.0, 57.0, 2000.0 },
    { 60.0, 35.0, 20.0, 400.0 },
    { 60.0, 35.0, 20.0, 2000.0 },
    { 25.0, 43.0, 57.0, 400.0 },
  };
  for (size_t i = 0; i < sizeof c / sizeof *c; i++) {
    int k = known_follow(1, c[i].before, c[i].guess, c[i].truth, c[i].work);
    int r = known_follow(0, c[i].before, c[i].guess, c[i].truth, c[i].work);
    print_message("  %.0f -> %.0f (expected %.0f), %.0f a frame: within 10%% after %d frames "
                  "(the window rescaled: %d)\n",
                  c[i].before, c[i].truth, c[i].guess, c[i].work, k, r);
    assert_true(k >= 0 && k <= 5);
    assert_true(r < 0 || r > 5);   /* what the old rule did: the test's reason */
  }
  /* A right guess is right at once and stays (the samples agree with it). */
  assert_int_equal(known_follow(1, 25.0, 57.0, 57.0, 400.0), 0);
  /* Nonsense factors change nothing; a speed never measured nor seeded
   * stays unknown. */
  sw_speed s;
  sw_speed_init(&s, 80.0);
  const double bad[] = { 0.0, -1.0, NAN, INFINITY };
  for (size_t i = 0; i < sizeof bad / sizeof *bad; i++)
    sw_speed_known(&s, bad[i]);
  assert_true(fabs(sw_speed_get(&s) - 80.0) < 1e-9);
  sw_speed_known(&s, 0.5);
  assert_true(fabs(sw_speed_get(&s) - 40.0) < 1e-9);
  assert_int_equal(s.changes, 0);
  sw_speed_init(&s, 0.0);
  sw_speed_known(&s, 2.0);
  assert_true(sw_speed_get(&s) == 0.0);
}

/* The detector judges within a kind of work: a rate 2.2x lower on another
 * axis (that region costs more per counted sample: the cost model's error,
 * not a slower worker) is averaged in, not a reset; the same drop on one
 * axis is a change. */
static void
test_kind_switch(void **state)
{
  (void)state;
  sw_speed s;
  sw_speed_init(&s, 0.0);
  for (int i = 0; i < 60; i++)
    sw_speed_add_kind(&s, 400.0, 4.0, 0);   /* 100 a ms on axis 0 */
  for (int i = 0; i < 10; i++)
    assert_int_equal(sw_speed_add_kind(&s, 180.0, 4.0, 2), 0);   /* 45 a ms on axis 2 */
  assert_int_equal(s.changes, 0);
  double v = sw_speed_get(&s);
  assert_true(v > 45.0 && v < 100.0);   /* the window's mean, not either level */
  /* The same 2.2x drop within axis 2 (after enough of it to judge on). */
  for (int i = 0; i < 40; i++)
    sw_speed_add_kind(&s, 180.0, 4.0, 2);
  int reset = 0;
  for (int i = 0; i < 4; i++)
    reset |= sw_speed_add_kind(&s, 80.0, 4.0, 2);
  assert_int_equal(reset, 1);
  assert_int_equal(s.changes, 1);
  /* Without kinds (all 0) the axis switch above would have been a reset:
   * the rule the kinds exist to prevent. */
  sw_speed_init(&s, 0.0);
  for (int i = 0; i < 60; i++)
    sw_speed_add(&s, 400.0, 4.0);
  for (int i = 0; i < 10; i++)
    sw_speed_add(&s, 180.0, 4.0);
  assert_int_equal(s.changes, 1);
}

/* A worker's first frames are cold (rows waited for, pages faulted in):
 * they count until as many warm ones are in, then leave the window; a
 * change detected before then has dropped them already. */
static void
test_warm_up(void **state)
{
  (void)state;
  sw_speed s;
  sw_speed_init(&s, 0.0);
  for (int i = 0; i < SW_SPEED_WARM_N; i++)
    sw_speed_add(&s, 10.0, 4.0);   /* cold: 2.5 per ms */
  assert_true(fabs(sw_speed_get(&s) - 2.5) < 1e-9);
  for (int i = 0; i < SW_SPEED_WARM_N - 1; i++)
    sw_speed_add(&s, 10.0, 1.0);
  assert_true(sw_speed_get(&s) < 10.0);   /* still counted */
  sw_speed_add(&s, 10.0, 1.0);
  assert_true(fabs(sw_speed_get(&s) - 10.0) < 1e-9);
  assert_true(fabs(sw_speed_window_ms(&s) - SW_SPEED_WARM_N) < 1e-9);
  assert_int_equal(s.changes, 0);
  /* Later samples keep the window as it was: nothing else is dropped. */
  for (int i = 0; i < 10; i++)
    sw_speed_add(&s, 5.0, 1.0);
  assert_true(fabs(sw_speed_window_ms(&s) - (SW_SPEED_WARM_N + 10)) < 1e-9);
}

/* A strip's cost (sw_cost.h): the fit finds the coefficients that made
 * the times, drops a term that would come out negative, refuses what has
 * nothing to fit, and the costs it gives are exact sums in any order. */
static void
test_cost_fit(void **state)
{
  (void)state;
  enum { N = 64 };
  double x[N * SW_COST_TERMS], ms[N];
  /* Blocks as a frame has them: dense ones, sparse ones, empty ones. */
  for (int b = 0; b < N; b++) {
    double *xb = x + b * SW_COST_TERMS;
    xb[SW_COST_SAMPLES] = (double)((b * 7919) % 50000) + (b % 5 == 0 ? 0.0 : 300.0);
    xb[SW_COST_ROWS] = (double)((b * 31) % 900);
    xb[SW_COST_RUNS] = (double)((b * 17) % 1500);
    xb[SW_COST_LINES] = b == N - 1 ? 3.0 : 8.0;
    /* 2 ns a sample, 30 ns a row, 100 ns a run, 10 us a scanline. */
    ms[b] = 2e-6 * xb[SW_COST_SAMPLES] + 3e-5 * xb[SW_COST_ROWS] + 1e-4 * xb[SW_COST_RUNS] +
            1e-2 * xb[SW_COST_LINES];
  }
  sw_cost_model m;
  sw_diag d = { "" };
  double per = 0.0;
  assert_int_equal(sw_cost_fit(&m, x, ms, N, &per, &d), 0);
  print_message("  fitted: %.3g ms a sample; a row %lld/16, a run %lld/16, a scanline %lld/16\n",
                per, (long long)m.q[SW_COST_ROWS], (long long)m.q[SW_COST_RUNS],
                (long long)m.q[SW_COST_LINES]);
  assert_true(fabs(per - 2e-6) < 1e-9);
  assert_int_equal(m.q[SW_COST_SAMPLES], SW_COST_ONE);
  assert_int_equal(m.q[SW_COST_ROWS], 15 * SW_COST_ONE);
  assert_int_equal(m.q[SW_COST_RUNS], 50 * SW_COST_ONE);
  assert_int_equal(m.q[SW_COST_LINES], 5000 * SW_COST_ONE);
  assert_false(sw_cost_model_is_samples(&m));
  /* Time that falls as rows grow: no negative cost, the row term is left
   * out and the others still fit. */
  for (int b = 0; b < N; b++)
    ms[b] = 2e-6 * x[b * SW_COST_TERMS] + 1e-2 * x[b * SW_COST_TERMS + SW_COST_LINES] -
            1e-6 * x[b * SW_COST_TERMS + SW_COST_ROWS];
  assert_int_equal(sw_cost_fit(&m, x, ms, N, NULL, &d), 0);
  for (int t = 0; t < SW_COST_TERMS; t++)
    assert_true(m.q[t] >= 0);
  assert_int_equal(m.q[SW_COST_ROWS], 0);
  /* Nothing to fit: no samples, a time that is not finite, no blocks. */
  double z[N * SW_COST_TERMS] = { 0 };
  assert_int_equal(sw_cost_fit(&m, z, ms, N, NULL, &d), SW_EINVAL);
  ms[3] = NAN;
  assert_int_equal(sw_cost_fit(&m, x, ms, N, NULL, &d), SW_EINVAL);
  assert_int_equal(sw_cost_fit(&m, x, ms, 0, NULL, &d), SW_EINVAL);
  /* Costs in sixteenths: a prefix summed forwards equals one summed in
   * halves, to the last bit. */
  m.q[SW_COST_ROWS] = 37;
  m.q[SW_COST_RUNS] = 5;
  m.q[SW_COST_LINES] = 12345;
  double terms[SW_COST_TERMS * N], cost[N];
  for (int t = 0; t < SW_COST_TERMS; t++)
    for (int b = 0; b < N; b++)
      terms[t * N + b] = x[b * SW_COST_TERMS + t];
  sw_cost_model_apply(&m, terms, N, cost);
  double fwd = 0.0, lo = 0.0, hi = 0.0;
  for (int b = 0; b < N; b++)
    fwd += cost[b];
  for (int b = N - 1; b >= N / 2; b--)
    hi += cost[b];
  for (int b = 0; b < N / 2; b++)
    lo += cost[b];
  assert_true(fwd == lo + hi);
  assert_true(cost[5] == sw_cost_model_eval(&m, x + 5 * SW_COST_TERMS));
}

/* One strip of kind 0, then the fit (as the engine does at each frame). */
static void
fixed_add(sw_fixed *f, double cost, double ms)
{
  sw_fixed_add(f, cost, ms, 0);
  sw_fixed_fit(f, NULL);
}

/* The fixed part of a strip's time (sw_fixed, issue 11): strips of spread
 * costs at 2 ms plus cost / 10 give A = 20 (cost units); exact proportional
 * times give 0; strips of one cost say nothing and leave A; a known change
 * of speed keeps it (the kept times rescaled); with +-10% noise on the
 * times it comes within 30%; strips of two kinds fit in the kinds' units. */
static void
test_fixed_fit(void **state)
{
  (void)state;
  sw_fixed f;
  sw_fixed_init(&f);
  for (int i = 0; i < SW_FIXED_MIN_N - 1; i++)
    fixed_add(&f, 50.0 + 13.0 * i, 2.0 + (50.0 + 13.0 * i) / 10.0);
  assert_true(sw_fixed_get(&f) == 0.0);   /* too few */
  for (int i = SW_FIXED_MIN_N - 1; i < 30; i++)
    fixed_add(&f, 50.0 + (i * 37 % 100), 2.0 + (50.0 + (i * 37 % 100)) / 10.0);
  assert_true(fabs(sw_fixed_get(&f) - 20.0) < 1e-6);
  for (int i = 0; i < SW_FIXED_STRIPS; i++)
    fixed_add(&f, 100.0, 12.0);   /* on the line, then one cost only */
  for (int i = 0; i < 4; i++)
    fixed_add(&f, 100.0, 30.0);   /* one cost: nothing to fit, A stands */
  assert_true(fabs(sw_fixed_get(&f) - 20.0) < 1e-6);
  sw_fixed_init(&f);
  for (int i = 0; i < 30; i++)
    fixed_add(&f, 50.0 + (i * 37 % 100), (50.0 + (i * 37 % 100)) / 10.0);
  assert_true(sw_fixed_get(&f) == 0.0);   /* proportional */
  /* A 4x slower worker (a 25% quota) after a rescale: still 20. */
  sw_fixed_init(&f);
  for (int i = 0; i < 20; i++)
    fixed_add(&f, 50.0 + (i * 37 % 100), 2.0 + (50.0 + (i * 37 % 100)) / 10.0);
  sw_fixed_rescale(&f, 0.25);
  for (int i = 0; i < 10; i++) {
    fixed_add(&f, 20.0 + (i * 7 % 30), 4.0 * (2.0 + (20.0 + (i * 7 % 30)) / 10.0));
    assert_true(fabs(sw_fixed_get(&f) - 20.0) < 1e-6);
  }
  /* Noise. */
  sw_fixed_init(&f);
  unsigned x = 12345;
  for (int i = 0; i < SW_FIXED_STRIPS; i++) {
    x = x * 1103515245u + 12345u;
    double noise = 0.9 + 0.2 * (double)((x >> 8) & 0xffff) / 65535.0;
    double c = 50.0 + (i * 37 % 100);
    fixed_add(&f, c, noise * (2.0 + c / 10.0));
  }
  print_message("  A with +-10%% noise: %.2f (truth 20)\n", sw_fixed_get(&f));
  assert_true(fabs(sw_fixed_get(&f) - 20.0) < 6.0);
  /* Bad samples are ignored. */
  double before = sw_fixed_get(&f), ms0 = f.ms[f.head];
  const int n = f.n, head = f.head;
  sw_fixed_add(&f, NAN, 1.0, 0);
  sw_fixed_add(&f, 1.0, -1.0, 0);
  sw_fixed_add(&f, 0.0, 1.0, 0);
  sw_fixed_add(&f, 1.0, 1.0, SW_FIXED_KINDS);
  sw_fixed_add(&f, 1.0, 1.0, -1);
  sw_fixed_rescale(&f, 0.0);
  assert_true(sw_fixed_get(&f) == before && f.n == n && f.head == head && f.ms[f.head] == ms0);
  /* Two kinds whose counted costs differ 4x for the same time: one line in
   * the kinds' units, A = 20 of them. */
  sw_fixed_init(&f);
  const double unit[SW_FIXED_KINDS] = { 1.0, 4.0, 1.0 };
  for (int i = 0; i < 40; i++) {
    double c = 50.0 + (i * 37 % 100);
    sw_fixed_add(&f, i % 2 ? 4.0 * c : c, 2.0 + c / 10.0, i % 2);
  }
  sw_fixed_fit(&f, unit);
  assert_true(fabs(sw_fixed_get(&f) - 20.0) < 1e-6);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_window_rules),
    cmocka_unit_test(test_quota_small_frames),
    cmocka_unit_test(test_quota_large_frames),
    cmocka_unit_test(test_rescale),
    cmocka_unit_test(test_known_change),
    cmocka_unit_test(test_kind_switch),
    cmocka_unit_test(test_warm_up),
    cmocka_unit_test(test_cost_fit),
    cmocka_unit_test(test_fixed_fit),
  };
  return cmocka_run_group_tests_name("speed (sustained, with a change detector)", tests, NULL, NULL);
}
