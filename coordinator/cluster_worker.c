/* cluster_worker.c: one worker's conversation with the coordinator (see
 * cluster_int.h): what we send it, checked against the conversation and
 * counted for its deadlines (the strips each FRAME asks for and their
 * expected time), and what it says: the handshake, its calibration, strips,
 * heartbeats, where it listens for the other workers, errors and BYE.
 */
#include "cluster_int.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- connections: writing ---- */

/* Whether c's peer is this machine (its link is memory, faster than any
 * compressor). */
static int
sw__loopback(const sw__conn *c)
{
  return strncmp(c->io.ip, "127.", 4) == 0 || strcmp(c->io.ip, "::1") == 0 ||
         strncmp(c->io.ip, "::ffff:127.", 11) == 0;
}

void
sw__cluster_on_written(sw_conn *io, int ok, size_t len, int strips, double expected)
{
  sw__conn *c = io->data;
  double link = c->pw.link_rate;
  sw_policy_write_done(&c->cl->pol, &c->pw, sw_now_ms(), ok, strips, expected, len);
  /* A large write measured the link: rows are sent stored or deflated by
   * it (sw_cengine_set_link). */
  if (c->id >= 0 && !sw__loopback(c) && c->pw.link_rate != link)
    sw_cengine_set_link(c->cl->ce, c->id, c->pw.link_rate);
}

static int sw__account(sw__conn *c, const sw_msgbuf *b, int *strips, double *expected);

/* Queues b's messages on c, taking b's memory over (b is left empty).
 * Over the write cap, or on a failed write, c is dropped.  lead: rows
 * streamed ahead of the FRAME to come (sw_policy_lead_queued). */
static int
sw__send(sw__conn *c, sw_msgbuf *b, int count, int lead)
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
  double now = sw_now_ms();
  sw_policy_write_queued(&c->pw, now, strips);
  if (lead && strips == 0)
    sw_policy_lead_queued(&c->pw, now);
  /* Counted in the newest frame in flight: what made it go. */
  sw__flight *f = count ? sw__cluster_newest(cl) : NULL;
  if (f != NULL) {
    int k = sw__cluster_rep(f, c);
    if (k >= 0)
      f->fs.w[k].bytes_to += len;
    f->fs.bytes_to += len;
  }
  return 0;
}

int
sw__cluster_send_counted(sw__conn *c, sw_msgbuf *b, int count)
{
  return sw__send(c, b, count, 0);
}

/* Frame traffic: counted in the frame's figures (heartbeats are not). */
int
sw__cluster_send(sw__conn *c, sw_msgbuf *b)
{
  return sw__cluster_send_counted(c, b, 1);
}

/* The engine's emit hook (sw_cengine_opts.emit): a frame's rows written as
 * they are encoded, so that encoding the rest overlaps the link (the first
 * frame of an axis is megabytes of rows).  Only what can be written without
 * a failure: a write that would fail (over the cap, a closing connection)
 * is left in out for the FRAME's write, whose failure drops the worker
 * outside the engine.  On loopback the link is memory: not worth the extra
 * writes. */
#define SW__EMIT_MIN ((size_t)256 << 10)   /* fewer bytes wait for the next message */

int
sw__cluster_emit(void *arg, int id, sw_msgbuf *out)
{
  sw_cluster *cl = arg;
  sw__conn *c = cl->conns;
  while (c != NULL && c->id != id)
    c = c->next;
  if (c == NULL || c->state != SW__CONN_JOINED || c->io.closing || sw__loopback(c) ||
      !uv_is_writable((const uv_stream_t *)&c->io.tcp) ||
      c->io.inflight + out->n > c->io.write_cap || out->n < SW__EMIT_MIN)
    return 0;
  return sw__send(c, out, 1, 1) != 0 ? SW_EIO : 0;
}

/* ---- rows ahead of need ---- */

/* A frame's prefetch takes at most this many bytes of rows to a worker,
 * and this many ms of its link when the link is measured (a slow link's
 * next FRAME must not wait long behind them); with the link not measured
 * yet, the least. */
#define SW__PREFETCH_MAX ((size_t)8 << 20)
#define SW__PREFETCH_MIN ((size_t)256 << 10)
#define SW__PREFETCH_LINK_MS 50.0
/* Nor while more than this is still queued for it. */
#define SW__PREFETCH_QUEUED ((size_t)4 << 20)

void
sw__cluster_prefetch(sw_cluster *cl)
{
  for (sw__conn *c = cl->conns; c != NULL; c = c->next) {
    if (c->state != SW__CONN_JOINED || c->id < 0 ||
        sw_conn_write_queue(&c->io) > SW__PREFETCH_QUEUED)
      continue;
    double link = sw__loopback(c) ? INFINITY : fmax(c->pw.link_rate, sw_cengine_link(cl->ce, c->id));
    double b = link * SW__PREFETCH_LINK_MS;
    size_t budget = !(b < (double)SW__PREFETCH_MAX) ? SW__PREFETCH_MAX
                    : b > (double)SW__PREFETCH_MIN ? (size_t)b : SW__PREFETCH_MIN;
    sw_diag d = { "" };
    if (sw_cengine_prefetch(cl->ce, c->id, budget, &cl->out, NULL, &d) != 0) {
      sw_msgbuf_clear(&cl->out);
      sw__cluster_drop(c, "cannot plan its rows ahead: %s", d.msg);
      continue;
    }
    sw__cluster_send(c, &cl->out);
  }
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
      sw__cluster_drop(c, "cannot send: %s", d.msg);
      return err;
    }
    if (h.type == SW_MSG_FRAME && sw_cengine_select(cl->ce, h.id) == 0) {
      /* Its strips are looked up in its own frame (of those in flight). */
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
#define SW__SNDBUF ((int)4 << 20)

void
sw__cluster_enter(sw_cluster *cl, sw__conn *c)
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
    sw__cluster_drop(c, "the engine takes at most %d workers", SW_CENGINE_MAX_WORKERS);
    return;
  }
  c->id = id;
  c->pw.frames = 0;
  c->first_speed = speed;
  sw_cengine_set_link(cl->ce, id, sw__loopback(c) ? INFINITY : c->pw.link_rate);
  /* Its socket's send buffer at once as large as Linux's autotuning lets
   * it grow (tcp_wmem's default maximum, 4 MiB): a fresh connection's
   * starts at a few hundred KiB, and the rows of a first frame written
   * while they are encoded (sw__cluster_emit) reach the socket only as far
   * as it holds, the loop not running meanwhile.  Measured on bonsai's
   * first frame at 1 Gbit/s: the first 150 KiB went, the rest waited for
   * the encoding's end. */
  if (!sw__loopback(c)) {
    int v = SW__SNDBUF / 2;   /* the kernel doubles it (its bookkeeping) */
    uv_send_buffer_size((uv_handle_t *)&c->io.tcp, &v);
  }
  if (c->peer_port != 0) {
    sw_cengine_set_can_swap(cl->ce, id, 1);
    cl->peers_gen++;
  }
}

/* A body in c's strip ring (sw_shmring.h): checked against the ring and
 * for finite values, then pointed at in st (or band); *end is what to
 * release once it has been used.  -1 after dropping c. */
static int
sw__shm_body(sw__conn *c, sw_msg_strip *st, sw_msg_band *band, uint64_t *end)
{
  sw_diag d = { "" };
  const char *what = band != NULL ? "BAND" : "STRIP";
  if (c->ring == NULL) {
    sw__cluster_drop(c, "a %s with its body in shared memory, and it has no ring of ours", what);
    return -1;
  }
  size_t nb = band != NULL ? sw_proto_band_bytes(band, &d) : sw_proto_strip_bytes(st, &d);
  const void *p = NULL;
  if (nb == 0 || sw_shmring_read(c->ring, st->shm_pos, nb, &p, what, &d) != 0) {
    sw__cluster_drop(c, "%s", d.msg);
    return -1;
  }
  *end = st->shm_pos + nb;
  if (!sw_shmring_finite(p, nb / sizeof(float))) {
    sw_shmring_release(c->ring, *end);
    sw__cluster_drop(c, "a %s body in shared memory with a non-finite value", what);
    return -1;
  }
  if (band != NULL) {
    band->border = (float *)p;   /* read only; never freed (the caller's copy is) */
    band->pixels = band->border + (size_t)SW_BAND_BORDERS(st->v0, st->v1) * st->width *
                                      (size_t)st->channels;
  } else {
    st->data = (float *)p;
  }
  return 0;
}

/* A STRIP, or a BAND (band set; st is its strip fields), from c. */
static void
sw__on_strip(sw__conn *c, const sw_msg_header *h, sw_msg_strip *st, const sw_msg_band *band,
             double t0)
{
  sw_cluster *cl = c->cl;
  sw_diag d = { "" };
  /* A strip of an earlier frame that completed without it: ignored.
   * (With frames pipelined, those still in flight are not earlier.) */
  sw__flight *f = c->id >= 0 ? sw__cluster_flight(cl, h->id) : NULL;
  if ((f == NULL || !f->engine) && sw_policy_strip_late(&cl->pol, &c->pw, sw_now_ms(), h->id)) {
    /* Its time still measures this worker: without it a straggler whose
     * strips are always re-issued would never be seen slow. */
    if (c->id >= 0)
      sw_cengine_late_strip(cl->ce, c->id, h->id, st->v0, st->v1, st->render_ms);
    return;
  }
  if (f == NULL || !f->engine) {
    if (cl->nfl == 0)
      sw__cluster_drop(c, "strip for frame %u outside a frame", (unsigned)h->id);
    else
      sw__cluster_drop(c, "strip for frame %u, which is not in flight (frames %u to %u are)",
                       (unsigned)h->id, (unsigned)cl->fl[0].fs.frame,
                       (unsigned)cl->fl[cl->nfl - 1].fs.frame);
    return;
  }
  /* Its speed is measured on the render time it reports, on its own
   * clock, with the CPU time and quota it reports (cengine_speed.c), not
   * on our wall time from its FRAME leaving or its previous strip
   * coming: that counts the link and the queues on both ends, which made
   * a worker with a core of its own look as if it got a third of one
   * (issue 11).  What our wall time has beyond its render is the time it
   * took to read the FRAME's bytes. */
  double now = sw_now_ms();
  double from = fmax(c->pw.start_ms, c->strip_ms);
  if (c->pw.start_ms > 0 && from == c->pw.start_ms)
    sw_policy_read_measured(&cl->pol, &c->pw, now - from - st->render_ms);
  c->strip_ms = now;
  double w0 = sw_cengine_warp_total_ms(cl->ce);
  int r = band != NULL ? sw_cengine_band(cl->ce, c->id, h->id, band, &d)
                       : sw_cengine_strip(cl->ce, c->id, h->id, st, &d);
  if (r < 0) {
    sw__cluster_drop(c, "bad %s [%u, %u) for frame %u: %s", band != NULL ? "band" : "strip",
                     st->v0, st->v1, (unsigned)h->id, d.msg);
    return;
  }
  /* Decoding and merging; the warp it did is the warp's. */
  double merge = sw_now_ms() - t0 - (sw_cengine_warp_total_ms(cl->ce) - w0);
  f->fs.merge_ms += merge;
  if (st->body == SW_STRIP_BODY_SHM)
    f->fs.strips_shm++;
  else
    f->fs.strips_tcp++;
  /* What inflating it cost against the link: its answers' level.  A BAND
   * too (its floats: the border rows and the runs' pixels): without its
   * figures a worker answering BANDs kept its own level, deflated on a
   * lab at 1 Gbit/s (README, issue 12).  A body in the ring crossed no
   * link. */
  if (st->body != SW_STRIP_BODY_SHM) {
    double raw = (double)(st->v1 - st->v0) * st->width * st->channels;
    if (band != NULL) {
      raw = (double)SW_BAND_BORDERS(st->v0, st->v1) * st->width * st->channels;
      for (uint32_t y = 0; y < band->y1 - band->y0; y++)
        raw += (double)(band->runs[y].x1 - band->runs[y].x0) * st->channels;
    }
    sw_cengine_strip_body(cl->ce, c->id, 4.0 * raw, (double)h->length, merge, st->render_ms,
                          st->body == SW_STRIP_BODY_ZLIB, (double)st->runs_bytes);
    if (c->msg_ms > 0 && t0 >= c->msg_ms)
      sw_cengine_strip_arrival(cl->ce, c->id, (double)h->length, t0 - c->msg_ms);
  }
  if (band != NULL)
    f->fs.band_warp_ms += band->warp_ms;
  f->fs.bytes_from += SW_PROTO_HEADER_SIZE + (uint64_t)h->length;
  int k = sw__cluster_rep(f, c);
  if (k >= 0)
    f->fs.w[k].bytes_from += SW_PROTO_HEADER_SIZE + (uint64_t)h->length;
  if (c->pw.pending > 0)
    sw_policy_strip_merged(&cl->pol, &c->pw, sw_now_ms(),
                           sw__expected(cl, c, st->v0, st->v1));
}

void
sw__cluster_on_message(sw_conn *io, sw_msg *mp)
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
      sw__cluster_drop(c, "no random nonce");
      break;
    }
    memcpy(c->nonce, ch.nonce, sizeof c->nonce);
    memcpy(c->worker_nonce, m.u.hello.nonce, sizeof c->worker_nonce);
    if (sw_proto_encode_challenge(&cl->out, 0, &ch, &d) != 0) {
      sw__cluster_drop(c, "%s", d.msg);
      break;
    }
    c->state = SW__CONN_AUTH;
    sw__cluster_send(c, &cl->out);
    break;
  }
  case SW_MSG_AUTH:
    if (sw_auth_check(m.u.auth.mac, cl->secret, strlen(cl->secret), SW_AUTH_WORKER,
                      c->worker_nonce, c->nonce) != 0) {
      fprintf(stderr, "cluster: refusing %s (%s): wrong answer to the challenge (not our secret)\n",
              sw__cluster_who(c), c->io.peer);
      if (sw_proto_encode_empty(&cl->out, SW_MSG_AUTH_FAIL, 0, &d) == 0)
        sw__cluster_send(c, &cl->out);
      sw__cluster_close_after_flush(c);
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
        sw__cluster_drop(c, "cannot send the scene: %s", d.msg[0] ? d.msg : sw_strerror(err));
        break;
      }
      c->state = SW__CONN_CALIBRATE;
      /* It proved the secret under a local child's name: that child's
       * strip ring is its (a stranger without the secret never gets here). */
      if (c->launch >= 0 && c->ring == NULL)
        c->ring = sw_launch_take_ring(&cl->ch, c->launch);
      sw_policy_arm(&c->pw, sw_now_ms(), SW_CLUSTER_CALIBRATE_MS);
      sw__cluster_send(c, &cl->out);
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
    if (cl->nfl > 0)
      sw__cluster_newest(cl)->fs.joined++;   /* it enters at the next submit */
    else
      sw__cluster_enter(cl, c);
    sw__cluster_note(cl, "worker %s (%s) joined; calibration %.0f samples/ms", sw__cluster_who(c), c->io.peer,
             c->calib_speed);
    break;
  }
  case SW_MSG_STRIP:
  case SW_MSG_BAND: {
    /* m is our copy: pointing its body into the ring leaves the caller's
     * (which it frees) as decoded. */
    sw_msg_strip *st = h->type == SW_MSG_BAND ? &m.u.band.strip : &m.u.strip;
    sw_msg_band *band = h->type == SW_MSG_BAND ? &m.u.band : NULL;
    uint64_t end = 0;
    if (st->body == SW_STRIP_BODY_SHM && sw__shm_body(c, st, band, &end) != 0)
      break;
    sw__on_strip(c, h, st, band, t0);
    /* Read or ignored, the ring's bytes are free again (the worker's next
     * body may go there); a ring freed by a drop in between is gone. */
    if (end > 0 && c->ring != NULL)
      sw_shmring_release(c->ring, end);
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
      int swapping = cl->nfl > 0 && sw_cengine_swapping(cl->ce);
      int was_off = sw_cengine_swap_off(cl->ce);
      int err = sw_cengine_swap_failed(cl->ce, &d);
      if (sw_cengine_swap_off(cl->ce) && !was_off)
        sw__cluster_note(cl, "worker %s cannot reach another worker (%s); %d frames in a row: the "
                     "coordinator composites m1 from now on", sw__cluster_who(c), m.u.error.text,
                 SW_CENGINE_SWAP_TRIES);
      else
        sw__cluster_note(cl, "worker %s cannot reach another worker (%s); the coordinator composites "
                     "this frame", sw__cluster_who(c), m.u.error.text);
      if (err != 0) {
        cl->frame_err = err;
        cl->frame_diag = d;
      }
      if (swapping)
        sw__cluster_swap_reset(cl);
      cl->need_dispatch = 1;
      break;
    }
    sw__cluster_drop(c, "worker reports error %d: %s", (int)m.u.error.code, m.u.error.text);
    break;
  case SW_MSG_BYE:
    sw__cluster_drop(c, "worker said BYE");
    break;
  default:
    /* sw_proto_conn_expect lets nothing else through from a worker. */
    sw__cluster_drop(c, "unexpected %s", sw_wire_type_name(h->type));
    break;
  }
  cl->t_msg = sw_now_ms();
  c->msg_ms = c->rx_ms;   /* the next one may begin in the bytes read last */
}

void
sw__cluster_on_received(sw_conn *io, size_t n)
{
  sw__conn *c = io->data;
  sw_cluster *cl = c->cl;
  cl->t_msg = sw_now_ms();
  sw_policy_heard(&c->pw, cl->t_msg);
  (void)n;   /* a frame's bytes are counted by its STRIPs */
  /* The next message begins in these bytes: its arrival time (the link
   * back, sw_cengine_strip_arrival) runs from here. */
  if (io->ps.ready || io->ps.hn == 0)
    c->msg_ms = cl->t_msg;
  c->rx_ms = cl->t_msg;
}
