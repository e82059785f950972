/* test_policy.c: the cluster's deadlines, re-issue and drop rules
 * (coordinator/policy.h) on a fake clock: no sockets, no workers.  Each
 * test plays the events the cluster decodes (a FRAME queued and written, a
 * strip or heartbeat received, a tick) at chosen times and checks what
 * sw_policy_judge says. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "policy.h"

static const sw_policy_opts opts = {
  .deadline_min_ms = 1000, .deadline_factor = 10, .silence_ms = 500, .reissue_factor = 3,
  .reissue_min_ms = 50, .handshake_ms = 5000, .calibrate_ms = 10000, .tick_ms = 10,
};

/* The same without the silence rule: the deadline rules alone. */
static const sw_policy_opts deadlines_only = {
  .deadline_min_ms = 1000, .deadline_factor = 10, .silence_ms = -1, .reissue_factor = 3,
  .reissue_min_ms = 50, .handshake_ms = 5000, .calibrate_ms = 10000, .tick_ms = 10,
};

static sw_policy p;
static sw_policy_worker w;
static const sw_policy_seen joined = { SW_POLICY_JOINED, 0, 0, 0, 1 };

/* A joined worker, heard at t = 1 (0 is "never" for the clocks). */
static void
setup(const sw_policy_opts *o)
{
  sw_policy_init(&p, o);
  sw_policy_worker_init(&w, 1, o->handshake_ms);
}

static sw_policy_verb
judge_at(double now, const sw_policy_seen *seen, char *why, size_t cap)
{
  sw_policy_action act;
  sw_policy_judge(&p, &w, now, seen, &act);
  if (why != NULL)
    snprintf(why, cap, "%s", act.why);
  return act.verb;
}

static sw_policy_verb
judge(double now)
{
  return judge_at(now, &joined, NULL, 0);
}

/* Frame f begins at t0 and w gets `strips` strips expected to take
 * `expected` ms in all, queued and written at t0 (no bytes to drain). */
static void
frame_with_work(uint32_t f, double t0, int strips, double expected)
{
  sw_policy_frame_begin(&p, t0, f);
  sw_policy_worker_begin(&w);
  w.frames++;
  sw_policy_frame_queued(&w, strips, expected);
  sw_policy_write_queued(&w, t0, strips);
  sw_policy_write_done(&p, &w, t0, 1, strips, expected, 0);
}

static void
test_handshake_and_calibration(void **state)
{
  (void)state;
  char why[256];
  setup(&opts);
  sw_policy_seen hs = { SW_POLICY_HANDSHAKE, 0, 0, 0, 0 };
  assert_int_equal(judge_at(5001, &hs, why, sizeof why), SW_POLICY_NONE);
  assert_int_equal(judge_at(5002, &hs, why, sizeof why), SW_POLICY_DROP);
  assert_string_equal(why, "not authenticated within 5000 ms");
  sw_policy_arm(&w, 100, opts.calibrate_ms);
  sw_policy_seen cal = { SW_POLICY_CALIBRATING, 0, 0, 0, 0 };
  assert_int_equal(judge_at(10100, &cal, why, sizeof why), SW_POLICY_NONE);
  assert_int_equal(judge_at(10101, &cal, why, sizeof why), SW_POLICY_DROP);
  assert_string_equal(why, "no calibration result within 10000 ms");
}

static void
test_speed_and_expected(void **state)
{
  (void)state;
  setup(&opts);
  assert_true(sw_policy_deadline_speed(5, 7, 9) == 5);
  assert_true(sw_policy_deadline_speed(0, 7, 9) == 7);
  assert_true(sw_policy_deadline_speed(0, 0, 9) == 9);
  assert_true(sw_policy_deadline_speed(0, 0, 0) == 0);
  assert_true(sw_policy_expected(&p, 100, 4) == 25);
  /* Unknown cost or speed: generous (calibrate_ms / factor). */
  assert_true(sw_policy_expected(&p, -1, 4) == 1000);
  assert_true(sw_policy_expected(&p, 100, 0) == 1000);
}

/* Overdue after max(MIN, FACTOR x expected) from when the FRAME left. */
static void
test_overdue(void **state)
{
  (void)state;
  char why[256];
  setup(&deadlines_only);
  frame_with_work(1, 100, 2, 20);   /* 10 x 20 ms < MIN: 1000 ms */
  assert_int_equal(sw_policy_out(&p, &w), 2);
  w.heard = 1050;
  assert_int_equal(judge(1100), SW_POLICY_NONE);
  assert_int_equal(judge_at(1101, &joined, why, sizeof why), SW_POLICY_DROP);
  assert_string_equal(why, "2 strips overdue (expected 20.0 ms; deadline max(1000 ms, 10 x expected))");

  setup(&deadlines_only);
  frame_with_work(1, 100, 1, 500);   /* 10 x 500 ms */
  assert_int_equal(judge(5100), SW_POLICY_NONE);
  assert_int_equal(judge(5101), SW_POLICY_DROP);

  /* A strip back re-arms the clock on what is left; the last one leaves it
   * idle, so no deadline applies. */
  setup(&deadlines_only);
  frame_with_work(1, 100, 2, 400);
  sw_policy_strip_merged(&p, &w, 3000, 200);
  assert_true(w.expected_ms == 200);
  assert_true(w.deadline == 3000 + 2000);
  sw_policy_strip_merged(&p, &w, 3100, 200);
  assert_int_equal(sw_policy_out(&p, &w), 0);
  w.heard = 5500;
  assert_int_equal(judge(5600), SW_POLICY_NONE);

  /* The bytes of the write get time to be read: 10000 per ms. */
  setup(&deadlines_only);
  sw_policy_frame_begin(&p, 100, 1);
  sw_policy_frame_queued(&w, 1, 10);
  sw_policy_write_queued(&w, 100, 1);
  sw_policy_write_done(&p, &w, 100, 1, 1, 10, 20000000);
  assert_true(w.deadline == 100 + 1000 + 2000);
}

/* Rows streamed ahead of a FRAME (written as they were encoded) count with
 * the FRAME's write, as when they went in one write: their bytes in its
 * reading allowance and its link sample from the first one's queueing; a
 * write queued before them (rows ahead of need) is not theirs. */
static void
test_lead_writes(void **state)
{
  (void)state;
  setup(&deadlines_only);
  sw_policy_frame_begin(&p, 100, 1);
  sw_policy_write_queued(&w, 90, 0);   /* prefetch, not a lead */
  for (int k = 0; k < 3; k++) {
    sw_policy_write_queued(&w, 100 + k, 0);
    sw_policy_lead_queued(&w, 100 + k);
  }
  sw_policy_write_done(&p, &w, 95, 1, 0, 0, 5000000);
  for (int k = 0; k < 3; k++)
    sw_policy_write_done(&p, &w, 110 + 10 * k, 1, 0, 0, 6000000);
  assert_true(w.deadline == 0 || w.left_ms == 0);   /* no FRAME yet: no clock started */
  assert_true(w.link_rate == 0);
  sw_policy_frame_queued(&w, 1, 10);
  sw_policy_write_queued(&w, 140, 1);
  sw_policy_write_done(&p, &w, 150, 1, 1, 10, 2000000);
  /* 20 MB read at 10000 B/ms: 2000 ms, on top of the 1000 ms minimum. */
  assert_true(w.deadline == 150 + 1000 + 2000);
  assert_true(w.frame_bytes == 20000000);
  assert_true(fabs(w.link_rate - 20000000.0 / 50.0) < 1e-6);
  /* The next FRAME alone: its own bytes only. */
  sw_policy_strip_merged(&p, &w, 200, 10);
  sw_policy_worker_end(&p, &w, 1);
  sw_policy_frame_end(&p);
  sw_policy_frame_begin(&p, 4000, 2);
  sw_policy_frame_queued(&w, 1, 10);
  sw_policy_write_queued(&w, 4000, 1);
  sw_policy_write_done(&p, &w, 4010, 1, 1, 10, 2000000);
  assert_true(w.deadline == 4010 + 1000 + 200);
  assert_true(fabs(w.link_rate - 2000000.0 / 10.0) < 1e-6);
}

/* A worker heartbeats, idle or busy: silent past silence_ms, it goes. */
static void
test_silence(void **state)
{
  (void)state;
  char why[256];
  setup(&opts);
  assert_int_equal(judge(501), SW_POLICY_NONE);
  assert_int_equal(judge_at(502, &joined, why, sizeof why), SW_POLICY_DROP);
  assert_string_equal(why, "silent for 501 ms (idle; limit 500 ms)");
  sw_policy_heard(&w, 400);
  assert_int_equal(judge(900), SW_POLICY_NONE);
  /* Busy too (issue 11): it sends heartbeats while it renders, so silence
   * past silence_ms is a partition, found long before the deadline. */
  frame_with_work(1, 400, 1, 10);   /* deadline 1400 */
  sw_policy_heard(&w, 600);
  assert_int_equal(judge(1100), SW_POLICY_NONE);
  assert_int_equal(judge_at(1101, &joined, why, sizeof why), SW_POLICY_DROP);
  assert_string_equal(why, "silent for 501 ms (busy; limit 500 ms)");
  /* Bytes unread still come first (after a stall of ours, what it said
   * meanwhile waits there); with nothing unread, a stall of ours does not
   * hide its silence: a cut-off worker is dropped however often we stall. */
  sw_policy_seen s = joined;
  s.unread = 1;
  assert_int_equal(judge_at(1101, &s, NULL, 0), SW_POLICY_NONE);
  sw_policy_discount(&w, 1101, 300);
  assert_true(w.heard == 600);
  assert_int_equal(judge(1101), SW_POLICY_DROP);
  /* Receiving: our FRAME still on its way; it reads, so it heartbeats. */
  setup(&opts);
  sw_policy_frame_begin(&p, 100, 1);
  sw_policy_frame_queued(&w, 1, 10);
  sw_policy_write_queued(&w, 100, 1);
  s = joined;
  s.write_queue = 5000;
  assert_int_equal(judge_at(502, &s, why, sizeof why), SW_POLICY_DROP);
  assert_string_equal(why, "silent for 501 ms (receiving; limit 500 ms)");
  /* The rule off. */
  sw_policy_opts o = opts;
  o.silence_ms = -1;
  setup(&o);
  assert_int_equal(judge(100000), SW_POLICY_NONE);
}

/* A FRAME still on its way: the worker must read it, or say something. */
static void
test_not_reading(void **state)
{
  (void)state;
  char why[256];
  setup(&deadlines_only);
  sw_policy_frame_begin(&p, 100, 1);
  sw_policy_frame_queued(&w, 1, 10);
  sw_policy_write_queued(&w, 100, 1);   /* not written yet */
  sw_policy_seen s = joined;
  s.write_queue = 5000;
  assert_int_equal(judge_at(900, &s, NULL, 0), SW_POLICY_NONE);
  /* The queue shrank: it reads, so its clock starts again. */
  s.write_queue = 4000;
  assert_int_equal(judge_at(1050, &s, NULL, 0), SW_POLICY_NONE);
  assert_int_equal(judge_at(2050, &s, NULL, 0), SW_POLICY_NONE);
  assert_int_equal(judge_at(2051, &s, why, sizeof why), SW_POLICY_DROP);
  assert_string_equal(why, "not reading: 4000 bytes queued for it, nothing read or heard for "
                           "1001 ms");
}

/* Bytes unread in its socket: nothing is judged (they may be what it owes). */
static void
test_unread_first(void **state)
{
  (void)state;
  setup(&opts);
  frame_with_work(1, 100, 1, 10);
  sw_policy_seen s = joined;
  s.unread = 1;
  assert_int_equal(judge_at(50000, &s, NULL, 0), SW_POLICY_NONE);
  assert_int_equal(judge(50000), SW_POLICY_DROP);
}

/* A long gap between checks is the coordinator's: every clock moves by it. */
static void
test_stall_discount(void **state)
{
  (void)state;
  setup(&opts);
  frame_with_work(1, 100, 1, 10);   /* deadline 1100 */
  assert_true(sw_policy_stall(&p, 200) == 0);   /* the first check */
  assert_true(sw_policy_stall(&p, 240) == 0);   /* 40 ms: no stall */
  double stall = sw_policy_stall(&p, 2240);     /* 2000 ms without a check */
  assert_true(stall == 2000 - opts.tick_ms);
  sw_policy_discount(&w, 2240, stall);
  assert_true(w.deadline == 1100 + stall);
  assert_true(p.frame_t0 == 100 + stall);
  w.heard = 2240;
  assert_int_equal(judge(2300), SW_POLICY_NONE);
  assert_int_equal(judge(1100 + stall + 1), SW_POLICY_DROP);
  /* Only the part after a clock started is discounted. */
  sw_policy_worker v;
  sw_policy_worker_init(&v, 3000, 5000);
  sw_policy_discount(&v, 3100, 1000);
  assert_true(v.deadline == 8100 && v.heard == 3000);
}

/* A straggler's strips go to the others past FACTOR x expected and MIN ms
 * into the frame, once per frame, and only with its speed measured. */
/* Another worker q of the same frame, given `expected` ms of work at t0,
 * delivers it at `at`. */
static void
peer_done(sw_policy_worker *q, double t0, double expected, double at)
{
  sw_policy_worker_init(q, t0, 0);
  sw_policy_worker_begin(q);
  q->frames = 2;
  sw_policy_frame_queued(q, 1, expected);
  sw_policy_write_queued(q, t0, 1);
  sw_policy_write_done(&p, q, t0, 1, 1, expected, 0);
  sw_policy_strip_merged(&p, q, at, expected);
}

/* Re-issue is for the worker that stops answering or is wildly late, not
 * for the cost model's error (issue 12 item 5): late means past FACTOR x
 * its expected time x the worst actual/expected ratio of the workers done
 * this frame, so a frame (a view, the machine) that makes every worker
 * slower re-issues nothing; silent means nothing heard for silence_ms / 2. */
static void
test_straggler_reissue(void **state)
{
  (void)state;
  sw_policy_worker q;
  setup(&opts);
  w.frames = 1;   /* its second frame below */
  frame_with_work(2, 100, 1, 20);   /* due at 120 */
  w.heard = 150;
  /* No other worker done yet: its slowness may be the frame's. */
  assert_int_equal(judge(200), SW_POLICY_NONE);
  peer_done(&q, 100, 20, 115);      /* the other one: faster than expected */
  /* Both allow a tick (10 ms) for what the expected times leave out. */
  assert_int_equal(judge(189), SW_POLICY_NONE);   /* 89 ms: not past 3 x (20 + 10) x 1 */
  char why[256];
  assert_int_equal(judge_at(191, &joined, why, sizeof why), SW_POLICY_REISSUE);
  print_message("  re-issued: %s\n", why);
  assert_non_null(strstr(why, "expected to take 20.0 ms"));
  assert_true(w.reissued);
  assert_int_equal(judge(210), SW_POLICY_NONE);   /* once per frame */

  /* A heavy frame: the other took 80 ms of 20 (+ 10), so this one is
   * re-issued only past 3 x 80 / 30 x (20 + 10) ms. */
  frame_with_work(3, 300, 1, 20);
  peer_done(&q, 300, 20, 380);
  w.heard = 500;
  assert_int_equal(judge(530), SW_POLICY_NONE);
  assert_int_equal(judge(541), SW_POLICY_REISSUE);

  /* The rows that came with the FRAME are read before it renders: 1 MB
   * allows 100 ms (the drain rate), so it is due 120 ms after it left. */
  frame_with_work(4, 1000, 0, 0);
  sw_policy_frame_queued(&w, 1, 20);
  sw_policy_write_queued(&w, 1000, 1);
  sw_policy_write_done(&p, &w, 1000, 1, 1, 20, 1000000);
  peer_done(&q, 1000, 20, 1020);
  w.heard = 1300;
  assert_int_equal(judge(1385), SW_POLICY_NONE);   /* 385 ms of 3 x (120 + 10) */
  assert_int_equal(judge(1391), SW_POLICY_REISSUE);
  /* Its strip came 10 ms after its render time: it reads 100 kB a ms, so
   * the next 1 MB is due 10 ms after it left, not 100. */
  sw_policy_read_measured(&p, &w, 10.0);
  assert_true(w.read_rate > 99999.0 && w.read_rate < 100001.0);
  frame_with_work(5, 1500, 0, 0);
  sw_policy_frame_queued(&w, 1, 20);
  sw_policy_write_queued(&w, 1500, 1);
  sw_policy_write_done(&p, &w, 1500, 1, 1, 20, 1000000);
  assert_true(w.due_ms > 1529.9 && w.due_ms < 1530.1);
  sw_policy_read_measured(&p, &w, 5.0);      /* of the last two, the slower */
  assert_true(w.read_rate < 100001.0);

  /* Silent while busy (heartbeats come every 100 ms): re-issued after
   * silence_ms / 2 whatever the others did, dropped after silence_ms. */
  frame_with_work(6, 2000, 1, 20);
  w.heard = 2000;
  assert_int_equal(judge(2240), SW_POLICY_NONE);
  assert_int_equal(judge_at(2251, &joined, why, sizeof why), SW_POLICY_REISSUE);
  assert_non_null(strstr(why, "silent"));
  assert_int_equal(judge(2501), SW_POLICY_DROP);

  /* Short work: not before reissue_min_ms into the frame. */
  setup(&opts);
  w.frames = 1;
  frame_with_work(2, 100, 1, 5);
  peer_done(&q, 100, 5, 105);
  w.heard = 140;
  assert_int_equal(judge(149), SW_POLICY_NONE);
  assert_int_equal(judge(150), SW_POLICY_REISSUE);

  /* Its first frame (speed from the calibration only): never. */
  setup(&opts);
  frame_with_work(1, 100, 1, 5);
  peer_done(&q, 100, 5, 105);
  w.heard = 400;
  assert_int_equal(judge(500), SW_POLICY_NONE);

  /* Off, or without an engine slot: never. */
  sw_policy_opts o = opts;
  o.reissue_factor = -1;
  setup(&o);
  w.frames = 1;
  frame_with_work(2, 100, 1, 5);
  peer_done(&q, 100, 5, 105);
  w.heard = 400;
  assert_int_equal(judge(500), SW_POLICY_NONE);
  setup(&opts);
  w.frames = 1;
  frame_with_work(2, 100, 1, 5);
  peer_done(&q, 100, 5, 105);
  w.heard = 400;
  sw_policy_seen s = joined;
  s.in_engine = 0;
  assert_int_equal(judge_at(500, &s, NULL, 0), SW_POLICY_NONE);
}

/* Strips of a frame that completed without them are owed late: ignored
 * when they come, and new work does not move a late worker's deadline. */
static void
test_late_strips(void **state)
{
  (void)state;
  setup(&opts);
  frame_with_work(1, 100, 2, 20);
  sw_policy_strip_merged(&p, &w, 150, 10);
  sw_policy_frame_end(&p);
  sw_policy_worker_end(&p, &w, 1);
  assert_int_equal(w.late_owed, 1);
  assert_int_equal(w.late_lo, 1);
  assert_int_equal(w.pending, 0);
  double deadline = w.deadline;   /* 1150 */
  frame_with_work(2, 300, 1, 20);
  assert_true(w.deadline == deadline);   /* not later */
  assert_int_equal(sw_policy_out(&p, &w), 2);
  assert_int_equal(sw_policy_strip_late(&p, &w, 400, 2), 0);   /* this frame's */
  assert_int_equal(sw_policy_strip_late(&p, &w, 400, 1), 1);   /* frame 1's: ignored */
  assert_int_equal(w.late_owed, 0);
  assert_int_equal(sw_policy_strip_late(&p, &w, 400, 1), 0);   /* nothing more owed */
  /* Between frames, the last frame's strips are late too. */
  sw_policy_frame_end(&p);
  sw_policy_worker_end(&p, &w, 1);
  assert_int_equal(w.late_owed, 1);
  assert_int_equal(w.late_lo, 2);
  assert_int_equal(sw_policy_strip_late(&p, &w, 500, 2), 1);
  /* A worker that left the frame owes nothing. */
  frame_with_work(3, 600, 1, 20);
  sw_policy_frame_end(&p);
  sw_policy_worker_end(&p, &w, 0);
  assert_int_equal(w.late_owed, 0);
}

/* Heartbeats while its strips are out extend the deadline, for at most
 * calibrate_ms after the FRAME left: a worker that never renders goes. */
static void
test_heartbeat_cap(void **state)
{
  (void)state;
  setup(&deadlines_only);
  frame_with_work(1, 100, 1, 10);   /* left at 100, deadline 1100 */
  double t;
  for (t = 1000; t - 100 < opts.calibrate_ms; t += 900) {
    sw_policy_heard(&w, t);
    sw_policy_heartbeat(&p, &w, t);
    assert_true(w.deadline == t + 1000);
    assert_int_equal(judge(t + 999), SW_POLICY_NONE);
  }
  /* Past the cap: no more extension. */
  double deadline = w.deadline;
  sw_policy_heard(&w, t);
  sw_policy_heartbeat(&p, &w, t);
  assert_true(w.deadline == deadline);
  w.heard = deadline;
  assert_int_equal(judge(deadline + 1), SW_POLICY_DROP);
  /* An idle worker's heartbeats move nothing. */
  setup(&deadlines_only);
  double d0 = w.deadline;
  sw_policy_heartbeat(&p, &w, 300);
  assert_true(w.deadline == d0);
}

/* Overdue in a binary swap while still answering: stuck, not dropped. */
static void
test_swap_stuck(void **state)
{
  (void)state;
  setup(&opts);
  frame_with_work(1, 100, 1, 10);
  sw_policy_seen s = joined;
  s.swapping = 1;
  w.heard = 1000;
  assert_int_equal(judge_at(1200, &s, NULL, 0), SW_POLICY_STUCK);
  /* Silent as well: dropped. */
  assert_int_equal(judge_at(1600, &s, NULL, 0), SW_POLICY_DROP);
  /* Given up: nothing awaited, a fresh deadline. */
  sw_policy_swap_reset(&p, &w, 1600);
  assert_int_equal(sw_policy_out(&p, &w), 0);
  assert_true(w.deadline == 2600);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_handshake_and_calibration),
    cmocka_unit_test(test_speed_and_expected),
    cmocka_unit_test(test_overdue),
    cmocka_unit_test(test_lead_writes),
    cmocka_unit_test(test_silence),
    cmocka_unit_test(test_not_reading),
    cmocka_unit_test(test_unread_first),
    cmocka_unit_test(test_stall_discount),
    cmocka_unit_test(test_straggler_reissue),
    cmocka_unit_test(test_late_strips),
    cmocka_unit_test(test_heartbeat_cap),
    cmocka_unit_test(test_swap_stuck),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
