/* cluster.c: the coordinator's cluster mode over libuv TCP (see cluster.h).
 *
 * It owns the listening socket, one connection object per worker (a libuv
 * TCP handle, the protocol state machine, the incremental stream decoder,
 * the count of bytes its writes hold in flight, its deadlines), the
 * launched children and one timer that checks every deadline.  Frames are
 * sw_cengine's: this file only carries its messages and tells it which
 * workers were lost.
 *
 * A worker's speed: CALIBRATE, answered when it joins, gives samples per
 * millisecond on a calibration phantom.  That number decides its share of
 * its first frame only (scaled into the engine's units, the cost of the
 * run-length encoding's scanlines, by the ratio measured on the workers
 * that already have frame timings; 1 when there are none).  Its first
 * frame's strip timings then replace it as is, and every later frame moves
 * it by SW_SPEED_ALPHA (sw_partition.h).
 */
#include "cluster.h"

#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "conn.h"
#include "hosts.h"
#include "launch.h"
#include "policy.h"
#include "sw_auth.h"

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
  int rep;                  /* index in the frame report, -1 */
  double peer_time;         /* its last HEARTBEAT's time, echoed in ours */
  double rtt_ms;            /* round trip of our last echoed HEARTBEAT, 0 if none */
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
  int port;
  sw_host *hosts;
  size_t nhosts;
  sw_launch_children ch;     /* the workers started here (launch.h) */
  sw_msgbuf scene, out;
  /* The frame under way. */
  int frame_done, frame_err, need_dispatch;
  double t_msg;             /* the last message's handling ended (or its bytes came) */
  sw_diag frame_diag;
  sw_cluster_frame_stats fs;
  int rep_of[SW_CENGINE_MAX_WORKERS];
  double next_hb;           /* our next HEARTBEAT round */
  int closing;              /* sw_cluster_free is running */
};

static void sw__dispatch(sw_cluster *cl);

/* ---- logging ---- */

static void sw__note(const sw_cluster *cl, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static void
sw__note(const sw_cluster *cl, const char *fmt, ...)
{
  if (cl->o.quiet)
    return;
  char line[1024];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(line, sizeof line, fmt, ap);
  va_end(ap);
  fprintf(stderr, "cluster: %s\n", line);
}

static const char *
sw__who(const sw__conn *c)
{
  return c->name[0] ? c->name : "(unnamed)";
}

/* ---- connections: closing ---- */

static void
sw__on_closed(sw_conn *io)
{
  sw__conn *c = io->data;
  sw_cluster *cl = c->cl;
  for (sw__conn **p = &cl->conns; *p != NULL; p = &(*p)->next)
    if (*p == c) {
      *p = c->next;
      break;
    }
  cl->nconns--;
  cl->handles--;
  free(c);
}

/* Takes c out of the engine (its unfinished strips are planned again over
 * the others) and closes it.  Pending writes end with UV_ECANCELED before
 * the close callback frees c. */
static void sw__swap_reset(sw_cluster *cl);

static void
sw__close(sw__conn *c)
{
  sw_cluster *cl = c->cl;
  if (c->state == SW__CONN_CLOSING)
    return;
  c->state = SW__CONN_CLOSING;
  if (c->launch >= 0 && c->launch < cl->ch.n)
    cl->ch.kids[c->launch].joined = 0;
  if (c->id >= 0) {
    if (cl->pol.in_frame) {
      cl->fs.dropped++;
      if (c->rep >= 0)
        cl->fs.w[c->rep].dropped = 1;
    }
    sw_diag d = { "" };
    int swapping = cl->pol.in_frame && sw_cengine_swapping(cl->ce);
    if (sw_cengine_drop_worker(cl->ce, c->id, &d) != 0 && cl->pol.in_frame && !cl->frame_err) {
      cl->frame_err = SW_ENOMEM;
      cl->frame_diag = d;
    }
    if (swapping && !sw_cengine_swapping(cl->ce))
      sw__swap_reset(cl);   /* the others wait for it in vain: new plan */
    c->id = -1;
    cl->need_dispatch = 1;
    cl->peers_gen++;
  }
  sw_conn_close(&c->io);
}

static void sw__drop(sw__conn *c, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* Drops a worker with one logged line saying why (always printed). */
static void
sw__drop(sw__conn *c, const char *fmt, ...)
{
  if (c->state == SW__CONN_CLOSING)
    return;
  char why[1024];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(why, sizeof why, fmt, ap);
  va_end(ap);
  if (!c->cl->closing)
    fprintf(stderr, "cluster: dropping worker %s (%s): %s\n", sw__who(c), c->io.peer, why);
  sw__close(c);
}

static void
sw__on_failed(sw_conn *io, const char *why)
{
  sw__drop(io->data, "%s", why);
}

/* Closes c once what is queued has been written (AUTH_FAIL, BYE); the
 * handle is closed on the peer's EOF or when the deadline passes
 * (sw__judge). */
static void
sw__close_after_flush(sw__conn *c)
{
  sw_cluster *cl = c->cl;
  if (c->state == SW__CONN_CLOSING)
    return;
  if (c->id >= 0) {
    /* Leaving the engine first, as sw__close does. */
    sw_diag d = { "" };
    (void)sw_cengine_drop_worker(cl->ce, c->id, &d);
    c->id = -1;
    cl->need_dispatch = 1;
  }
  if (c->launch >= 0 && c->launch < cl->ch.n)
    cl->ch.kids[c->launch].joined = 0;
  c->state = SW__CONN_CLOSING;
  sw_policy_arm(&c->pw, sw_now_ms(), SW__CLOSE_GRACE_MS);
  sw_conn_shutdown(&c->io);
}

/* ---- connections: writing ---- */

static void
sw__on_written(sw_conn *io, int ok, size_t len, int strips, double expected)
{
  sw__conn *c = io->data;
  sw_policy_write_done(&c->cl->pol, &c->pw, sw_now_ms(), ok, strips, expected, len);
}

/* Checks every message in b against the conversation (sw_proto_conn_sending)
 * and counts the strips each FRAME asks for and their expected time. */
static int sw__account(sw__conn *c, const sw_msgbuf *b, int *strips, double *expected);

/* Queues b's messages on c, taking b's memory over (b is left empty).
 * Over the write cap, or on a failed write, c is dropped. */
static int
sw__send_counted(sw__conn *c, sw_msgbuf *b, int count)
{
  sw_cluster *cl = c->cl;
  if (b->n == 0 || c->state == SW__CONN_CLOSING) {
    sw_msgbuf_clear(b);
    return 0;
  }
  int strips = 0;
  double expected = 0.0;
  if (sw__account(c, b, &strips, &expected) != 0) {
    sw_msgbuf_clear(b);
    return SW_EPROTO;
  }
  size_t len = b->n;
  int err = sw_conn_write(&c->io, b, strips, expected);
  if (err)
    return err;
  sw_policy_write_queued(&c->pw, sw_now_ms(), strips);
  if (count && cl->pol.in_frame && c->rep >= 0)
    cl->fs.w[c->rep].bytes_to += len;
  if (count && cl->pol.in_frame)
    cl->fs.bytes_to += len;
  return 0;
}

/* Frame traffic: counted in the frame's figures (heartbeats are not). */
static int
sw__send(sw__conn *c, sw_msgbuf *b)
{
  return sw__send_counted(c, b, 1);
}

/* ---- speeds and deadlines ---- */

/* Samples per ms for c's deadlines (sw_policy_deadline_speed). */
static double
sw__deadline_speed(const sw_cluster *cl, const sw__conn *c)
{
  double s = c->id >= 0 ? sw_cengine_speed(cl->ce, c->id) : 0.0;
  if (s > 0 || c->first_speed > 0)
    return sw_policy_deadline_speed(s, c->first_speed, 0.0);
  double sum = 0;
  int n = 0;
  for (const sw__conn *o = cl->conns; o != NULL; o = o->next)
    if (o->id >= 0 && sw_cengine_speed(cl->ce, o->id) > 0) {
      sum += sw_cengine_speed(cl->ce, o->id);
      n++;
    }
  return sw_policy_deadline_speed(0.0, 0.0, n ? sum / n : 0.0);
}

/* The engine's strip index that matches c's range [v0, v1) (any range of
 * c's when any is set), or -1. */
static int
sw__strip_index(const sw_cluster *cl, const sw__conn *c, uint32_t v0, uint32_t v1, int any)
{
  int n = sw_cengine_strip_count(cl->ce);
  for (int i = 0; i < n; i++) {
    int a, b, owner;
    double ms;
    uint64_t samples;
    sw_cengine_strip_info(cl->ce, i, &a, &b, &owner, &ms, &samples);
    if (owner == c->id && (any || ((uint32_t)a == v0 && (uint32_t)b == v1)))
      return i;
  }
  return -1;
}

/* The expected time of c's strip i (-1: unknown). */
static double
sw__expected_at(const sw_cluster *cl, const sw__conn *c, int i)
{
  return sw_policy_expected(&cl->pol, i >= 0 ? sw_cengine_strip_cost(cl->ce, i) : -1.0,
                            sw__deadline_speed(cl, c));
}

static double
sw__expected(const sw_cluster *cl, const sw__conn *c, uint32_t v0, uint32_t v1)
{
  return sw__expected_at(cl, c, sw__strip_index(cl, c, v0, v1, 0));
}

static int
sw__account(sw__conn *c, const sw_msgbuf *b, int *strips, double *expected)
{
  sw_cluster *cl = c->cl;
  size_t off = 0;
  while (off + SW_PROTO_HEADER_SIZE <= b->n) {
    sw_msg_header h;
    sw_diag d = { "" };
    int err = sw_wire_parse_header(b->p + off, &h, &d);
    if (!err)
      err = sw_proto_conn_sending(&c->io.pc, h.type, &d);
    if (err) {
      sw__drop(c, "cannot send: %s", d.msg);
      return err;
    }
    if (h.type == SW_MSG_FRAME) {
      sw_msg_frame fm;
      if (sw_proto_decode_frame(&fm, b->p + off + SW_PROTO_HEADER_SIZE, h.length, &d) == 0) {
        double e = 0.0;
        if (fm.mode == SW_FRAME_SWAP)   /* it answers its region after the rounds */
          e = sw__expected_at(cl, c, sw__strip_index(cl, c, 0, 0, 1));
        else
          for (uint32_t k = 0; k < fm.nstrips; k++)
            e += sw__expected(cl, c, fm.strips[k].v0, fm.strips[k].v1);
        /* The deadline is armed when the write completes (sw__frame_left). */
        sw_policy_frame_queued(&c->pw, (int)fm.nstrips, e);
        *strips += (int)fm.nstrips;
        *expected += e;
        sw_proto_frame_free(&fm);
      }
    }
    off += SW_PROTO_HEADER_SIZE + (size_t)h.length;
  }
  return 0;
}

/* ---- connections: reading ---- */

/* A joined worker enters the engine (between frames only, so that it takes
 * part from the next frame and slot ids stay fixed within a frame). */
static void
sw__enter(sw_cluster *cl, sw__conn *c)
{
  /* Calibration samples per ms into the engine's units, by the ratio seen
   * on workers that have both. */
  double ratio = 0;
  int n = 0;
  for (const sw__conn *o = cl->conns; o != NULL; o = o->next) {
    double s = o->id >= 0 ? sw_cengine_speed(cl->ce, o->id) : 0.0;
    if (o->pw.frames > 0 && o->calib_speed > 0 && s > 0) {
      ratio += s / o->calib_speed;
      n++;
    }
  }
  double speed = c->calib_speed * (n ? ratio / n : 1.0);
  int id = sw_cengine_add_worker(cl->ce, speed);
  if (id < 0) {
    sw__drop(c, "the engine takes at most %d workers", SW_CENGINE_MAX_WORKERS);
    return;
  }
  c->id = id;
  c->pw.frames = 0;
  c->first_speed = speed;
  if (c->peer_port != 0) {
    sw_cengine_set_can_swap(cl->ce, id, 1);
    cl->peers_gen++;
  }
}

static void
sw__on_message(sw_conn *io, sw_msg *mp)
{
  sw__conn *c = io->data;
  sw_cluster *cl = c->cl;
  sw_diag d = { "" };
  sw_msg m = *mp;   /* freed by the caller */
  const sw_msg_header *h = &mp->h;
  /* Since the last message: this one's bytes fed and decoded (inflated). */
  double t0 = cl->t_msg;
  switch ((sw_msg_type)h->type) {
  case SW_MSG_HELLO: {
    snprintf(c->name, sizeof c->name, "%s", m.u.hello.name);
    c->launch = sw_launch_find(&cl->ch, c->name);
    sw_msg_challenge ch;
    if (sw_auth_nonce(ch.nonce) != 0) {
      sw__drop(c, "no random nonce");
      break;
    }
    memcpy(c->nonce, ch.nonce, sizeof c->nonce);
    memcpy(c->worker_nonce, m.u.hello.nonce, sizeof c->worker_nonce);
    if (sw_proto_encode_challenge(&cl->out, 0, &ch, &d) != 0) {
      sw__drop(c, "%s", d.msg);
      break;
    }
    c->state = SW__CONN_AUTH;
    sw__send(c, &cl->out);
    break;
  }
  case SW_MSG_AUTH:
    if (sw_auth_check(m.u.auth.mac, cl->secret, strlen(cl->secret), SW_AUTH_WORKER,
                      c->worker_nonce, c->nonce) != 0) {
      fprintf(stderr, "cluster: refusing %s (%s): wrong answer to the challenge (not our secret)\n",
              sw__who(c), c->io.peer);
      if (sw_proto_encode_empty(&cl->out, SW_MSG_AUTH_FAIL, 0, &d) == 0)
        sw__send(c, &cl->out);
      sw__close_after_flush(c);
      break;
    }
    {
      sw_msg_calibrate cal = { 48, 64, 64, 3, 30.0, 20.0, 0 };
      /* Our proof only now, after the worker's has verified. */
      sw_msg_auth ok;
      int err = sw_auth_proof(ok.mac, cl->secret, strlen(cl->secret), SW_AUTH_COORDINATOR,
                              c->worker_nonce, c->nonce);
      if (err)
        sw_diag_set(&d, err, "cannot compute the coordinator's proof");
      if (!err)
        err = sw_proto_encode_auth_ok(&cl->out, 0, &ok, &d);
      if (!err)
        err = sw_msgbuf_reserve(&cl->out, cl->scene.n);
      if (!err) {
        memcpy(cl->out.p + cl->out.n, cl->scene.p, cl->scene.n);
        cl->out.n += cl->scene.n;
        err = sw_proto_encode_calibrate(&cl->out, 1, &cal, &d);
      }
      if (err) {
        sw_msgbuf_clear(&cl->out);
        sw__drop(c, "cannot send the scene: %s", d.msg[0] ? d.msg : sw_strerror(err));
        break;
      }
      c->state = SW__CONN_CALIBRATE;
      sw_policy_arm(&c->pw, sw_now_ms(), SW_CLUSTER_CALIBRATE_MS);
      sw__send(c, &cl->out);
    }
    break;
  case SW_MSG_CALIBRATE_RESULT: {
    const sw_msg_calibrate_result *res = &m.u.calibrate_result;
    c->calib_speed = res->ms > 0 && res->samples > 0 ? (double)res->samples / res->ms : 0.0;
    if (c->state != SW__CONN_CALIBRATE)
      break;   /* a later calibration: the speed is the engine's by now */
    c->state = SW__CONN_JOINED;
    if (c->launch >= 0)
      cl->ch.kids[c->launch].joined = 1;
    if (cl->pol.in_frame)
      cl->fs.joined++;
    else
      sw__enter(cl, c);
    sw__note(cl, "worker %s (%s) joined; calibration %.0f samples/ms", sw__who(c), c->io.peer,
             c->calib_speed);
    break;
  }
  case SW_MSG_STRIP: {
    /* A strip of an earlier frame that completed without it: ignored. */
    if (sw_policy_strip_late(&cl->pol, &c->pw, sw_now_ms(), h->id))
      break;
    if (c->id < 0 || !cl->pol.in_frame) {
      sw__drop(c, "STRIP for frame %u outside a frame", (unsigned)h->id);
      break;
    }
    int r = sw_cengine_strip(cl->ce, c->id, h->id, &m.u.strip, &d);
    if (r < 0) {
      sw__drop(c, "bad strip [%u, %u) for frame %u: %s", m.u.strip.v0, m.u.strip.v1,
               (unsigned)h->id, d.msg);
      break;
    }
    cl->fs.merge_ms += sw_now_ms() - t0;
    if (c->pw.pending > 0)
      sw_policy_strip_merged(&cl->pol, &c->pw, sw_now_ms(),
                             sw__expected(cl, c, m.u.strip.v0, m.u.strip.v1));
    if (r == 1)
      cl->frame_done = 1;
    break;
  }
  case SW_MSG_HEARTBEAT:
    /* Its own (idle) heartbeats and its echoes of ours: either shows it
     * alive (heard on every read); an echo also gives the round
     * trip. */
    c->peer_time = m.u.heartbeat.time_ms;
    if (m.u.heartbeat.echo_ms > 0 && m.u.heartbeat.echo_ms <= t0)
      c->rtt_ms = t0 - m.u.heartbeat.echo_ms;
    /* While its strips are out: still reading what we sent (policy.h). */
    sw_policy_heartbeat(&cl->pol, &c->pw, t0);
    break;
  case SW_MSG_PEER_PORT:
    /* Where it listens for m1's binary swap (the address is the one it
     * connected from).  Without an address of its own it cannot swap. */
    if (c->io.ip[0] != '\0' && strlen(c->io.ip) <= SW_PROTO_HOST_MAX) {
      c->peer_port = m.u.peer_port.port;
      if (c->id >= 0) {
        sw_cengine_set_can_swap(cl->ce, c->id, 1);
        cl->peers_gen++;
      }
    }
    break;
  case SW_MSG_ERROR:
    if (m.u.error.code == SW_EPEER && c->state == SW__CONN_JOINED) {
      /* It cannot reach another worker (a firewall, a peer gone): the
       * coordinator composites m1 from now on, this frame included. */
      int swapping = cl->pol.in_frame && sw_cengine_swapping(cl->ce);
      int was_off = sw_cengine_swap_off(cl->ce);
      int err = sw_cengine_swap_failed(cl->ce, &d);
      if (sw_cengine_swap_off(cl->ce) && !was_off)
        sw__note(cl, "worker %s cannot reach another worker (%s); %d frames in a row: the "
                     "coordinator composites m1 from now on", sw__who(c), m.u.error.text,
                 SW_CENGINE_SWAP_TRIES);
      else
        sw__note(cl, "worker %s cannot reach another worker (%s); the coordinator composites "
                     "this frame", sw__who(c), m.u.error.text);
      if (err != 0) {
        cl->frame_err = err;
        cl->frame_diag = d;
      }
      if (swapping)
        sw__swap_reset(cl);
      cl->need_dispatch = 1;
      break;
    }
    sw__drop(c, "worker reports error %d: %s", (int)m.u.error.code, m.u.error.text);
    break;
  case SW_MSG_BYE:
    sw__drop(c, "worker said BYE");
    break;
  default:
    /* sw_proto_conn_expect lets nothing else through from a worker. */
    sw__drop(c, "unexpected %s", sw_wire_type_name(h->type));
    break;
  }
  cl->t_msg = sw_now_ms();
}

static void
sw__on_received(sw_conn *io, size_t n)
{
  sw__conn *c = io->data;
  sw_cluster *cl = c->cl;
  cl->t_msg = sw_now_ms();
  sw_policy_heard(&c->pw, cl->t_msg);
  if (cl->pol.in_frame) {
    cl->fs.bytes_from += (uint64_t)n;
    if (c->rep >= 0)
      cl->fs.w[c->rep].bytes_from += (uint64_t)n;
  }
}

static const sw_conn_cbs sw__conn_cbs = {
  sw__on_message, sw__on_received, sw__on_written, sw__on_failed, sw__on_closed,
};

static void
sw__on_connection(uv_stream_t *server, int status)
{
  sw_cluster *cl = server->data;
  if (status < 0) {
    fprintf(stderr, "cluster: accepting a connection failed: %s\n", uv_strerror(status));
    return;
  }
  sw__conn *c = calloc(1, sizeof *c);
  if (c == NULL) {
    fprintf(stderr, "cluster: out of memory for a connection\n");
    return;
  }
  c->cl = cl;
  c->id = -1;
  c->launch = -1;
  c->rep = -1;
  c->state = SW__CONN_HELLO;
  if (sw_conn_init(&c->io, cl->loop, &sw__conn_cbs, c, SW_ROLE_COORDINATOR, SW_CLUSTER_READ_CAP,
                   cl->o.write_cap) != 0) {
    free(c);
    return;
  }
  c->next = cl->conns;
  cl->conns = c;
  cl->nconns++;
  cl->handles++;
  const char *why = "";
  if (sw_conn_accept(&c->io, server, &why) != 0) {
    fprintf(stderr, "cluster: accepting a connection failed: %s\n", why);
    sw__close(c);
    return;
  }
  /* A flood of idle connections must not keep the run's own workers out
   * (a respawned one must rejoin): the unauthenticated ones have their own
   * cap, and when it or the total cap is reached the oldest of them goes,
   * not the newcomer. */
  int live = 0, unauth = 0;
  sw__conn *oldest = NULL;
  for (sw__conn *o = cl->conns; o != NULL; o = o->next) {
    live += o->state != SW__CONN_CLOSING;
    if (o != c && (o->state == SW__CONN_HELLO || o->state == SW__CONN_AUTH)) {
      unauth++;
      oldest = o;   /* the list is newest first */
    }
  }
  if (oldest != NULL && (unauth >= SW_CLUSTER_MAX_UNAUTH || live > SW_CLUSTER_MAX_CONNS)) {
    sw__drop(oldest, "not authenticated, and %d connections wait (cap %d): the oldest goes",
             unauth + 1, SW_CLUSTER_MAX_UNAUTH);
    live--;
  }
  if (live > SW_CLUSTER_MAX_CONNS || cl->closing) {
    sw__drop(c, "too many connections (%d)", live);
    return;
  }
  sw_policy_worker_init(&c->pw, sw_now_ms(), SW_CLUSTER_HANDSHAKE_MS);
  if (sw_conn_start(&c->io, &why) != 0)
    sw__drop(c, "cannot read: %s", why);
}

/* ---- children ---- */

int
sw_cluster_launch(sw_cluster *cl, double slow, sw_diag *diag)
{
  return sw_launch_spawn(&cl->ch, slow, diag);
}

/* ---- the timer: every deadline ---- */

/* A straggler: its strips' uncovered scanlines go to the others as well
 * (sw_cengine_reissue); it keeps its own, and the first copy wins. */
static void
sw__reissue(sw_cluster *cl, sw__conn *c, double now)
{
  sw_diag d = { "" };
  int r = sw_cengine_reissue(cl->ce, c->id, &d);
  if (r < 0) {
    if (!cl->frame_err) {
      cl->frame_err = -r;
      cl->frame_diag = d;
    }
    return;
  }
  if (r == 0)
    return;
  cl->fs.reissued++;
  if (c->rep >= 0)
    cl->fs.w[c->rep].reissued = 1;
  cl->need_dispatch = 1;
  sw__note(cl, "worker %s (%s) is a straggler: %.0f ms on work expected to take %.1f ms; "
           "%d scanline%s re-issued to the others", sw__who(c), c->io.peer, now - c->pw.start_ms,
           c->pw.due_ms - c->pw.start_ms, r, r == 1 ? "" : "s");
}

/* Our HEARTBEAT to every joined worker (its echo, or its own idle ones,
 * keep it heard from). */
static void
sw__heartbeats(sw_cluster *cl, double now)
{
  if (!(cl->o.heartbeat_ms > 0) || now < cl->next_hb)
    return;
  cl->next_hb = now + cl->o.heartbeat_ms;
  for (sw__conn *c = cl->conns; c != NULL; c = c->next) {
    if (c->state != SW__CONN_JOINED)
      continue;
    sw_msg_heartbeat hb = { now, c->peer_time };
    sw_diag d = { "" };
    if (sw_proto_encode_heartbeat(&cl->out, 0, &hb, &d) != 0) {
      sw_msgbuf_clear(&cl->out);
      continue;
    }
    sw__send_counted(c, &cl->out, 0);
  }
}

/* A swap given up: the strips asked for are no longer awaited (a late one
 * is ignored), the new plan's FRAMEs arm new deadlines. */
static void
sw__swap_reset(sw_cluster *cl)
{
  for (sw__conn *c = cl->conns; c != NULL; c = c->next) {
    if (c->state != SW__CONN_JOINED)
      continue;
    sw_policy_swap_reset(&cl->pol, &c->pw, sw_now_ms());
  }
  cl->need_dispatch = 1;
}

/* The loop did not get round for `stall` ms (our own work, a sleep, a
 * SIGSTOP): every clock that ran during it is pushed back by it. */
static void
sw__discount(sw_cluster *cl, double now)
{
  double stall = sw_policy_stall(&cl->pol, now);
  if (!(stall > 0))
    return;
  for (sw__conn *c = cl->conns; c != NULL; c = c->next)
    if (c->state != SW__CONN_CLOSING)
      sw_policy_discount(&c->pw, now, stall);
}

/* The timer only wakes the loop and sends heartbeats; deadlines are judged
 * in the check phase (sw__on_check), after the poll has read what the
 * sockets hold. */
static void
sw__on_tick(uv_timer_t *t)
{
  sw_cluster *cl = t->data;
  cl->tick_due = 1;
  sw__heartbeats(cl, sw_now_ms());
}

static void sw__judge(sw_cluster *cl, double now);

static void
sw__on_check(uv_check_t *h)
{
  sw_cluster *cl = h->data;
  double now = sw_now_ms();
  sw__discount(cl, now);
  if (!cl->tick_due)
    return;
  cl->tick_due = 0;
  sw__judge(cl, now);
}

/* The timer and the check handle run while the cluster runs the loop. */
static void
sw__ticks_start(sw_cluster *cl)
{
  uv_timer_start(&cl->timer, sw__on_tick, SW__TICK_MS, SW__TICK_MS);
  if (cl->have_check)
    uv_check_start(&cl->check, sw__on_check);
}

static void
sw__ticks_stop(sw_cluster *cl)
{
  uv_timer_stop(&cl->timer);
  if (cl->have_check)
    uv_check_stop(&cl->check);
}

/* Every deadline and the silence rule (sw_policy_judge), and what they
 * decide. */
static void
sw__judge(sw_cluster *cl, double now)
{
  int stuck = 0, swapping = cl->pol.in_frame && sw_cengine_swapping(cl->ce);
  for (sw__conn *c = cl->conns; c != NULL; c = c->next) {
    if (c->state == SW__CONN_CLOSING) {
      if (c->io.draining && now > c->pw.deadline)
        sw_conn_force_close(&c->io);
      continue;
    }
    sw_policy_seen seen = { SW_POLICY_JOINED, 0, 0, swapping, c->id >= 0 };
    if (c->state == SW__CONN_HELLO || c->state == SW__CONN_AUTH)
      seen.phase = SW_POLICY_HANDSHAKE;
    else if (c->state == SW__CONN_CALIBRATE)
      seen.phase = SW_POLICY_CALIBRATING;
    else {
      seen.unread = sw_conn_unread(&c->io);
      seen.write_queue = sw_conn_write_queue(&c->io);
    }
    sw_policy_action act;
    sw_policy_judge(&cl->pol, &c->pw, now, &seen, &act);
    if (act.verb == SW_POLICY_DROP)
      sw__drop(c, "%s", act.why);
    else if (act.verb == SW_POLICY_STUCK)
      stuck = 1;
    else if (act.verb == SW_POLICY_REISSUE)
      sw__reissue(cl, c, now);
  }
  if (swapping && stuck && sw_cengine_swapping(cl->ce)) {
    sw_diag d = { "" };
    sw__note(cl, "frame %u: the binary swap is stuck with every worker answering; the "
                 "coordinator composites this frame", (unsigned)cl->fs.frame);
    int err = sw_cengine_swap_abandon(cl->ce, &d);
    if (err && !cl->frame_err) {
      cl->frame_err = err;
      cl->frame_diag = d;
    }
  }
  if (swapping && !sw_cengine_swapping(cl->ce))
    sw__swap_reset(cl);
  sw_launch_reap_all(&cl->ch, 0);
}

/* ---- running the loop ---- */

static int
sw__joined(const sw_cluster *cl)
{
  int n = 0;
  for (const sw__conn *c = cl->conns; c != NULL; c = c->next)
    n += c->state == SW__CONN_JOINED;
  return n;
}

static int
sw__handshaking(const sw_cluster *cl)
{
  int n = 0;
  for (const sw__conn *c = cl->conns; c != NULL; c = c->next)
    n += c->state == SW__CONN_HELLO || c->state == SW__CONN_AUTH ||
         c->state == SW__CONN_CALIBRATE;
  return n;
}

int
sw_cluster_wait(sw_cluster *cl, int n, double ms)
{
  double end = sw_now_ms() + ms;
  sw__ticks_start(cl);
  while (sw__joined(cl) < n && sw_now_ms() < end) {
    uv_run(cl->loop, UV_RUN_ONCE);
    sw_launch_reap_all(&cl->ch, 0);
    /* Every child gone and nobody half-way: nothing more will come. */
    if (cl->ch.n > 0 && sw_launch_running(&cl->ch) == 0 && sw__handshaking(cl) == 0)
      break;
  }
  sw__ticks_stop(cl);
  return sw__joined(cl);
}

int
sw_cluster_workers(const sw_cluster *cl)
{
  return sw__joined(cl);
}

pid_t
sw_cluster_pid(const sw_cluster *cl, int i)
{
  return i >= 0 && i < cl->ch.n ? cl->ch.kids[i].pid : -1;
}

int
sw_cluster_peer_port(const sw_cluster *cl, int i)
{
  for (const sw__conn *c = cl->conns; c != NULL; c = c->next)
    if (c->launch == i && c->state == SW__CONN_JOINED)
      return c->peer_port;
  return 0;
}

int
sw_cluster_worker_id(const sw_cluster *cl, int i)
{
  for (const sw__conn *c = cl->conns; c != NULL; c = c->next)
    if (c->launch == i && c->state != SW__CONN_CLOSING)
      return c->id;
  return -1;
}

int
sw_cluster_port(const sw_cluster *cl)
{
  return cl->port;
}

const char *
sw_cluster_secret(const sw_cluster *cl)
{
  return cl->secret;
}

uint32_t
sw_cluster_frame(const sw_cluster *cl)
{
  return cl->pol.frame;
}

int
sw_cluster_connections(const sw_cluster *cl)
{
  return cl->nconns;
}

void
sw_cluster_set_hook(sw_cluster *cl, void (*hook)(void *arg, sw_cluster *cl, uint32_t frame),
                    void *arg)
{
  cl->o.frame_hook = hook;
  cl->o.hook_arg = arg;
}

sw_cengine *
sw_cluster_engine(sw_cluster *cl)
{
  return cl->ce;
}

/* ---- setting up ---- */

int
sw_cluster_parse_listen(struct sockaddr_storage *addr, const char *spec, sw_diag *diag)
{
  char host[128];
  const char *colon, *h = spec;
  size_t hlen;
  memset(addr, 0, sizeof *addr);
  if (spec[0] == '[') {
    const char *close = strchr(spec, ']');
    if (close == NULL || close[1] != ':')
      return sw_diag_set(diag, SW_EINVAL, "--listen: expected ADDR:PORT or [IPV6]:PORT, got '%s'",
                         spec);
    h = spec + 1;
    hlen = (size_t)(close - h);
    colon = close + 1;
  } else {
    colon = strrchr(spec, ':');
    if (colon == NULL || memchr(spec, ':', (size_t)(colon - spec)) != NULL)
      return sw_diag_set(diag, SW_EINVAL, "--listen: expected ADDR:PORT or [IPV6]:PORT, got '%s'",
                         spec);
    hlen = (size_t)(colon - spec);
  }
  if (hlen == 0 || hlen >= sizeof host)
    return sw_diag_set(diag, SW_EINVAL, "--listen: no address in '%s'", spec);
  memcpy(host, h, hlen);
  host[hlen] = '\0';
  char *end;
  long port = strtol(colon + 1, &end, 10);
  if (colon[1] < '0' || colon[1] > '9' || *end != '\0' || port < 0 || port > 65535)
    return sw_diag_set(diag, SW_EINVAL, "--listen: port must be 0..65535, got '%s'", colon + 1);
  if (uv_ip4_addr(host, (int)port, (struct sockaddr_in *)addr) == 0)
    return 0;
  if (uv_ip6_addr(host, (int)port, (struct sockaddr_in6 *)addr) == 0)
    return 0;
  return sw_diag_set(diag, SW_EINVAL,
                     "--listen: '%s' is not a numeric IPv4 or IPv6 address (use 0.0.0.0 for "
                     "every interface)", host);
}

/* What workers connect to: the listening address, or this machine's name
 * when listening on every interface. */
static int
sw__connect_address(sw_cluster *cl, const struct sockaddr_storage *bound, sw_diag *diag)
{
  char ip[64] = "";
  int wildcard = 0;
  if (bound->ss_family == AF_INET) {
    const struct sockaddr_in *a = (const struct sockaddr_in *)bound;
    uv_ip4_name(a, ip, sizeof ip);
    wildcard = a->sin_addr.s_addr == htonl(INADDR_ANY);
  } else {
    const struct sockaddr_in6 *a = (const struct sockaddr_in6 *)bound;
    uv_ip6_name(a, ip, sizeof ip);
    static const struct in6_addr any = IN6ADDR_ANY_INIT;
    wildcard = memcmp(&a->sin6_addr, &any, sizeof any) == 0;
  }
  if (wildcard) {
    char host[256];
    if (gethostname(host, sizeof host) != 0)
      return sw_diag_set(diag, SW_EIO, "cluster: listening on every interface, and this "
                                       "machine's name is unknown");
    host[sizeof host - 1] = '\0';
    snprintf(cl->connect, sizeof cl->connect, "%s:%d", host, cl->port);
  } else if (bound->ss_family == AF_INET6) {
    snprintf(cl->connect, sizeof cl->connect, "[%s]:%d", ip, cl->port);
  } else {
    snprintf(cl->connect, sizeof cl->connect, "%s:%d", ip, cl->port);
  }
  return 0;
}

static void
sw__on_handle_close(uv_handle_t *h)
{
  sw_cluster *cl = h->data;
  cl->handles--;
}

static int
sw__listen(sw_cluster *cl, sw_diag *diag)
{
  struct sockaddr_storage addr;
  const char *spec = cl->o.listen ? cl->o.listen : SW_CLUSTER_DEFAULT_LISTEN;
  int err = sw_cluster_parse_listen(&addr, spec, diag);
  if (err)
    return err;
  int r = uv_tcp_init(cl->loop, &cl->listener);
  if (r != 0)
    return sw_diag_set(diag, SW_EIO, "cluster: %s", uv_strerror(r));
  cl->listener.data = cl;
  cl->have_listener = 1;
  cl->handles++;
  if ((r = uv_tcp_bind(&cl->listener, (const struct sockaddr *)&addr, 0)) != 0 ||
      (r = uv_listen((uv_stream_t *)&cl->listener, 128, sw__on_connection)) != 0)
    return sw_diag_set(diag, SW_EIO, "cluster: cannot listen on %s: %s", spec, uv_strerror(r));
  struct sockaddr_storage bound;
  int len = (int)sizeof bound;
  if ((r = uv_tcp_getsockname(&cl->listener, (struct sockaddr *)&bound, &len)) != 0)
    return sw_diag_set(diag, SW_EIO, "cluster: %s", uv_strerror(r));
  cl->port = ntohs(bound.ss_family == AF_INET ? ((struct sockaddr_in *)&bound)->sin_port
                                               : ((struct sockaddr_in6 *)&bound)->sin6_port);
  return sw__connect_address(cl, &bound, diag);
}

static int
sw__launch_all(sw_cluster *cl, int *expected, sw_diag *diag)
{
  int err;
  *expected = 0;
  if (cl->o.hosts_file != NULL) {
    if ((err = sw_hosts_load(&cl->hosts, &cl->nhosts, cl->o.hosts_file, diag)) != 0)
      return err;
    long slots = 0;
    for (size_t h = 0; h < cl->nhosts; h++)
      slots += cl->hosts[h].slots;
    if (cl->o.method == SW_PARTITION_M1 && (slots & (slots - 1)) != 0)
      return sw_diag_set(diag, SW_EINVAL,
                         "cluster: --partition m1 (binary swap) needs a power-of-two number of "
                         "workers; %s has %ld slots", cl->o.hosts_file, slots);
    const char *remote = cl->o.remote_worker ? cl->o.remote_worker
                                             : SW_CLUSTER_DEFAULT_REMOTE_WORKER;
    if ((err = sw_launch_spawn_hosts(&cl->ch, cl->hosts, cl->nhosts, remote, expected, diag)) != 0)
      return err;
    if (*expected == 0)
      return sw_diag_set(diag, SW_EIO, "cluster: no worker of %s could be started",
                         cl->o.hosts_file);
    return 0;
  }
  if ((err = sw_launch_worker_path(cl->ch.worker_path, sizeof cl->ch.worker_path,
                                   cl->o.worker_path, diag)) != 0)
    return err;
  for (int i = 0; i < cl->o.workers; i++) {
    double slow = i == cl->o.slow_index && cl->o.slow_factor > 1 ? cl->o.slow_factor : 1.0;
    int r = sw_cluster_launch(cl, slow, diag);
    if (r < 0)
      return r;
    (*expected)++;
  }
  return 0;
}

int
sw_cluster_create(sw_cluster **out, uv_loop_t *loop, sw_renderer *r,
                  const sw_cluster_opts *opts, sw_diag *diag)
{
  *out = NULL;
  sw_cluster *cl = calloc(1, sizeof *cl);
  if (cl == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
  cl->loop = loop;
  cl->r = r;
  cl->o = *opts;
  cl->peers_gen = 1;   /* a new connection's 0 differs: it gets the table */
  if (cl->o.method == SW_PARTITION_UNKNOWN)
    cl->o.method = SW_PARTITION_WEIGHTED;
  if (!(cl->o.join_ms > 0))
    cl->o.join_ms = SW_CLUSTER_JOIN_MS;
  if (!(cl->o.deadline_min_ms > 0))
    cl->o.deadline_min_ms = SW_CLUSTER_DEADLINE_MIN_MS;
  if (!(cl->o.deadline_factor > 0))
    cl->o.deadline_factor = SW_CLUSTER_DEADLINE_FACTOR;
  if (cl->o.write_cap == 0)
    cl->o.write_cap = SW_CLUSTER_WRITE_CAP;
  if (cl->o.heartbeat_ms == 0)
    cl->o.heartbeat_ms = SW_CLUSTER_HEARTBEAT_MS;
  if (cl->o.silence_ms == 0)
    cl->o.silence_ms = SW_CLUSTER_SILENCE_MS;
  if (cl->o.reissue_factor == 0)
    cl->o.reissue_factor = SW_CLUSTER_REISSUE_FACTOR;
  if (!(cl->o.reissue_min_ms > 0))
    cl->o.reissue_min_ms = SW_CLUSTER_REISSUE_MIN_MS;
  sw_policy_opts po = { cl->o.deadline_min_ms, cl->o.deadline_factor, cl->o.silence_ms,
                        cl->o.reissue_factor, cl->o.reissue_min_ms, SW_CLUSTER_HANDSHAKE_MS,
                        SW_CLUSTER_CALIBRATE_MS, SW__TICK_MS };
  sw_policy_init(&cl->pol, &po);
  cl->ch.connect = cl->connect;
  cl->ch.secret = cl->secret;
  cl->ch.threads = cl->o.threads;
  cl->ch.workers = cl->o.workers;
  cl->ch.respawn = cl->o.respawn;
  cl->ch.quiet = cl->o.quiet;
  sw_msgbuf_init(&cl->scene);
  sw_msgbuf_init(&cl->out);
  for (int i = 0; i < SW_CENGINE_MAX_WORKERS; i++)
    cl->rep_of[i] = -1;
  /* A write to a worker that has gone must fail as EPIPE, not kill us. */
  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = SIG_IGN;
  sigaction(SIGPIPE, &sa, NULL);

  int err, expected = 0;
  if ((err = sw_auth_init(diag)) != 0 || (err = sw_auth_make_secret(cl->secret)) != 0) {
    err = sw_diag_set(diag, err ? err : SW_EIO, "cluster: cannot make a secret");
    goto fail;
  }
  if ((err = sw_cengine_create(&cl->ce, r, cl->o.method, diag)) != 0 ||
      (err = sw_cengine_scene(cl->ce, &cl->scene, diag)) != 0)
    goto fail;
  if ((err = uv_timer_init(loop, &cl->timer)) != 0) {
    err = sw_diag_set(diag, SW_EIO, "cluster: %s", uv_strerror(err));
    goto fail;
  }
  cl->timer.data = cl;
  cl->have_timer = 1;
  cl->handles++;
  if ((err = uv_check_init(loop, &cl->check)) != 0) {
    err = sw_diag_set(diag, SW_EIO, "cluster: %s", uv_strerror(err));
    goto fail;
  }
  cl->check.data = cl;
  cl->have_check = 1;
  cl->handles++;
  if ((err = sw__listen(cl, diag)) != 0 || (err = sw__launch_all(cl, &expected, diag)) != 0)
    goto fail;
  sw__note(cl, "listening on %s, port %d (workers connect to %s); waiting for %d worker%s",
           cl->o.listen ? cl->o.listen : SW_CLUSTER_DEFAULT_LISTEN, cl->port, cl->connect, expected,
           expected == 1 ? "" : "s");
  int joined = sw_cluster_wait(cl, expected, cl->o.join_ms);
  if (joined == 0 && cl->ch.n > 0 && sw_launch_running(&cl->ch) == 0) {
    /* Not a timeout: they are gone; say so at once, and how. */
    char how[640];
    sw_launch_describe_all(&cl->ch, how, sizeof how);
    err = sw_diag_set(diag, SW_EIO, "cluster: all %d worker%s exited before joining (%s; see "
                      "their messages above)", cl->ch.n, cl->ch.n == 1 ? "" : "s", how);
    goto fail;
  }
  if (joined == 0) {
    err = sw_diag_set(diag, SW_EIO, "cluster: none of the %d worker%s joined within %.0f ms "
                      "(see the messages above)", expected, expected == 1 ? "" : "s",
                      cl->o.join_ms);
    goto fail;
  }
  if (joined < expected)
    fprintf(stderr, "cluster: %d of %d workers joined within %.0f ms; going on with them\n",
            joined, expected, cl->o.join_ms);
  *out = cl;
  return 0;
fail:
  sw_cluster_free(cl);
  return err;
}

void
sw_cluster_free(sw_cluster *cl)
{
  if (cl == NULL)
    return;
  cl->closing = 1;
  cl->ch.closing = 1;
  sw_diag d = { "" };
  for (sw__conn *c = cl->conns; c != NULL; c = c->next) {
    if (c->state == SW__CONN_CLOSING)
      continue;
    if (sw_proto_conn_authenticated(&c->io.pc) &&
        sw_proto_encode_empty(&cl->out, SW_MSG_BYE, 0, &d) == 0)
      sw__send(c, &cl->out);
    sw__close_after_flush(c);
  }
  if (cl->have_listener)
    uv_close((uv_handle_t *)&cl->listener, sw__on_handle_close);
  /* Give the BYEs a moment to leave, then force what is left shut. */
  if (cl->have_timer) {
    double end = sw_now_ms() + SW__CLOSE_GRACE_MS;
    sw__ticks_start(cl);
    while (cl->handles > 1 + cl->have_check && sw_now_ms() < end)
      uv_run(cl->loop, UV_RUN_ONCE);
    sw__ticks_stop(cl);
    for (sw__conn *c = cl->conns; c != NULL; c = c->next)
      sw_conn_force_close(&c->io);
    uv_close((uv_handle_t *)&cl->timer, sw__on_handle_close);
  }
  if (cl->have_check)
    uv_close((uv_handle_t *)&cl->check, sw__on_handle_close);
  while (cl->handles > 0)
    uv_run(cl->loop, UV_RUN_ONCE);
  sw_launch_stop_all(&cl->ch, SW__REAP_GRACE_MS);
  memset(cl->secret, 0, sizeof cl->secret);
  sw_cengine_free(cl->ce);
  sw_msgbuf_free(&cl->scene);
  sw_msgbuf_free(&cl->out);
  sw_hosts_free(cl->hosts);
  sw_launch_children_free(&cl->ch);
  free(cl);
}

/* ---- frames ---- */

/* Sends every worker in the engine what it must get now for the frame. */
/* The table of the others' peer addresses, with c's own id, before c's
 * first binary-swap FRAME after a change. */
static int
sw__encode_peers(sw_cluster *cl, sw__conn *c)
{
  sw_peer_addr t[SW_PROTO_MAX_PEERS];
  uint32_t n = 0;
  for (const sw__conn *o = cl->conns; o != NULL && n < SW_PROTO_MAX_PEERS; o = o->next) {
    if (o == c || o->state != SW__CONN_JOINED || o->id < 0 || o->peer_port == 0)
      continue;
    t[n].id = (uint32_t)o->id;
    t[n].port = o->peer_port;
    snprintf(t[n].host, sizeof t[n].host, "%s", o->io.ip);
    n++;
  }
  sw_msg_peers pm = { (uint32_t)c->id, n, t };
  sw_diag d = { "" };
  if (sw_proto_encode_peers(&cl->out, 0, &pm, &d) != 0) {
    sw_msgbuf_clear(&cl->out);
    sw__drop(c, "cannot send the worker table: %s", d.msg);
    return -1;
  }
  c->peers_gen = cl->peers_gen;
  return 0;
}

static void
sw__dispatch(sw_cluster *cl)
{
  cl->need_dispatch = 0;
  for (sw__conn *c = cl->conns; c != NULL; c = c->next) {
    if (c->state != SW__CONN_JOINED || c->id < 0)
      continue;
    if (sw_cengine_swapping(cl->ce) && c->peers_gen != cl->peers_gen &&
        sw__encode_peers(cl, c) != 0)
      break;
    /* A FRAME carries at most 64 strips; call until nothing more comes. */
    for (;;) {
      sw_diag d = { "" };
      size_t n0 = cl->out.n;
      if (sw_cengine_messages(cl->ce, c->id, &cl->out, NULL, &d) != 0) {
        sw_msgbuf_clear(&cl->out);
        sw__drop(c, "cannot plan its messages: %s", d.msg);
        break;
      }
      if (cl->out.n == n0)
        break;
    }
    if (c->state != SW__CONN_CLOSING)
      sw__send(c, &cl->out);
  }
}

static int
sw__serial(sw_cluster *cl, const sw_view *view, sw_image **out, sw_diag *diag)
{
  if (cl->o.no_fallback)
    return sw_diag_set(diag, SW_ECANCELED, "cluster: no worker left for frame %u",
                       (unsigned)cl->fs.frame);
  fprintf(stderr, "cluster: no worker left; the coordinator renders frame %u itself\n",
          (unsigned)cl->fs.frame);
  cl->fs.serial = 1;
  return sw_renderer_render(cl->r, view, out, diag);
}

/* Per-worker figures from the engine's strips, and the load imbalance. */
static void
sw__frame_report(sw_cluster *cl)
{
  sw_cluster_frame_stats *fs = &cl->fs;
  int n = sw_cengine_strip_count(cl->ce);
  for (int i = 0; i < n; i++) {
    int v0, v1, owner;
    double ms;
    uint64_t samples;
    sw_cengine_strip_info(cl->ce, i, &v0, &v1, &owner, &ms, &samples);
    if (owner < 0 || owner >= SW_CENGINE_MAX_WORKERS || cl->rep_of[owner] < 0)
      continue;
    sw_cluster_worker_stats *w = &fs->w[cl->rep_of[owner]];
    int merged = sw_cengine_strip_merged(cl->ce, i);
    if (w->dropped || (merged == 0 && ms == 0))
      continue;
    w->strips++;
    w->rows += merged;
    w->render_ms += ms;
    w->cost += sw_cengine_strip_cost(cl->ce, i);
  }
  double max = 0, sum = 0;
  int k = 0;
  int nrep = fs->nworkers < SW_CLUSTER_REPORT_MAX ? fs->nworkers : SW_CLUSTER_REPORT_MAX;
  for (int i = 0; i < nrep; i++) {
    if (fs->w[i].dropped)
      continue;
    max = fmax(max, fs->w[i].render_ms);
    sum += fs->w[i].render_ms;
    k++;
  }
  fs->imbalance = k > 0 && sum > 0 ? max / (sum / k) : 1.0;
}

int
sw_cluster_render(sw_cluster *cl, const sw_view *view, sw_image **out,
                  sw_cluster_frame_stats *st, sw_diag *diag)
{
  double t0 = sw_now_ms();
  memset(&cl->fs, 0, sizeof cl->fs);
  cl->fs.frame = ++cl->pol.frame;
  cl->fs.axis = -1;
  cl->frame_done = 0;
  cl->frame_err = 0;
  /* What happened since the last frame: joins, and workers that went. */
  uv_run(cl->loop, UV_RUN_NOWAIT);
  sw_launch_reap_all(&cl->ch, 0);
  for (sw__conn *c = cl->conns; c != NULL; c = c->next)
    if (c->state == SW__CONN_JOINED && c->id < 0)
      sw__enter(cl, c);
  int err = 0;
  if (sw_cengine_alive(cl->ce) == 0) {
    err = sw__serial(cl, view, out, diag);
    goto done;
  }
  if ((err = sw_cengine_begin(cl->ce, view, cl->fs.frame, diag)) != 0)
    goto done;
  sw_policy_frame_begin(&cl->pol, sw_now_ms(), cl->fs.frame);
  for (int i = 0; i < SW_CENGINE_MAX_WORKERS; i++)
    cl->rep_of[i] = -1;
  for (sw__conn *c = cl->conns; c != NULL; c = c->next) {
    c->rep = -1;
    sw_policy_worker_begin(&c->pw);
    if (c->state != SW__CONN_JOINED || c->id < 0)
      continue;
    if (cl->fs.nworkers < SW_CLUSTER_REPORT_MAX) {
      c->rep = cl->fs.nworkers;
      sw_cluster_worker_stats *w = &cl->fs.w[c->rep];
      snprintf(w->name, sizeof w->name, "%s", c->name);
      w->id = c->id;
      cl->rep_of[c->id] = c->rep;
    }
    cl->fs.nworkers++;
    /* Its first frame was planned on the calibration; its strips' timings
     * replace that as they are (sw_partition_speed_update takes a first measurement
     * when the speed is 0).  m4 does not measure speeds: keep it. */
    if (c->pw.frames == 0 && cl->o.method != SW_PARTITION_M4) {
      c->first_speed = sw_cengine_speed(cl->ce, c->id);
      sw_cengine_set_speed(cl->ce, c->id, 0.0);
    }
    c->pw.frames++;
  }
  cl->fs.swapped = sw_cengine_swapping(cl->ce);
  sw__dispatch(cl);
  cl->fs.plan_ms = sw_now_ms() - t0;
  if (cl->o.frame_hook != NULL)
    cl->o.frame_hook(cl->o.hook_arg, cl, cl->fs.frame);
  sw__ticks_start(cl);
  while (!cl->frame_done && !cl->frame_err) {
    if (cl->need_dispatch)
      sw__dispatch(cl);
    if (cl->frame_done || sw_cengine_alive(cl->ce) == 0)
      break;
    uv_run(cl->loop, UV_RUN_ONCE);
  }
  sw__ticks_stop(cl);
  sw_policy_frame_end(&cl->pol);
  for (sw__conn *c = cl->conns; c != NULL; c = c->next)
    sw_policy_worker_end(&cl->pol, &c->pw, c->state == SW__CONN_JOINED);
  if (cl->frame_err) {
    err = sw_diag_set(diag, cl->frame_err, "%s", cl->frame_diag.msg);
    goto done;
  }
  if (!cl->frame_done) {
    err = sw__serial(cl, view, out, diag);
    goto done;
  }
  double w0 = sw_now_ms();
  if ((err = sw_cengine_finish(cl->ce, out, diag)) != 0)
    goto done;
  cl->fs.warp_ms = sw_now_ms() - w0;
  sw__frame_report(cl);
done:
  sw_policy_frame_end(&cl->pol);
  cl->fs.total_ms = sw_now_ms() - t0;
  if (cl->fs.axis < 0) {
    sw_factor f;
    if (sw_renderer_factor(cl->r, view, &f, NULL, NULL) == 0)
      cl->fs.axis = f.axis;
  }
  if (st != NULL)
    *st = cl->fs;
  return err;
}
