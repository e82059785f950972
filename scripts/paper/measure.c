/* measure.c: the paper's experiments (Figures 7 and 8), measured with the
 * cluster's own engines, each worker's frame timed in isolation.
 *
 * This machine has two cores shared with other people's builds, so p worker
 * processes side by side would time the scheduler, not the method.  Here
 * the coordinator engine (sw_cengine.h) and p worker engines (sw_wengine.h),
 * one thread each, exchange the real wire messages through memory, one
 * engine running at a time: what each does in a frame is timed alone, as if
 * it had a machine to itself, and the bytes and messages on every link are
 * counted.  Times are the thread's CPU time (CLOCK_THREAD_CPUTIME_ID; every
 * engine here runs on the calling thread), so that the other processes on
 * this shared machine, which take the core away from us at random, do not
 * count: what is timed is what the work costs a core of its own.
 * scripts/paper/model.py combines these into frame times for a
 * network (per-byte and per-message costs) and fits the cost model.
 *
 * Per frame and per worker it records: the coordinator's plan (begin and
 * the messages), each worker's time to decode and handle what it was sent
 * (render_ms, the compositing of its strips as the worker reports it, is
 * part of that), m1's binary-swap rounds (each worker's handling of its
 * partners' halves), the coordinator's decoding and merging of the strips,
 * its finish (sw_cengine_finish: m1's partials without the swap and m2's
 * put "over" each other, then the warp: the warp column); bytes and
 * messages coordinator->worker,
 * worker->coordinator and worker->worker; the RLE cost and scanlines of each
 * worker's strips; and whether the image is the serial renderer's.
 *
 * --plan-only: for many workers (up to 256), only the partition: each
 * worker's cost and scanlines, with no rendering (the model's extrapolation
 * reads these); with --formulas FILE also, per view and p, the strip sizes
 * of the paper's formulas (1)-(7) as printed and of the exact equal-area
 * partition (tests/m4_paper.h), in scanlines of this view.
 *
 *   measure --volume F --tf T [--shade] --name NAME --methods m1,m4 --workers 1,2,4
 *           [--views 8] [--runs 3] [--size 256] FRAMES.tsv WORKERS.tsv
 *
 * Built by `make paper` against build/release's libraries.
 */
#include <math.h>
#include <stdio.h>
#include <time.h>
#include <stdlib.h>
#include <string.h>

#include "m4_paper.h"
#include "sw_cengine.h"
#include "sw_msgbuf.h"
#include "sw_now.h"
#include "sw_partition.h"
#include "sw_proto.h"
#include "sw_renderer.h"
#include "sw_tf.h"
#include "sw_volume.h"
#include "sw_wengine.h"
#include "sw_wire.h"

#define MAXW SW_CENGINE_MAX_WORKERS

static void
die(const char *what, const sw_diag *d)
{
  fprintf(stderr, "measure: %s: %s\n", what, d ? d->msg : "");
  exit(1);
}

/* CPU time of this thread, ms. */
static double
cpu_ms(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

/* The renderer's RLE cost of every scanline of a view (sw_partition_costs:
 * samples without early termination) into a grown buffer; m4's own strip
 * cost is its footprint area instead, so every method is costed alike here. */
static double *g_rle;
static size_t g_rle_cap;
static sw_slice_place *g_place;

static void
rle_costs(sw_renderer *r, const sw_view *v, sw_factor *f)
{
  sw_diag d = { "" };
  const sw_encoding *e;
  if (sw_renderer_factor(r, v, f, g_place, &d) != 0 ||
      sw_renderer_encoding(r, f->axis, &e, &d) != 0)
    die("factor", &d);
  if (sw_grow((void **)&g_rle, &g_rle_cap, (size_t)f->height, sizeof *g_rle) != 0)
    die("out of memory", NULL);
  sw_partition_costs(e, f, g_place, 1, g_rle);
}

/* Cost of strip i of the engine's frame: its scanlines' RLE cost for the
 * sheared methods, the engine's own (layers' or rows' samples) for m1, m2. */
static double
strip_rle_cost(const sw_cengine *ce, sw_partition_method m, int i, int v0, int v1)
{
  if (m == SW_PARTITION_M1 || m == SW_PARTITION_M2)
    return sw_cengine_strip_cost(ce, i);
  double c = 0;
  for (int v = v0; v < v1; v++)
    c += g_rle[v];
  return c;
}

/* m2: the RLE samples (non-transparent voxels, as the engine weighs its
 * cell rows) of rows [lo, hi) over every layer of the FRAME's axis; -1 for
 * a FRAME of another mode. */
static double
frame_rows_samples(sw_renderer *r, const sw_msg *m)
{
  if (m->h.type != SW_MSG_FRAME || m->u.frame.mode != SW_FRAME_ROWS)
    return -1.0;
  sw_diag d = { "" };
  const sw_encoding *e;
  if (sw_renderer_encoding(r, m->u.frame.axis, &e, &d) != 0)
    die("encoding", &d);
  const size_t nj = e->n[1];
  if (m->u.frame.hi > nj || m->u.frame.lo > m->u.frame.hi)
    die("a FRAME's rows outside the volume", NULL);
  double n = 0;
  for (size_t l = 0; l < e->layers; l++)
    for (size_t j = m->u.frame.lo; j < m->u.frame.hi; j++)
      n += (double)(e->rows[l * nj + j].ncols - e->rows[l * nj + j].nruns);
  return n;
}

typedef struct wstat {
  double handle_ms;    /* decoding and handling the coordinator's messages */
  double render_ms;    /* its strips' share of the FRAME's CPU time (below) */
  double strip_wall;   /* what its strips' STRIP messages report (wall) */
  double frame_cpu, frame_wall;   /* handling the FRAME: render + strips */
  double swap_ms;      /* handling the partners' halves (m1 binary swap) */
  double bytes_to, bytes_from, bytes_peer;
  int msgs_to, msgs_from, msgs_peer;
  double cost;         /* sw_cengine_strip_cost of its strips */
  int rows;            /* their scanlines (m1: of the region it sends back) */
  /* The RLE samples of the part of the volume it renders: m2's cell rows
   * over every layer (since issue 16 also its cost above; before, that was
   * its strip's scanline cost, which counts the other workers' rows that
   * project onto the same scanlines), the cost for the others; and the
   * samples it reported compositing (early termination cuts them), a
   * count the machine's load cannot change. */
  double own;
  double done;
} wstat;

typedef struct fstat {
  int axis, inter_w, inter_h, swapped, identical;
  double plan_ms, merge_ms, warp_ms, serial_ms;
  double max_diff;
  wstat w[MAXW];
} fstat;

/* Each worker's cost and strip scanlines (m1: its region's) in the current
 * frame, into f->w[k] for the worker of slot id[k]. */
static void
worker_costs(const sw_cengine *ce, sw_partition_method method, const int *id, int p, fstat *f)
{
  int ns = sw_cengine_strip_count(ce);
  for (int i = 0; i < ns; i++) {
    int v0, v1, owner;
    double ms;
    uint64_t samples;
    sw_cengine_strip_info(ce, i, &v0, &v1, &owner, &ms, &samples);
    for (int k = 0; k < p; k++)
      if (id[k] == owner) {
        f->w[k].cost += strip_rle_cost(ce, method, i, v0, v1);
        f->w[k].rows += v1 - v0;
      }
  }
}

/* The samples of a worker's own part of the volume (wstat.own). */
static double
own_samples(sw_partition_method m, const wstat *s)
{
  return m == SW_PARTITION_M2 ? s->own : s->cost;
}

/* m2 without workers (--plan-only): each worker's rows, from the FRAME the
 * engine would send it (its other messages are dropped). */
static void
plan_rows_samples(sw_cengine *ce, sw_renderer *coord, const int *id, int p, fstat *f)
{
  sw_diag d = { "" };
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  for (int k = 0; k < p; k++) {
    if (sw_cengine_messages(ce, id[k], &b, NULL, &d) != 0)
      die("messages", &d);
    for (size_t off = 0; off < b.n;) {
      sw_msg_header h;
      if (b.n - off < SW_PROTO_HEADER_SIZE || sw_wire_parse_header(b.p + off, &h, &d) != 0)
        die("message header", &d);
      if (h.type == SW_MSG_FRAME) {
        sw_msg m;
        memset(&m, 0, sizeof m);
        if (sw_proto_decode(&m, &h, b.p + off + SW_PROTO_HEADER_SIZE, &d) != 0)
          die("decode", &d);
        double own = frame_rows_samples(coord, &m);
        f->w[k].own += own > 0 ? own : 0;
        sw_proto_msg_free(&m);
      }
      off += SW_PROTO_HEADER_SIZE + h.length;
    }
    sw_msgbuf_clear(&b);
  }
  sw_msgbuf_free(&b);
}

typedef struct run {
  sw_renderer *coord;
  sw_partition_method method;
  sw_cengine *ce;
  sw_wengine *w[MAXW];
  int id[MAXW];
  int p;
  fstat *f;            /* the frame being recorded */
  double merge_ms;
  /* This frame's FRAME handling per worker, CPU and wall (warm-up too). */
  double fcpu[MAXW], fwall[MAXW];
} run;

static int
worker_of(const run *r, int id)
{
  for (int k = 0; k < r->p; k++)
    if (r->id[k] == id)
      return k;
  return -1;
}

/* Decodes every message of b and hands it to fn; empties b. */
static void
each_message(sw_msgbuf *b, void (*fn)(run *r, int k, sw_msg *m), run *r, int k)
{
  size_t off = 0;
  sw_diag d = { "" };
  while (off < b->n) {
    sw_msg_header h;
    if (b->n - off < SW_PROTO_HEADER_SIZE || sw_wire_parse_header(b->p + off, &h, &d) != 0)
      die("message header", &d);
    sw_msg m;
    memset(&m, 0, sizeof m);
    if (sw_proto_decode(&m, &h, b->p + off + SW_PROTO_HEADER_SIZE, &d) != 0)
      die("decode", &d);
    fn(r, k, &m);
    sw_proto_msg_free(&m);
    off += SW_PROTO_HEADER_SIZE + h.length;
  }
  sw_msgbuf_clear(b);
}

static int
count_messages(const sw_msgbuf *b)
{
  size_t off = 0;
  int n = 0;
  sw_diag d;
  while (off + SW_PROTO_HEADER_SIZE <= b->n) {
    sw_msg_header h;
    if (sw_wire_parse_header(b->p + off, &h, &d) != 0)
      die("message header", &d);
    off += SW_PROTO_HEADER_SIZE + h.length;
    n++;
  }
  return n;
}

static sw_msgbuf g_replies;   /* a worker's answers to what is being handled */

static void
to_worker(run *r, int k, sw_msg *m)
{
  sw_diag d = { "" };
  int frame = m->h.type == SW_MSG_FRAME;
  double own = frame_rows_samples(r->coord, m);
  if (r->f && own >= 0)
    r->f->w[k].own += own;
  double c0 = cpu_ms(), w0 = sw_now_ms();
  if (sw_wengine_handle(r->w[k], m, &g_replies, &d) != 0)
    die("worker", &d);
  if (frame) {
    r->fcpu[k] += cpu_ms() - c0;
    r->fwall[k] += sw_now_ms() - w0;
  }
}

static int g_done;

static void
to_coordinator(run *r, int k, sw_msg *m)
{
  sw_diag d = { "" };
  if (m->h.type != SW_MSG_STRIP)
    die("a worker answered with something other than a STRIP", NULL);
  if (r->f) {
    r->f->w[k].strip_wall += m->u.strip.render_ms;
    r->f->w[k].done += (double)m->u.strip.samples;
  }
  /* The engine takes each worker's speed from the render time its STRIP
   * reports, a wall time, which here includes the other processes that
   * took the core away.  A worker on a machine of its own would not see
   * them: scale it by the FRAME's CPU/wall ratio, so the speeds (and
   * weighted's shares) are what each would measure alone. */
  if (r->fwall[k] > 0 && r->fcpu[k] < r->fwall[k])
    m->u.strip.render_ms *= r->fcpu[k] / r->fwall[k];
  int rc = sw_cengine_strip(r->ce, r->id[k], m->h.id, &m->u.strip, &d);
  if (rc < 0)
    die("strip", &d);
  g_done |= rc;
}

/* The coordinator receives a worker's replies: decoding (inflating) and
 * merging are its merge time. */
static void
coordinator_takes(run *r, int k, sw_msgbuf *replies)
{
  if (r->f) {
    r->f->w[k].bytes_from += (double)replies->n;
    r->f->w[k].msgs_from += count_messages(replies);
  }
  double t0 = cpu_ms();
  each_message(replies, to_coordinator, r, k);
  r->merge_ms += cpu_ms() - t0;
}

/* m1's binary swap: every half a worker has for a partner is handed over,
 * and timed as the partner's, until none is left. */
static void
route_peers(run *r)
{
  sw_msgbuf msg, replies;
  sw_msgbuf_init(&msg);
  sw_msgbuf_init(&replies);
  sw_diag d = { "" };
  for (int moved = 1; moved;) {
    moved = 0;
    for (int j = 0; j < r->p; j++) {
      uint32_t dest;
      while (sw_wengine_peer_take(r->w[j], &dest, &msg)) {
        moved = 1;
        int k = worker_of(r, (int)dest);
        if (k < 0 || k == j)
          die("a peer message to nobody", NULL);
        if (r->f) {
          r->f->w[j].bytes_peer += (double)msg.n;
          r->f->w[j].msgs_peer++;
        }
        double t0 = cpu_ms();
        sw_msg_header h;
        if (sw_wire_parse_header(msg.p, &h, &d) != 0)
          die("peer header", &d);
        sw_msg m;
        memset(&m, 0, sizeof m);
        if (sw_proto_decode(&m, &h, msg.p + SW_PROTO_HEADER_SIZE, &d) != 0)
          die("peer decode", &d);
        if (sw_wengine_handle_peer(r->w[k], (uint32_t)r->id[j], &m, &replies, &d) != 0)
          die("peer", &d);
        sw_proto_msg_free(&m);
        if (r->f)
          r->f->w[k].swap_ms += cpu_ms() - t0;
        sw_msgbuf_clear(&msg);
        if (replies.n)
          coordinator_takes(r, k, &replies);
      }
    }
  }
  sw_msgbuf_free(&msg);
  sw_msgbuf_free(&replies);
}

static void
run_open(run *r, sw_renderer *coord, sw_partition_method method, int p, const sw_msgbuf *scene)
{
  memset(r, 0, sizeof *r);
  sw_diag d = { "" };
  r->coord = coord;
  r->method = method;
  r->p = p;
  if (sw_cengine_create(&r->ce, coord, method, NULL, &d) != 0)
    die("cengine", &d);
  for (int k = 0; k < p; k++) {
    if (sw_wengine_create(&r->w[k], 1, 1.0, &d) != 0)
      die("wengine", &d);
    r->id[k] = sw_cengine_add_worker(r->ce, 0.0);
    if (r->id[k] < 0)
      die("add worker", NULL);
    sw_msgbuf copy;
    sw_msgbuf_init(&copy);
    if (sw_msgbuf_reserve(&copy, scene->n) != 0)
      die("out of memory", NULL);
    memcpy(copy.p, scene->p, scene->n);
    copy.n = scene->n;
    each_message(&copy, to_worker, r, k);
    sw_msgbuf_free(&copy);
    sw_msgbuf_clear(&g_replies);
    /* Every worker can swap (m1 swaps when p is a power of two). */
    sw_cengine_set_can_swap(r->ce, r->id[k], 1);
    sw_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = SW_MSG_PEERS;
    m.u.peers.self = (uint32_t)r->id[k];
    if (sw_wengine_handle(r->w[k], &m, &g_replies, &d) != 0)
      die("peers", &d);
    sw_msgbuf_clear(&g_replies);
  }
}

static void
run_close(run *r)
{
  for (int k = 0; k < r->p; k++)
    sw_wengine_free(r->w[k]);
  sw_cengine_free(r->ce);
}

/* One frame; f (may be NULL: a warm-up frame) receives its figures. */
static void
run_frame(run *r, const sw_view *v, uint32_t id, fstat *f, sw_image **img)
{
  sw_diag d = { "" };
  r->f = f;
  r->merge_ms = 0;
  memset(r->fcpu, 0, sizeof r->fcpu);
  memset(r->fwall, 0, sizeof r->fwall);
  if (f)
    memset(f, 0, sizeof *f);
  sw_msgbuf to[MAXW];
  double t0 = cpu_ms();
  if (sw_cengine_begin(r->ce, v, id, &d) != 0)
    die("begin", &d);
  for (int k = 0; k < r->p; k++) {
    sw_msgbuf_init(&to[k]);
    if (sw_cengine_messages(r->ce, r->id[k], &to[k], NULL, &d) != 0)
      die("messages", &d);
  }
  double plan = cpu_ms() - t0;
  if (f) {
    sw_factor fac;
    rle_costs(r->coord, v, &fac);
    f->plan_ms = plan;
    f->swapped = sw_cengine_swapping(r->ce);
    worker_costs(r->ce, r->method, r->id, r->p, f);
  }
  g_done = 0;
  for (int k = 0; k < r->p; k++) {
    if (f) {
      f->w[k].bytes_to = (double)to[k].n;
      f->w[k].msgs_to = count_messages(&to[k]);
    }
    double w0 = cpu_ms();
    each_message(&to[k], to_worker, r, k);
    if (f)
      f->w[k].handle_ms = cpu_ms() - w0;
    sw_msgbuf_free(&to[k]);
    if (g_replies.n)
      coordinator_takes(r, k, &g_replies);
  }
  route_peers(r);
  /* The worker reports its strips' render time as wall time; their share
   * of the FRAME's wall time is their share of its CPU time.  (A swap's
   * STRIP reports the render of the partial.) */
  for (int k = 0; f && k < r->p; k++) {
    wstat *s = &f->w[k];
    s->frame_cpu = r->fcpu[k];
    s->frame_wall = r->fwall[k];
    double share = s->frame_wall > 0 ? s->strip_wall / s->frame_wall : 0;
    s->render_ms = s->frame_cpu * (share < 1 ? share : 1);
  }
  if (!g_done)
    die("the frame did not complete", NULL);
  t0 = cpu_ms();
  if (sw_cengine_finish(r->ce, img, &d) != 0)
    die("finish", &d);
  if (f) {
    f->warp_ms = cpu_ms() - t0;
    f->merge_ms = r->merge_ms;
  }
  r->f = NULL;
}

/* ---- Options ---- */

static int
parse_list(const char *s, int *out, int max)
{
  int n = 0;
  char *end;
  while (*s && n < max) {
    long v = strtol(s, &end, 10);
    if (end == s || v < 1 || v > MAXW)
      return -1;
    out[n++] = (int)v;
    s = *end == ',' ? end + 1 : end;
    if (*end != ',' && *end != '\0')
      return -1;
  }
  return n;
}

static void
usage(void)
{
  fputs("usage: measure --volume F --tf T [--shade] --name NAME --methods LIST --workers LIST\n"
        "               [--views N] [--runs R] [--size S] [--plan-only] FRAMES.tsv WORKERS.tsv\n",
        stderr);
  exit(2);
}

int
main(int argc, char **argv)
{
  const char *vol_path = NULL, *tf_spec = NULL, *name = "volume", *methods = "m1,m2,m3,m4,weighted";
  const char *outs[2] = { NULL, NULL };
  int nout = 0, shade = 0, views = 8, runs = 3, size = 256, plan_only = 0;
  const char *formulas = NULL;
  int plist[64], np = 0;
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    int more = i + 1 < argc;
    if (strcmp(a, "--volume") == 0 && more) vol_path = argv[++i];
    else if (strcmp(a, "--tf") == 0 && more) tf_spec = argv[++i];
    else if (strcmp(a, "--name") == 0 && more) name = argv[++i];
    else if (strcmp(a, "--methods") == 0 && more) methods = argv[++i];
    else if (strcmp(a, "--workers") == 0 && more) {
      if ((np = parse_list(argv[++i], plist, 64)) <= 0)
        usage();
    } else if (strcmp(a, "--views") == 0 && more) views = atoi(argv[++i]);
    else if (strcmp(a, "--runs") == 0 && more) runs = atoi(argv[++i]);
    else if (strcmp(a, "--size") == 0 && more) size = atoi(argv[++i]);
    else if (strcmp(a, "--shade") == 0) shade = 1;
    else if (strcmp(a, "--plan-only") == 0) plan_only = 1;
    else if (strcmp(a, "--formulas") == 0 && more) formulas = argv[++i];
    else if (a[0] != '-' && nout < 2) outs[nout++] = a;
    else usage();
  }
  if (!vol_path || !tf_spec || np == 0 || nout != 2 || views < 1 || views > 360 || runs < 1 ||
      runs > 15 || size < 16 || size > 4096)
    usage();
  FILE *ff = fopen(outs[0], "a"), *fw = fopen(outs[1], "a");
  FILE *fm = formulas ? fopen(formulas, "a") : NULL;
  if (!ff || !fw || (formulas && !fm)) {
    fprintf(stderr, "measure: cannot append to %s or %s\n", outs[0], outs[1]);
    return 1;
  }
  sw_diag d = { "" };
  sw_volume *vol;
  sw_tf *tf;
  if (sw_volume_load(&vol, vol_path, NULL, &d) != 0)
    die(vol_path, &d);
  if (sw_tf_from_spec(&tf, tf_spec, vol->vmin, vol->vmax, &d) != 0)
    die(tf_spec, &d);
  sw_render_opts ro = { .shade = shade, .threads = 1 };
  {
    size_t mx = vol->dims[0] > vol->dims[1] ? vol->dims[0] : vol->dims[1];
    mx = mx > vol->dims[2] ? mx : vol->dims[2];
    if ((g_place = calloc(mx, sizeof *g_place)) == NULL)
      die("out of memory", NULL);
  }
  sw_renderer *serial, *coord;
  if (sw_renderer_create(&serial, vol, tf, &ro, &d) != 0 ||
      sw_renderer_create(&coord, vol, tf, &ro, &d) != 0)
    die("renderer", &d);
  /* bench's orbit: azimuth 360 i / N, elevations 0, 30, 60, -30 cycled. */
  static const double elev[4] = { 0, 30, 60, -30 };
  sw_view *vs = calloc((size_t)views, sizeof *vs);
  for (int i = 0; i < views; i++)
    vs[i] = (sw_view){ .azimuth = 360.0 * i / views, .elevation = elev[i % 4], .width = size,
                       .height = size, .zoom = 1.0 };
  sw_image **ref = calloc((size_t)views, sizeof *ref);
  double *serial_ms = calloc((size_t)views, sizeof *serial_ms);
  /* Every axis encoded before anything is timed; the serial frames (one
   * thread) are the baseline, the median of `runs` each. */
  for (int i = 0; i < views; i++) {
    sw_factor fac;
    if (sw_renderer_factor(coord, &vs[i], &fac, NULL, &d) != 0 ||
        sw_renderer_prepare_axis(coord, fac.axis, &d) != 0 ||
        sw_renderer_prepare_axis(serial, fac.axis, &d) != 0)
      die("encode", &d);
  }
  if (!plan_only)
    for (int i = 0; i < views; i++) {
      double t[15];
      for (int k = 0; k < runs; k++) {
        double t0 = cpu_ms();
        if (sw_renderer_render(serial, &vs[i], &ref[i], &d) != 0)
          die("serial", &d);
        t[k] = cpu_ms() - t0;
      }
      for (int a = 1; a < runs; a++)   /* median by insertion sort */
        for (int b = a; b > 0 && t[b] < t[b - 1]; b--) {
          double x = t[b]; t[b] = t[b - 1]; t[b - 1] = x;
        }
      serial_ms[i] = t[runs / 2];
    }
  sw_msgbuf scene;
  sw_msgbuf_init(&scene);
  {
    sw_cengine *ce;
    if (sw_cengine_create(&ce, coord, SW_PARTITION_M4, NULL, &d) != 0 ||
        sw_cengine_scene(ce, &scene, &d) != 0)
      die("scene", &d);
    sw_cengine_free(ce);
  }
  sw_msgbuf_init(&g_replies);
  fstat *fs = malloc((size_t)(runs > 1 ? runs : 1) * sizeof *fs);
  sw_image *img = NULL;
  char mlist[256];
  snprintf(mlist, sizeof mlist, "%s", methods);
  for (char *save = NULL, *mn = strtok_r(mlist, ",", &save); mn; mn = strtok_r(NULL, ",", &save)) {
    sw_partition_method method = sw_partition_method_from_name(mn);
    if (method == SW_PARTITION_UNKNOWN) {
      fprintf(stderr, "measure: unknown method '%s'\n", mn);
      return 2;
    }
    for (int pi = 0; pi < np; pi++) {
      int p = plist[pi];
      run r;
      uint32_t id = 1;
      if (plan_only) {
        /* The partition only, for each view: a fresh engine each time, no
         * worker answers. */
        for (int i = 0; i < views; i++) {
          sw_cengine *ce;
          if (sw_cengine_create(&ce, coord, method, NULL, &d) != 0)
            die("cengine", &d);
          int ids[MAXW];
          for (int k = 0; k < p; k++) {
            ids[k] = sw_cengine_add_worker(ce, 0.0);
            sw_cengine_set_can_swap(ce, ids[k], 1);
          }
          if (sw_cengine_begin(ce, &vs[i], 1, &d) != 0)
            die("begin", &d);
          fstat *f = &fs[0];
          memset(f, 0, sizeof *f);
          sw_factor fac;
          rle_costs(coord, &vs[i], &fac);
          worker_costs(ce, method, ids, p, f);
          if (method == SW_PARTITION_M2)
            plan_rows_samples(ce, coord, ids, p, f);
          for (int k = 0; k < p; k++)
            fprintf(fw, "%s\t%s\t%d\t%d\t%d\t%d\t%.0f\t%d\t%d\t%.0f\tplan\n", name, mn, p, i,
                    fac.axis, k, f->w[k].cost, f->w[k].rows, sw_cengine_swapping(ce),
                    own_samples(method, &f->w[k]));
          fprintf(ff, "%s\t%s\t%d\t%d\t%d\t%d\t%d\t%d\tplan\n", name, mn, p, i, fac.axis,
                  fac.width, fac.height, sw_cengine_swapping(ce));
          if (fm && method == SW_PARTITION_M4) {
            /* The paper's sizes and the exact ones: end strip, the next,
             * the middle one (strip order), scanlines; "nan" where the
             * printed formulas are undefined. */
            double n, t, ex[MAXW], pa[MAXW];
            sw_m4_params(&fac, &n, &t);
            sw_m4_exact_sizes(ex, p, n, fabs(t));
            int perr = sw_m4_paper_sizes(pa, p, n, fabs(t));
            int mid = p / 2, nx = p > 2 ? 1 : 0;
            fprintf(fm, "%s\t%d\t%d\t%d\t%.6f\t%.3f\t%.3f\t%.3f\t%.3f\t%.3f\t%.3f\t%.3f\n",
                    name, p, i, sw_m4_paper_case(p, fabs(t)), fabs(t), n, ex[0], ex[nx], ex[mid],
                    perr ? NAN : pa[0], perr ? NAN : pa[nx], perr ? NAN : pa[mid]);
          }
          sw_cengine_free(ce);
        }
        continue;
      }
      run_open(&r, coord, method, p, &scene);
      /* Warm-up: the whole orbit once, so every worker holds the rows of
       * every view (the paper distributes the volume before timing). */
      for (int i = 0; i < views; i++)
        run_frame(&r, &vs[i], id++, NULL, &img);
      for (int i = 0; i < views; i++) {
        for (int k = 0; k < runs; k++)
          run_frame(&r, &vs[i], id++, &fs[k], &img);
        /* Images: the sheared methods must be the serial image bit for
         * bit; m1/m2 partials within what early termination allows. */
        size_t npx = (size_t)img->width * img->height * img->channels;
        double md = 0;
        for (size_t q = 0; q < npx; q++)
          md = fmax(md, fabs((double)img->px[q] - (double)ref[i]->px[q]));
        sw_factor fac;
        if (sw_renderer_factor(coord, &vs[i], &fac, NULL, &d) != 0)
          die("factor", &d);
        /* The median run of each frame, by its critical path. */
        double key[15];
        for (int k = 0; k < runs; k++) {
          double mx = 0;
          for (int w = 0; w < p; w++)
            mx = fmax(mx, fs[k].w[w].handle_ms + fs[k].w[w].swap_ms);
          key[k] = fs[k].plan_ms + mx + fs[k].merge_ms + fs[k].warp_ms;
        }
        int order[15];
        for (int k = 0; k < runs; k++)
          order[k] = k;
        for (int a = 1; a < runs; a++)
          for (int b = a; b > 0 && key[order[b]] < key[order[b - 1]]; b--) {
            int x = order[b]; order[b] = order[b - 1]; order[b - 1] = x;
          }
        fstat *f = &fs[order[runs / 2]];
        fprintf(ff, "%s\t%s\t%d\t%d\t%d\t%d\t%d\t%d\t%.4f\t%.4f\t%.4f\t%.4f\t%d\t%.3g\n", name,
                mn, p, i, fac.axis, fac.width, fac.height, f->swapped, f->plan_ms, f->merge_ms,
                f->warp_ms, serial_ms[i], md == 0, md);
        for (int w = 0; w < p; w++) {
          const wstat *s = &f->w[w];
          fprintf(fw, "%s\t%s\t%d\t%d\t%d\t%d\t%.0f\t%d\t%d\t%.4f\t%.4f\t%.4f\t%.0f\t%.0f\t%.0f"
                  "\t%d\t%d\t%d\t%.0f\t%.0f\n", name, mn, p, i, fac.axis, w, s->cost, s->rows,
                  f->swapped, s->handle_ms, s->render_ms, s->swap_ms, s->bytes_to, s->bytes_from,
                  s->bytes_peer, s->msgs_to, s->msgs_from, s->msgs_peer, own_samples(method, s),
                  s->done);
        }
      }
      run_close(&r);
      fprintf(stderr, "measure: %s %s p=%d done\n", name, mn, p);
    }
  }
  fclose(ff);
  fclose(fw);
  if (fm)
    fclose(fm);
  free(fs);
  sw_image_free(img);
  for (int i = 0; i < views; i++)
    sw_image_free(ref[i]);
  free(ref);
  free(serial_ms);
  free(vs);
  sw_msgbuf_free(&scene);
  sw_msgbuf_free(&g_replies);
  free(g_rle);
  free(g_place);
  sw_renderer_free(serial);
  sw_renderer_free(coord);
  sw_tf_free(tf);
  sw_volume_free(vol);
  return 0;
}
