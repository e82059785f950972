/* policy.c: the cluster's deadlines, re-issue and drop rules (policy.h).
 *
 * No I/O here: every time is the caller's, so that tests/test_policy.c can
 * run each rule on a fake clock.
 */
#include "policy.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* A gap between two checks longer than this is the coordinator's own time
 * (blocked encoding or merging, a sleep, SIGSTOP): not counted against the
 * workers (sw_policy_discount). */
#define SW__STALL_MS 50.0
/* A completed write may still sit unread in the worker's socket buffer (on
 * loopback, Linux lets it grow to tens of MB: a whole axis of rows), and
 * reading and inflating it is not rendering: its strips' deadline allows
 * this many bytes per ms for it (measured here: 30 MB took about 1 s). */
#define SW__DRAIN_BYTES_PER_MS 10000.0
/* A write this large measures the link (sw_policy_worker.link_rate). */
#define SW__LINK_SAMPLE_MIN ((size_t)1 << 20)
/* The silence that makes an overdue worker of a binary swap the one to
 * drop when the silence rule itself is off. */
#define SW__QUIET_MS 500.0

void
sw_policy_init(sw_policy *p, const sw_policy_opts *o)
{
  memset(p, 0, sizeof *p);
  p->o = *o;
}

void
sw_policy_worker_init(sw_policy_worker *w, double now, double ms)
{
  memset(w, 0, sizeof *w);
  w->armed = w->heard = w->progress = now;
  w->deadline = now + ms;
}

void
sw_policy_arm(sw_policy_worker *w, double now, double ms)
{
  w->armed = now;
  w->deadline = now + ms;
}

double
sw_policy_deadline_speed(double engine, double first, double others)
{
  if (engine > 0)
    return engine;
  if (first > 0)
    return first;
  return others > 0 ? others : 0.0;
}

double
sw_policy_expected(const sw_policy *p, double cost, double speed)
{
  if (cost < 0 || !(speed > 0))
    return p->o.calibrate_ms / p->o.deadline_factor;
  return cost / speed;
}

int
sw_policy_out(const sw_policy *p, const sw_policy_worker *w)
{
  int owed = (p->in_frame ? w->pending : 0) + w->late_owed;
  return owed > w->unsent ? owed - w->unsent : 0;
}

/* From now, w's strips are overdue after max(MIN, FACTOR x expected). */
static void
sw__arm_deadline(const sw_policy *p, sw_policy_worker *w, double now)
{
  double wait = p->o.deadline_factor * w->expected_ms;
  if (!(wait >= p->o.deadline_min_ms))
    wait = p->o.deadline_min_ms;
  sw_policy_arm(w, now, wait);
}

/* New work for a worker that still owes strips of earlier frames does not
 * move its deadline later: a hung worker given a FRAME every frame must
 * still be dropped. */
static void
sw__arm_deadline_for_work(const sw_policy *p, sw_policy_worker *w, double now)
{
  double before = w->deadline, armed = w->armed;
  sw__arm_deadline(p, w, now);
  if (w->late_owed > 0 && before > 0 && before < w->deadline) {
    w->deadline = before;
    w->armed = armed;
  }
}

void
sw_policy_frame_queued(sw_policy_worker *w, int strips, double expected)
{
  w->pending += strips;
  w->expected_ms += expected;
}

void
sw_policy_write_queued(sw_policy_worker *w, double now, int strips)
{
  w->nqueued++;
  if (strips > 0 && w->unsent == 0)
    w->progress = w->queued_at = now;   /* the receiving rule's clock starts with the FRAME */
  w->unsent += strips;
}

/* A write holding FRAMEs has been written to the socket: their clock starts
 * now, not when they were queued (the coordinator may have spent a second
 * encoding the other workers' rows since, and the bytes their time on the
 * link). */
static void
sw__frame_left(const sw_policy *p, sw_policy_worker *w, double now, int strips, double expected,
               size_t bytes)
{
  /* The deadline allows the slow rate; the straggler rule's due time the
   * rate measured on this worker's earlier frames, when there is one. */
  double drain_ms = (double)bytes / SW__DRAIN_BYTES_PER_MS;
  double rate = w->read_rate > 0 ? w->read_rate : p->read_rate;
  double read_ms = rate > 0 ? (double)bytes / rate : drain_ms;
  w->frame_bytes += bytes;
  w->left_ms = now;
  if (sw_policy_out(p, w) <= strips || !(w->start_ms > 0))
    w->start_ms = w->due_ms = now;   /* it was idle: its work starts now */
  /* It renders its FRAMEs one after the other. */
  w->due_ms = fmax(w->due_ms, now) + expected + read_ms;
  sw__arm_deadline_for_work(p, w, now);
  if (w->late_owed == 0)
    w->deadline += drain_ms;
}

void
sw_policy_lead_queued(sw_policy_worker *w, double now)
{
  if (w->lead_first == 0) {
    w->lead_first = w->nqueued;
    w->lead_at = now;
  }
}

void
sw_policy_write_done(sw_policy *p, sw_policy_worker *w, double now, int ok, int strips,
                     double expected, size_t bytes)
{
  const uint64_t seq = ++w->ndone;
  w->unsent -= strips;
  if (w->unsent < 0)
    w->unsent = 0;
  if (!ok)
    return;
  w->progress = now;
  const int lead = w->lead_first > 0 && seq >= w->lead_first;
  if (strips == 0) {
    if (lead)
      w->lead_bytes += bytes;   /* counted when its FRAME's write completes */
    return;
  }
  /* The FRAME's write and the rows streamed ahead of it: one transfer,
   * from the first one's queueing. */
  double t0 = w->queued_at;
  if (lead) {
    bytes += w->lead_bytes;
    if (w->lead_at > 0 && (!(t0 > 0) || w->lead_at < t0))
      t0 = w->lead_at;
    w->lead_first = 0;
    w->lead_at = 0;
    w->lead_bytes = 0;
  }
  if (bytes >= SW__LINK_SAMPLE_MIN && t0 > 0 && now > t0)
    w->link_rate = (double)bytes / (now - t0);
  sw__frame_left(p, w, now, strips, expected, bytes);
}

/* Below this many bytes a frame's reading is lost in its other overheads. */
#define SW__READ_SAMPLE_MIN ((size_t)256 << 10)

void
sw_policy_read_measured(sw_policy *p, sw_policy_worker *w, double overhead_ms)
{
  if (w->frame_bytes < SW__READ_SAMPLE_MIN || !(overhead_ms > 0))
    return;
  double r = (double)w->frame_bytes / overhead_ms;
  if (w->nread == 3) {
    memmove(w->reads, w->reads + 1, 2 * sizeof *w->reads);
    w->nread--;
  }
  w->reads[w->nread++] = r;
  /* The median of the last three (of two, the slower). */
  double a = w->reads[0], b = w->nread > 1 ? w->reads[1] : a, c = w->nread > 2 ? w->reads[2] : b;
  w->read_rate = w->nread == 2 ? fmin(a, b) : fmax(fmin(a, b), fmin(fmax(a, b), c));
  p->read_rate = w->read_rate;
}

void
sw_policy_heard(sw_policy_worker *w, double now)
{
  w->heard = now;
}

void
sw_policy_heartbeat(const sw_policy *p, sw_policy_worker *w, double now)
{
  /* A worker renders without running its loop, so a heartbeat while its
   * strips are out says it is still reading what we sent (tens of MB of
   * rows can sit in its socket buffer when our write completes). */
  if (sw_policy_out(p, w) > 0 && w->left_ms > 0 && now - w->left_ms < p->o.calibrate_ms)
    sw__arm_deadline_for_work(p, w, now);
}

int
sw_policy_strip_late(const sw_policy *p, sw_policy_worker *w, double now, uint32_t frame)
{
  /* A strip of an earlier frame that completed without it (its strips
   * were re-issued): the worker is catching up. */
  if (w->late_owed > 0 && frame >= w->late_lo &&
      (p->in_frame ? frame < p->frame : frame <= p->frame)) {
    w->late_owed--;
    sw__arm_deadline(p, w, now);
    return 1;
  }
  return 0;
}

void
sw_policy_strip_merged(sw_policy *p, sw_policy_worker *w, double now, double expected)
{
  if (w->pending <= 0)
    return;
  w->pending--;
  if (w->pending == 0 && p->in_frame && w->start_ms > 0 && w->due_ms > w->start_ms) {
    /* Done: how far the model was off for it on this frame's work. */
    p->peers_done++;
    p->peer_ratio = fmax(p->peer_ratio, (now - w->start_ms) / (w->due_ms - w->start_ms + p->o.tick_ms));
  }
  w->expected_ms = w->pending ? fmax(0.0, w->expected_ms - expected) : 0.0;
  sw__arm_deadline(p, w, now);
}

void
sw_policy_frame_begin(sw_policy *p, double now, uint32_t frame)
{
  p->in_frame = 1;
  p->frame = frame;
  p->frame_t0 = now;
  p->peers_done = 0;
  p->peer_ratio = 0.0;
}

void
sw_policy_worker_begin(sw_policy_worker *w)
{
  w->pending = 0;
  w->expected_ms = 0;
  w->start_ms = 0;
  w->due_ms = 0;
  w->reissued = 0;
  w->frame_bytes = 0;
}

void
sw_policy_frame_end(sw_policy *p)
{
  p->in_frame = 0;
}

void
sw_policy_worker_end(const sw_policy *p, sw_policy_worker *w, int joined)
{
  /* Strips still out (re-issued; others delivered them) come later. */
  if (w->pending > 0 && joined) {
    if (w->late_owed == 0)
      w->late_lo = p->frame;
    w->late_owed += w->pending;
  }
  w->pending = 0;
}

void
sw_policy_worker_owe(const sw_policy *p, sw_policy_worker *w, int strips, uint32_t frame)
{
  (void)p;
  if (strips > w->pending)
    strips = w->pending;
  if (strips <= 0)
    return;
  if (w->late_owed == 0)
    w->late_lo = frame;
  w->late_owed += strips;
  w->pending -= strips;
}

void
sw_policy_swap_reset(const sw_policy *p, sw_policy_worker *w, double now)
{
  w->pending = 0;
  w->expected_ms = 0;
  sw_policy_arm(w, now, p->o.deadline_min_ms);
}

/* t moved later by the part of a stall of `stall` ms (ending now) that came
 * after `since`: time the coordinator did not run its loop is not the
 * worker's. */
static double
sw__later(double t, double since, double now, double stall)
{
  return t > 0 ? t + fmin(stall, fmax(0.0, now - since)) : t;
}

double
sw_policy_stall(sw_policy *p, double now)
{
  double stall = 0;
  if (p->last_check > 0 && now - p->last_check > SW__STALL_MS) {
    stall = now - p->last_check - p->o.tick_ms;
    if (p->in_frame)
      p->frame_t0 = sw__later(p->frame_t0, p->frame_t0, now, stall);
  }
  p->last_check = now;
  return stall;
}

void
sw_policy_discount(sw_policy_worker *w, double now, double stall)
{
  w->deadline = sw__later(w->deadline, w->armed, now, stall);
  double start = w->start_ms;
  w->start_ms = sw__later(w->start_ms, start, now, stall);
  w->due_ms = sw__later(w->due_ms, start, now, stall);
  /* Not `heard`: what a worker said while we stalled waits in its socket,
   * and nothing is judged while bytes wait unread, so after a stall a live
   * worker is heard before it is judged.  Moving `heard` would hide a cut:
   * bench's serial blocks stall the loop for about as long as the silence
   * limit, and a cut-off worker was never dropped (issue 11). */
  w->progress = sw__later(w->progress, w->progress, now, stall);
  w->left_ms = sw__later(w->left_ms, w->left_ms, now, stall);
}

static void
sw__drop(sw_policy_action *act, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static void
sw__drop(sw_policy_action *act, const char *fmt, ...)
{
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(act->why, sizeof act->why, fmt, ap);
  va_end(ap);
  act->verb = SW_POLICY_DROP;
}

/* Nothing is judged on a connection with bytes still unread in its socket:
 * they may be what it owes. */
void
sw_policy_judge(const sw_policy *p, sw_policy_worker *w, double now, const sw_policy_seen *seen,
                sw_policy_action *act)
{
  const sw_policy_opts *o = &p->o;
  act->verb = SW_POLICY_NONE;
  act->why[0] = '\0';
  if (seen->phase == SW_POLICY_HANDSHAKE) {
    if (now > w->deadline)
      sw__drop(act, "not authenticated within %.0f ms", o->handshake_ms);
    return;
  }
  if (seen->phase == SW_POLICY_CALIBRATING) {
    if (now > w->deadline)
      sw__drop(act, "no calibration result within %.0f ms", o->calibrate_ms);
    return;
  }
  /* busy: it has FRAMEs whose strips are not back; receiving: our FRAME is
   * still on its way (the worker reads, so it is idle). */
  int out = sw_policy_out(p, w), busy = out > 0, receiving = !busy && w->unsent > 0;
  double quiet = o->silence_ms > 0 ? o->silence_ms : SW__QUIET_MS;
  if (seen->unread)
    return;   /* read first */
  if (o->silence_ms > 0 && now - w->heard > o->silence_ms) {
    /* A worker sends heartbeats whatever it does (from a thread while it
     * renders or reads): silence means hung or cut off, mid-frame too. */
    sw__drop(act, "silent for %.0f ms (%s; limit %.0f ms)", now - w->heard,
             busy ? "busy" : receiving ? "receiving" : "idle", o->silence_ms);
    return;
  }
  if (receiving) {
    /* Not reading what we send, and saying nothing: hung or cut off. */
    size_t q = seen->write_queue;
    if (q < w->wq_seen)
      w->progress = now;
    w->wq_seen = q;
    double since = fmax(w->heard, w->progress);
    if (now - since > o->deadline_min_ms)
      sw__drop(act, "not reading: %zu bytes queued for it, nothing read or heard for %.0f ms", q,
               now - since);
  } else if (busy && now > w->deadline && seen->swapping && now - w->heard < quiet) {
    /* Overdue in a binary swap but still answering: it waits for a
     * partner.  The silent one is dropped (which gives the swap up); if
     * none is, the caller gives the swap up for this frame. */
    act->verb = SW_POLICY_STUCK;
  } else if (busy && now > w->deadline) {
    sw__drop(act, "%d strip%s overdue (expected %.1f ms; deadline max(%.0f ms, %g x expected))",
             out, out == 1 ? "" : "s", w->expected_ms, o->deadline_min_ms, o->deadline_factor);
  } else if (p->in_frame && w->pending > 0 && w->start_ms > 0 && seen->in_engine &&
             !w->reissued && o->reissue_factor > 0 && w->frames > 1 &&
             now - p->frame_t0 >= o->reissue_min_ms) {
    /* Its speed was measured on earlier frames (frames > 1).  Stopped
     * answering, or wildly late against what the others took on this
     * frame's work (sw_policy_opts.reissue_factor).  Once per frame. */
    double took = now - w->start_ms, due = w->due_ms - w->start_ms;
    /* Both sides allow one tick (a strip is seen up to a tick late, and
     * the messages' own time is not in the expected times): a peer with a
     * few ms of work is not "10x late" for 10 ms of overhead. */
    int silent = now - w->heard > quiet / 2;
    /* The peers' ratio counts up to FACTOR: past that the frame is slow
     * for everyone, and a worker FACTOR^2 x late is still one to help. */
    double q = fmin(fmax(1.0, p->peer_ratio), o->reissue_factor);
    int late = p->peers_done > 0 && took > o->reissue_factor * q * (due + o->tick_ms);
    if (silent || late) {
      w->reissued = 1;
      act->verb = SW_POLICY_REISSUE;
      if (silent)
        snprintf(act->why, sizeof act->why, "silent for %.0f ms while busy", now - w->heard);
      else
        snprintf(act->why, sizeof act->why,
                 "%.0f ms on work expected to take %.1f ms (the others took up to %.1f x theirs)",
                 took, due, q);
    }
  }
}
