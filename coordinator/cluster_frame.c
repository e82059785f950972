/* cluster_frame.c: the cluster's frames (see cluster_int.h): the loop that
 * runs one through the engine, and the ticks during it that judge every
 * connection (sw_policy_judge decides; this file drops, re-issues or gives
 * a binary swap up), send our heartbeats and discount our own stalls.
 */
#include "cluster_int.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- the timer: every deadline ---- */

/* A straggler: its strips' uncovered scanlines go to the others as well
 * (sw_cengine_reissue); it keeps its own, and the first copy wins. */
static void
sw__reissue(sw_cluster *cl, sw__conn *c, const char *why)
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
  /* The engine re-issued in the oldest frame where c had work left. */
  sw__flight *f = sw__cluster_flight(cl, sw_cengine_frame_id(cl->ce));
  if (f != NULL) {
    f->fs.reissued++;
    int k = sw__cluster_rep(f, c);
    if (k >= 0)
      f->fs.w[k].reissued = 1;
  }
  cl->need_dispatch = 1;
  sw__cluster_note(cl, "worker %s (%s) is a straggler: %s; %d scanline%s re-issued to the others",
                   sw__cluster_who(c), c->io.peer, why, r, r == 1 ? "" : "s");
}

/* Our HEARTBEAT to every authenticated worker (its echo, or its own ones,
 * keep it heard from; ours keep its peer timeout from firing, also while
 * it calibrates). */
static void
sw__heartbeats(sw_cluster *cl, double now)
{
  if (!(cl->o.heartbeat_ms > 0) || now < cl->next_hb)
    return;
  cl->next_hb = now + cl->o.heartbeat_ms;
  for (sw__conn *c = cl->conns; c != NULL; c = c->next) {
    if (c->state != SW__CONN_JOINED && c->state != SW__CONN_CALIBRATE)
      continue;
    sw_msg_heartbeat hb = { now, c->peer_time };
    sw_diag d = { "" };
    if (sw_proto_encode_heartbeat(&cl->out, 0, &hb, &d) != 0) {
      sw_msgbuf_clear(&cl->out);
      continue;
    }
    sw__cluster_send_counted(c, &cl->out, 0);
  }
}

/* A swap given up: the strips asked for are no longer awaited (a late one
 * is ignored), the new plan's FRAMEs arm new deadlines. */
void
sw__cluster_swap_reset(sw_cluster *cl)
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
void
sw__cluster_ticks_start(sw_cluster *cl)
{
  uv_timer_start(&cl->timer, sw__on_tick, SW__TICK_MS, SW__TICK_MS);
  if (cl->have_check)
    uv_check_start(&cl->check, sw__on_check);
}

void
sw__cluster_ticks_stop(sw_cluster *cl)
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
  int stuck = 0, swapping = cl->nfl > 0 && sw_cengine_swapping(cl->ce);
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
      sw__cluster_drop(c, "%s", act.why);
    else if (act.verb == SW_POLICY_STUCK)
      stuck = 1;
    else if (act.verb == SW_POLICY_REISSUE)
      sw__reissue(cl, c, act.why);
  }
  if (swapping && stuck && sw_cengine_swapping(cl->ce)) {
    sw_diag d = { "" };
    sw__cluster_note(cl, "frame %u: the binary swap is stuck with every worker answering; the "
                 "coordinator composites this frame", (unsigned)sw_cengine_frame_id(cl->ce));
    int err = sw_cengine_swap_abandon(cl->ce, &d);
    if (err && !cl->frame_err) {
      cl->frame_err = err;
      cl->frame_diag = d;
    }
  }
  if (swapping && !sw_cengine_swapping(cl->ce))
    sw__cluster_swap_reset(cl);
  sw_launch_reap_all(&cl->ch, 0);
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
    sw__cluster_drop(c, "cannot send the worker table: %s", d.msg);
    return -1;
  }
  c->peers_gen = cl->peers_gen;
  return 0;
}

void
sw__cluster_dispatch(sw_cluster *cl)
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
        sw__cluster_drop(c, "cannot plan its messages: %s", d.msg);
        break;
      }
      if (cl->out.n == n0)
        break;
    }
    if (c->state != SW__CONN_CLOSING)
      sw__cluster_send(c, &cl->out);
  }
}

sw__flight *
sw__cluster_flight(sw_cluster *cl, uint32_t id)
{
  for (int i = 0; i < cl->nfl; i++)
    if (cl->fl[i].fs.frame == id)
      return &cl->fl[i];
  return NULL;
}

sw__flight *
sw__cluster_newest(sw_cluster *cl)
{
  return cl->nfl > 0 ? &cl->fl[cl->nfl - 1] : NULL;
}

int
sw__cluster_rep(const sw__flight *f, const sw__conn *c)
{
  return c->id >= 0 && c->id < SW_CENGINE_MAX_WORKERS ? f->rep_of[c->id] : -1;
}

static int
sw__serial(sw_cluster *cl, sw__flight *f, sw_image **out, sw_diag *diag)
{
  if (cl->o.no_fallback)
    return sw_diag_set(diag, SW_ECANCELED, "cluster: no worker left for frame %u",
                       (unsigned)f->fs.frame);
  fprintf(stderr, "cluster: no worker left; the coordinator renders frame %u itself\n",
          (unsigned)f->fs.frame);
  f->fs.serial = 1;
  return sw_renderer_render(cl->r, &f->view, out, diag);
}

/* Per-worker figures from the engine's strips of the frame just finished
 * (selected), and the load imbalance. */
static void
sw__frame_report(sw_cluster *cl, sw__flight *f)
{
  sw_cluster_frame_stats *fs = &f->fs;
  int n = sw_cengine_strip_count(cl->ce);
  for (int i = 0; i < n; i++) {
    int v0, v1, owner;
    double ms;
    uint64_t samples;
    sw_cengine_strip_info(cl->ce, i, &v0, &v1, &owner, &ms, &samples);
    if (owner < 0 || owner >= SW_CENGINE_MAX_WORKERS || f->rep_of[owner] < 0)
      continue;
    sw_cluster_worker_stats *w = &fs->w[f->rep_of[owner]];
    int merged = sw_cengine_strip_merged(cl->ce, i);
    if (w->dropped || (merged == 0 && ms == 0))
      continue;
    w->strips++;
    w->rows += merged;
    w->render_ms += ms;
    w->cost += sw_cengine_strip_cost(cl->ce, i);
  }
  double max = 0, sum = 0, planned = sw_cengine_planned(cl->ce);
  int k = 0;
  int nrep = fs->nworkers < SW_CLUSTER_REPORT_MAX ? fs->nworkers : SW_CLUSTER_REPORT_MAX;
  for (int i = 0; i < nrep; i++) {
    sw_cluster_worker_stats *w = &fs->w[i];
    sw_cengine_speed_rec rec;
    if (sw_cengine_speed_record(cl->ce, w->id, &rec) == 0) {
      w->planned_share = planned > 0 ? rec.planned / planned : 0.0;
      w->speed = rec.speed;
      w->rate_cost = rec.cost;
      w->rate_ms = rec.ms;
      w->general = rec.general;
      w->quota = rec.quota;
    }
    w->link = sw_cengine_link(cl->ce, w->id);
    w->raw = sw_cengine_strips_asked_raw(cl->ce, w->id);
    if (fs->w[i].dropped)
      continue;
    max = fmax(max, fs->w[i].render_ms);
    sum += fs->w[i].render_ms;
    k++;
  }
  fs->imbalance = k > 0 && sum > 0 ? max / (sum / k) : 1.0;
}

void
sw_cluster_poll(sw_cluster *cl)
{
  /* The timer would not be due yet in a loop run that does not wait: the
   * heartbeats go from here. */
  sw__heartbeats(cl, sw_now_ms());
  sw__cluster_ticks_start(cl);
  uv_run(cl->loop, UV_RUN_NOWAIT);
  sw__cluster_ticks_stop(cl);
}

int
sw_cluster_in_flight(const sw_cluster *cl)
{
  return cl->nfl;
}

int
sw_cluster_depth(const sw_cluster *cl)
{
  return cl->depth;
}

int
sw_cluster_submit(sw_cluster *cl, const sw_view *view, sw_diag *diag)
{
  if (cl->nfl >= cl->depth)
    return sw_diag_set(diag, SW_EINVAL, "cluster: %d frames in flight already (the depth)",
                       cl->nfl);
  double t0 = sw_now_ms();
  sw__flight *f = &cl->fl[cl->nfl];
  memset(f, 0, sizeof *f);
  f->view = *view;
  f->t0 = t0;
  f->fs.frame = cl->pol.frame + 1;
  f->fs.axis = -1;
  for (int i = 0; i < SW_CENGINE_MAX_WORKERS; i++)
    f->rep_of[i] = -1;
  /* What happened since the last call: joins, and workers that went.  A
   * worker that joined enters the engine here, between two plans. */
  uv_run(cl->loop, UV_RUN_NOWAIT);
  sw_launch_reap_all(&cl->ch, 0);
  for (sw__conn *c = cl->conns; c != NULL; c = c->next)
    if (c->state == SW__CONN_JOINED && c->id < 0)
      sw__cluster_enter(cl, c);
  int err;
  /* The plan's own time: not the strips of earlier frames just merged,
   * nor any warping. */
  double p0 = sw_now_ms(), w0 = sw_cengine_warp_total_ms(cl->ce), c0 = sw_thread_cpu_ms();
  /* The policy's frame spans the frames the engine has in flight. */
  const int first = sw_cengine_in_flight(cl->ce) == 0;
  if (cl->nfl == 0)
    cl->frame_err = 0;
  if (sw_cengine_alive(cl->ce) > 0) {
    const uint64_t held = sw_cengine_shares_held(cl->ce);
    if ((err = sw_cengine_begin(cl->ce, view, f->fs.frame, diag)) != 0)
      return err;
    f->engine = 1;
    f->fs.shares_held = sw_cengine_shares_held(cl->ce) != held;
  }
  cl->pol.frame = f->fs.frame;
  cl->nfl++;
  if (!f->engine)
    return 0;   /* the coordinator renders it when it is collected */
  if (first)
    sw_policy_frame_begin(&cl->pol, sw_now_ms(), f->fs.frame);
  for (sw__conn *c = cl->conns; c != NULL; c = c->next) {
    if (first)
      sw_policy_worker_begin(&c->pw);
    if (c->state != SW__CONN_JOINED || c->id < 0)
      continue;
    if (f->fs.nworkers < SW_CLUSTER_REPORT_MAX) {
      int k = f->fs.nworkers;
      sw_cluster_worker_stats *w = &f->fs.w[k];
      snprintf(w->name, sizeof w->name, "%s", c->name);
      w->id = c->id;
      f->rep_of[c->id] = k;
    }
    f->fs.nworkers++;
    /* Its first frame was planned on the calibration; its strips' timings
     * replace that as they are (sw_partition_speed_update takes a first measurement
     * when the speed is 0).  m4 does not measure speeds: keep it. */
    if (c->pw.frames == 0 && cl->o.method != SW_PARTITION_M4) {
      c->first_speed = sw_cengine_speed(cl->ce, c->id);
      sw_cengine_set_speed(cl->ce, c->id, 0.0);
    }
    c->pw.frames++;
  }
  f->fs.swapped = sw_cengine_swapping(cl->ce);
  sw__cluster_dispatch(cl);
  const double warped = sw_cengine_warp_total_ms(cl->ce) - w0;
  f->fs.plan_ms = sw_now_ms() - p0 - warped;
  /* On the lab bed, whose workstations share the coordinator's cores, the
   * plan's wall time was 3-6x its CPU (README, issue 12). */
  f->fs.plan_cpu_ms = fmax(0.0, sw_thread_cpu_ms() - c0 - warped);
  sw__cluster_prefetch(cl);   /* behind the FRAMEs: the other axes' rows */
  if (cl->o.frame_hook != NULL)
    cl->o.frame_hook(cl->o.hook_arg, cl, f->fs.frame);
  return 0;
}

/* The frame collected leaves the pipeline: what its workers still owe of
 * it is owed late (their copies are ignored when they come). */
static void
sw__frame_leave(sw_cluster *cl, sw__flight *f)
{
  if (f->engine && sw_cengine_in_flight(cl->ce) > 0) {
    for (sw__conn *c = cl->conns; c != NULL; c = c->next) {
      if (c->id >= 0)
        sw_policy_worker_owe(&cl->pol, &c->pw, sw_cengine_owed(cl->ce, c->id), f->fs.frame);
      c->pw.reissued = 0;   /* once per frame */
    }
    for (int i = cl->nfl - 1; i >= 1; i--)
      if (cl->fl[i].engine)
        cl->pol.frame_t0 = cl->fl[i].t0;   /* the next the engine finishes */
  } else if (f->engine) {
    sw_policy_frame_end(&cl->pol);
    for (sw__conn *c = cl->conns; c != NULL; c = c->next)
      sw_policy_worker_end(&cl->pol, &c->pw, c->state == SW__CONN_JOINED);
  }
  cl->nfl--;
  memmove(cl->fl, cl->fl + 1, (size_t)cl->nfl * sizeof *cl->fl);
}

/* An error: every frame in flight is given up. */
static void
sw__abandon(sw_cluster *cl)
{
  sw_cengine_abandon(cl->ce);
  sw_policy_frame_end(&cl->pol);
  for (sw__conn *c = cl->conns; c != NULL; c = c->next)
    sw_policy_worker_end(&cl->pol, &c->pw, c->state == SW__CONN_JOINED);
  cl->nfl = 0;
  cl->frame_err = 0;
}

int
sw_cluster_collect(sw_cluster *cl, sw_image **out, sw_cluster_frame_stats *st, sw_diag *diag)
{
  if (cl->nfl == 0)
    return sw_diag_set(diag, SW_EINVAL, "cluster: no frame in flight to collect");
  sw__flight *f = &cl->fl[0];
  int err = 0, ready = 0;
  double t_wait = sw_now_ms();
  if (f->engine) {
    sw__cluster_ticks_start(cl);
    while (!cl->frame_err) {
      if (cl->need_dispatch)
        sw__cluster_dispatch(cl);
      if ((ready = sw_cengine_ready(cl->ce)) != 0 || sw_cengine_alive(cl->ce) == 0)
        break;
      uv_run(cl->loop, UV_RUN_ONCE);
    }
    sw__cluster_ticks_stop(cl);
  }
  f->fs.wait_ms = sw_now_ms() - t_wait;
  if (cl->frame_err) {
    err = sw_diag_set(diag, cl->frame_err, "%s", cl->frame_diag.msg);
    sw__abandon(cl);
    return err;
  }
  if (ready == 1) {
    double w0 = sw_now_ms();
    if ((err = sw_cengine_finish(cl->ce, out, diag)) != 0) {
      sw__abandon(cl);
      return err;
    }
    f->fs.warp_end_ms = sw_now_ms() - w0;
    f->fs.warp_ms = f->fs.warp_end_ms + sw_cengine_warp_ms(cl->ce);
    sw__frame_report(cl, f);
  } else {
    /* No worker left for it: the coordinator renders it. */
    if (f->engine)
      sw_cengine_skip(cl->ce);
    err = sw__serial(cl, f, out, diag);
  }
  f->fs.total_ms = sw_now_ms() - f->t0;
  if (f->fs.axis < 0) {
    sw_factor fa;
    if (sw_renderer_factor(cl->r, &f->view, &fa, NULL, NULL) == 0)
      f->fs.axis = fa.axis;
  }
  if (st != NULL)
    *st = f->fs;
  sw__frame_leave(cl, f);
  if (err)
    sw__abandon(cl);
  return err;
}

int
sw_cluster_render(sw_cluster *cl, const sw_view *view, sw_image **out,
                  sw_cluster_frame_stats *st, sw_diag *diag)
{
  if (cl->nfl > 0)
    return sw_diag_set(diag, SW_EINVAL, "cluster: %d frames in flight; collect them first",
                       cl->nfl);
  int err = sw_cluster_submit(cl, view, diag);
  return err ? err : sw_cluster_collect(cl, out, st, diag);
}
