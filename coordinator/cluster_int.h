/* cluster_int.h: what cluster.c, cluster_worker.c and cluster_frame.c
 * share: the cluster and its connections (private; cluster.h is the
 * interface).
 *
 *   cluster.c         setting up and tearing down: listening, accepting,
 *                     launching, waiting for joins, dropping a worker
 *   cluster_worker.c  one worker's conversation: what we send it (counted,
 *                     for its deadlines) and what it says
 *   cluster_frame.c   the frame loop, the ticks that judge every deadline
 *                     (policy.h decides), heartbeats and re-issue
 */
#ifndef SW_CLUSTER_INT_H
#define SW_CLUSTER_INT_H

#include "cluster.h"
#include "conn.h"
#include "hosts.h"
#include "launch.h"
#include "policy.h"
#include "sw_auth.h"
#include "sw_now.h"

#define SW__TICK_MS 10
#define SW__CLOSE_GRACE_MS 1000.0   /* BYE and shutdown before handles are forced shut */
#define SW__REAP_GRACE_MS 2000.0    /* children's time to exit after BYE */

typedef enum {
  SW__CONN_HELLO = 0,   /* accepted; waiting for HELLO */
  SW__CONN_AUTH,        /* CHALLENGE sent; waiting for AUTH */
  SW__CONN_CALIBRATE,   /* AUTH_OK, SCENE and CALIBRATE sent */
  SW__CONN_JOINED,      /* calibrated: in the engine, or entering it at the next frame */
  SW__CONN_CLOSING      /* closed or closing: nothing more is read or sent */
} sw__conn_state;

typedef struct sw__conn sw__conn;

/* A frame in flight: submitted, not yet collected. */
typedef struct sw__flight {
  sw_view view;
  double t0;                /* submitted */
  int engine;               /* planned over the workers (else the coordinator renders it) */
  sw_cluster_frame_stats fs;
  int rep_of[SW_CENGINE_MAX_WORKERS];   /* engine slot -> index in fs.w, or -1 */
} sw__flight;

struct sw__conn {
  sw_conn io;               /* the socket (conn.h); io.data is this */
  sw_cluster *cl;
  sw__conn *next;
  sw__conn_state state;
  int id;                   /* engine slot, -1 while not in the engine */
  int launch;               /* launch index its name matched, -1 if none */
  int frames;               /* frames it was planned in */
  char name[SW_PROTO_NAME_MAX + 1];
  uint16_t peer_port;       /* where it listens for other workers, 0 if not */
  uint32_t peers_gen;       /* the worker table it was last sent */
  uint8_t nonce[SW_AUTH_NONCE_SIZE];        /* ours (CHALLENGE) */
  uint8_t worker_nonce[SW_AUTH_NONCE_SIZE]; /* its (HELLO) */
  sw_policy_worker pw;      /* its deadlines and clocks (policy.h) */
  double calib_speed;       /* samples per ms in CALIBRATE_RESULT, 0 if none */
  double first_speed;       /* its speed for deadlines while the engine's is 0 */
  double strip_ms;          /* when its last STRIP arrived (sw_now_ms) */
  double rx_ms;             /* when its bytes were last read */
  double msg_ms;            /* when the message being read began to come */
  double peer_time;         /* its last HEARTBEAT's time, echoed in ours */
  double rtt_ms;            /* round trip of our last echoed HEARTBEAT, 0 if none */
  /* The strip ring of the local child it proved to be (sw_shmring.h),
   * owned from its AUTH to its close; NULL: its bodies come over TCP, and
   * a STRIP that says otherwise drops it. */
  sw_shmring *ring;
};

struct sw_cluster {
  uint32_t peers_gen;       /* changes whenever the table of peer addresses does */
  uv_loop_t *loop;
  sw_renderer *r;
  sw_cengine *ce;
  sw_cluster_opts o;
  uv_tcp_t listener;
  uv_timer_t timer;
  uv_check_t check;         /* deadlines are judged here, after the loop has read */
  int have_listener, have_timer, have_check;
  int tick_due;             /* the timer has fired since the last judgement */
  sw_policy pol;            /* the rules, and the frame under way (in_frame, frame) */
  int handles;              /* open handles of ours, closed ones not yet called back */
  sw__conn *conns;
  int nconns;
  char secret[SW_AUTH_SECRET_HEX + 1];
  char connect[320];        /* what workers are told to connect to */
  int listen_any;           /* listening on every interface: hosts get the address of their route */
  int listen_family;        /* AF_INET or AF_INET6 */
  int port;
  sw_host *hosts;
  size_t nhosts;
  sw_launch_children ch;     /* the workers started here (launch.h) */
  sw_msgbuf scene, out;
  /* The frames in flight, oldest first (pipelined: up to depth). */
  sw__flight fl[SW_CENGINE_MAX_DEPTH];
  int nfl, depth;
  int frame_err, need_dispatch;
  double t_msg;             /* the last message's handling ended (or its bytes came) */
  sw_diag frame_diag;
  double next_hb;           /* our next HEARTBEAT round */
  int closing;              /* sw_cluster_free is running */
};

/* cluster.c */
void sw__cluster_note(const sw_cluster *cl, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
const char *sw__cluster_who(const sw__conn *c);
/* Drops a worker with one logged line saying why (always printed). */
void sw__cluster_drop(sw__conn *c, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
void sw__cluster_close(sw__conn *c);
/* Closes c once what is queued has been written (AUTH_FAIL, BYE). */
void sw__cluster_close_after_flush(sw__conn *c);

/* cluster_worker.c */
/* Queues b's messages on c, taking b's memory over (b is left empty); count:
 * in the frame's figures.  Over the write cap, or on a failed write, c is
 * dropped. */
int sw__cluster_send_counted(sw__conn *c, sw_msgbuf *b, int count);
int sw__cluster_send(sw__conn *c, sw_msgbuf *b);
/* The engine's emit hook (sw_cengine_opts.emit; arg: the cluster): writes
 * a frame's rows to worker id as they are encoded. */
int sw__cluster_emit(void *arg, int id, sw_msgbuf *out);
/* The other axes' rows to every worker, behind the frame's traffic
 * (sw_cengine_prefetch), after the frame's FRAMEs are queued. */
void sw__cluster_prefetch(sw_cluster *cl);
/* A joined worker enters the engine (between frames only). */
void sw__cluster_enter(sw_cluster *cl, sw__conn *c);
void sw__cluster_on_message(sw_conn *io, sw_msg *m);
void sw__cluster_on_received(sw_conn *io, size_t n);
void sw__cluster_on_written(sw_conn *io, int ok, size_t len, int strips, double expected);

/* cluster_frame.c */
/* The frame in flight with this id, or NULL; the newest (where traffic is
 * counted), NULL when none is in flight. */
sw__flight *sw__cluster_flight(sw_cluster *cl, uint32_t id);
sw__flight *sw__cluster_newest(sw_cluster *cl);
/* c's index in f's report, or -1. */
int sw__cluster_rep(const sw__flight *f, const sw__conn *c);
/* Sends every worker in the engine what it must get now for the frame. */
void sw__cluster_dispatch(sw_cluster *cl);
/* A swap given up: the strips asked for are no longer awaited. */
void sw__cluster_swap_reset(sw_cluster *cl);
/* The timer and the check handle run while the cluster runs the loop. */
void sw__cluster_ticks_start(sw_cluster *cl);
void sw__cluster_ticks_stop(sw_cluster *cl);

#endif
