/* policy.h: when the cluster waits, re-issues or drops a worker.
 *
 * The decisions of cluster.c without libuv, sockets or the engine: a
 * worker's deadlines and when its strips are overdue, the "not reading"
 * rule, the silence rule, the discount of the coordinator's own stalls,
 * straggler re-issue, the strips of earlier frames a worker still owes
 * (ignored when they come), and the cap on how long heartbeats may extend a
 * deadline.  The caller owns the clock: every function takes the time in ms
 * (sw_now_ms in the cluster, a fake clock in tests/test_policy.c), and the
 * events it decodes from the transport (a FRAME queued or written, a strip
 * or heartbeat received, bytes heard, a tick); sw_policy_judge returns what
 * to do about one worker.
 *
 * A sw_policy holds the options and the frame under way; a sw_policy_worker
 * is one connection's clocks, embedded in it.
 */
#ifndef SW_POLICY_H
#define SW_POLICY_H

#include <stddef.h>
#include <stdint.h>

typedef struct sw_policy_opts {
  double deadline_min_ms;   /* strips are overdue after max(MIN, FACTOR x expected) */
  double deadline_factor;
  double silence_ms;        /* a worker heard from nothing for longer, busy or idle: dropped; <= 0: never */
  /* Re-issue (speculative re-execution), for the worker that stops
   * answering or is wildly late, not for the model's own error: a worker
   * busy with strips is re-issued once per frame, at least MIN ms into the
   * frame, when nothing was heard from it for silence_ms / 2 (heartbeats
   * come every 100 ms, also while it renders), or when another worker has
   * delivered all of its strips and this one has been busy for more than
   * FACTOR x its expected time x the largest actual/expected ratio (at
   * least 1, at most FACTOR) of the workers done so far: a view or a
   * machine that makes every worker slower makes nobody a straggler, and
   * one FACTOR^2 x late is helped whatever the others took. */
  double reissue_factor;    /* <= 0: never */
  double reissue_min_ms;
  double handshake_ms;      /* HELLO to AUTH (the reason given when it passes) */
  double calibrate_ms;      /* CALIBRATE to its result; also the heartbeats' extension cap */
  double tick_ms;           /* the period of the caller's ticks (a stall is what exceeds it) */
} sw_policy_opts;

/* Where a connection is in its conversation, for sw_policy_judge. */
typedef enum {
  SW_POLICY_HANDSHAKE = 0,  /* before AUTH: the handshake deadline */
  SW_POLICY_CALIBRATING,    /* before CALIBRATE_RESULT: the calibration deadline */
  SW_POLICY_JOINED          /* every other rule */
} sw_policy_phase;

typedef enum {
  SW_POLICY_NONE = 0,
  SW_POLICY_DROP,           /* drop the worker: why says why */
  SW_POLICY_REISSUE,        /* re-issue its strips to the others (once per frame) */
  SW_POLICY_STUCK           /* overdue in a binary swap but answering: give the swap up */
} sw_policy_verb;

typedef struct sw_policy {
  sw_policy_opts o;
  int in_frame;             /* a frame is under way */
  uint32_t frame;           /* the frame under way, or the last one */
  double frame_t0;          /* its start */
  double last_check;        /* the last sw_policy_stall's time, 0 before the first */
  /* Workers that delivered every strip asked of them this frame, and the
   * largest ratio of the time that took to its expected time. */
  int peers_done;
  double peer_ratio;
  double read_rate;         /* the last reading rate measured on any worker, 0: none */
} sw_policy;

typedef struct sw_policy_worker {
  double deadline;          /* handshake, calibration, closing, or strips overdue */
  double armed;             /* when the deadline was set */
  double left_ms;           /* when the last write holding FRAMEs completed */
  int unsent;               /* strips of FRAMEs queued whose write has not completed */
  double progress;          /* our last write to it that completed or moved on */
  size_t wq_seen;           /* its write queue's size at the last judgement */
  int frames;               /* frames it was planned in */
  int pending;              /* strips asked of it this frame, not yet back */
  double expected_ms;       /* their expected render time */
  double heard;             /* when its last byte arrived */
  /* Straggler re-issue, this frame: */
  double start_ms;          /* its first FRAME of this frame had left (0: not yet) */
  double due_ms;            /* when its work should be done (expected times and the
                               reading of the bytes that came with them, since) */
  int reissued;             /* its strips were re-issued (once per frame) */
  size_t frame_bytes;       /* bytes of the writes holding this frame's FRAMEs */
  /* Bytes per ms it reads and inflates what comes with its FRAMEs (the
   * median of its last frames with at least 256 KiB), 0 until measured. */
  double read_rate;
  double reads[3];
  int nread;
  /* Bytes per ms its link took: the last write holding FRAMEs of at least
   * 1 MiB, from its queueing (when nothing was queued before it) to its
   * completion; 0 until one.  It overstates a link by what the socket
   * buffers hold, which is enough to tell the compressor from the link. */
  double link_rate;
  double queued_at;
  /* Rows streamed ahead of its next FRAME (written as they were encoded,
   * sw_policy_lead_queued): they count with the write holding that FRAME,
   * for its link and read clocks, as if one write.  Writes complete in the
   * order they were queued, so a write is known by its number. */
  uint64_t nqueued, ndone;  /* writes queued, completed */
  uint64_t lead_first;      /* the number of the first lead write, 0: none */
  double lead_at;           /* when it was queued */
  size_t lead_bytes;        /* lead bytes written so far */
  /* Strips of earlier frames it still owes (re-issued, so those frames
   * completed without them): they are ignored when they come. */
  int late_owed;
  uint32_t late_lo;         /* the earliest frame they belong to */
} sw_policy_worker;

/* What the transport sees of one connection at a tick. */
typedef struct sw_policy_seen {
  sw_policy_phase phase;
  int unread;               /* bytes wait in its socket, not read yet */
  size_t write_queue;       /* bytes of ours not yet written to its socket */
  int swapping;             /* the frame is a binary swap */
  int in_engine;            /* it has an engine slot */
} sw_policy_seen;

typedef struct sw_policy_action {
  sw_policy_verb verb;
  char why[256];            /* DROP: the reason, for the log */
} sw_policy_action;

void sw_policy_init(sw_policy *p, const sw_policy_opts *o);
/* A new connection: heard now, and it must authenticate within ms. */
void sw_policy_worker_init(sw_policy_worker *w, double now, double ms);
/* Its deadline is ms from now (calibration, closing). */
void sw_policy_arm(sw_policy_worker *w, double now, double ms);

/* Samples per ms for a worker's deadlines: the engine's estimate, else its
 * first one, else the mean of the others' (each 0 when unknown). */
double sw_policy_deadline_speed(double engine, double first, double others);
/* The expected time of work of `cost` (the engine's units; < 0: unknown) at
 * `speed`; unknown cost or speed: calibrate_ms / deadline_factor, generous. */
double sw_policy_expected(const sw_policy *p, double cost, double speed);
/* Strips asked of w in FRAMEs that have left and not come back: what its
 * deadline covers (this frame's and the late ones). */
int sw_policy_out(const sw_policy *p, const sw_policy_worker *w);

/* Events.  A FRAME asking `strips` strips expected to take `expected` ms
 * was queued (counted for the frame) ... */
void sw_policy_frame_queued(sw_policy_worker *w, int strips, double expected);
/* ... a write holding `strips` such strips was queued on its socket ... */
void sw_policy_write_queued(sw_policy_worker *w, double now, int strips);
/* ... and it completed (ok: written, and the connection is open): the
 * strips' clock starts now, plus `bytes` for their reading. */
void sw_policy_write_done(sw_policy *p, sw_policy_worker *w, double now, int ok, int strips,
                          double expected, size_t bytes);
/* The write just queued (after sw_policy_write_queued, with no strips)
 * holds rows streamed ahead of the next FRAME: its bytes and its queueing
 * time count with the write that holds the FRAME (its link rate, its
 * strips' reading allowance), not as a write of their own. */
void sw_policy_lead_queued(sw_policy_worker *w, double now);
/* Its first strip of the frame came overhead_ms after what its reported
 * render time accounts for (from its FRAME leaving): one sample of its
 * reading rate when the frame sent it enough bytes (a worker not measured
 * yet is given the last rate measured on any). */
void sw_policy_read_measured(sw_policy *p, sw_policy_worker *w, double overhead_ms);
/* Bytes arrived from it. */
void sw_policy_heard(sw_policy_worker *w, double now);
/* A HEARTBEAT from it: while its strips are out, it is still reading what
 * we sent, so their clock starts again, for at most calibrate_ms after the
 * FRAME left. */
void sw_policy_heartbeat(const sw_policy *p, sw_policy_worker *w, double now);
/* A STRIP for `frame`: 1 when it is one of an earlier frame it owed (to be
 * ignored), 0 when it is to be merged. */
int sw_policy_strip_late(const sw_policy *p, sw_policy_worker *w, double now, uint32_t frame);
/* A strip expected to take `expected` ms was merged (its last one of the
 * frame counts it among the peers done, sw_policy_opts.reissue_factor). */
void sw_policy_strip_merged(sw_policy *p, sw_policy_worker *w, double now, double expected);

/* The frame's life: begin (then sw_policy_worker_begin for every
 * connection, and frames++ for those planned), end (then
 * sw_policy_worker_end: what it still owes is owed late). */
void sw_policy_frame_begin(sw_policy *p, double now, uint32_t frame);
void sw_policy_worker_begin(sw_policy_worker *w);
void sw_policy_frame_end(sw_policy *p);
void sw_policy_worker_end(const sw_policy *p, sw_policy_worker *w, int joined);
/* Pipelined frames: frame `frame` finished while later ones are still in
 * flight, and `strips` of w's strips of it had not come back (re-issued,
 * others delivered them): they are owed late, as sw_policy_worker_end
 * makes what is pending at the end of the last frame. */
void sw_policy_worker_owe(const sw_policy *p, sw_policy_worker *w, int strips, uint32_t frame);
/* A swap given up: its strips are no longer awaited; a new deadline. */
void sw_policy_swap_reset(const sw_policy *p, sw_policy_worker *w, double now);

/* Called at every check: returns the stall to discount (the loop did not
 * run for more than 50 ms: the coordinator's own time, not the workers'),
 * or 0; the frame's clock is discounted here, each worker's by
 * sw_policy_discount. */
double sw_policy_stall(sw_policy *p, double now);
void sw_policy_discount(sw_policy_worker *w, double now, double stall);

/* Every rule, for one connection at a tick: what to do about it. */
void sw_policy_judge(const sw_policy *p, sw_policy_worker *w, double now,
                     const sw_policy_seen *seen, sw_policy_action *act);

#endif
