/* test_cluster_mem.c: the cluster's frame logic without sockets.  The
 * coordinator engine and worker engines exchange real wire messages through
 * memory; every image must equal the serial renderer's bit for bit, with
 * any number of workers, through a lost worker, and an orbit must resend
 * only the rows a new view adds. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sw_band.h"
#include "sw_cengine.h"
#include "sw_clip.h"
#include "sw_orient.h"
#include "sw_test.h"
#include "sw_wengine.h"
#include "sw_rowz.h"

typedef struct {
  sw_volume *vol;
  sw_tf *tf;
  sw_renderer *serial, *coord;
  sw_cengine *ce;
  sw_wengine *w[8];
  int id[8];
  int nw;
  size_t bytes;
  size_t rows_raw;   /* inflated bytes of every ROWS a worker was sent */
  size_t prefetch;   /* cluster_frame: each worker's rows ahead of need, per frame */
  int drops;         /* DROP_ROWS the workers were sent */
  int strips, bands; /* STRIPs and BANDs the coordinator was sent */
} cluster;

/* When set, the workers warp their bands (sw_cengine_opts.bands; test_bands). */
static int g_bands;

/* A worker's answer (STRIP or BAND) to the coordinator engine. */
static int
engine_answer(cluster *c, int k, sw_msg *m, sw_diag *d)
{
  if (m->h.type == SW_MSG_BAND) {
    c->bands++;
    return sw_cengine_band(c->ce, c->id[k], m->h.id, &m->u.band, d);
  }
  assert_int_equal(m->h.type, SW_MSG_STRIP);
  c->strips++;
  return sw_cengine_strip(c->ce, c->id[k], m->h.id, &m->u.strip, d);
}

/* Calls fn on every message in b (decoded), then empties b. */
static void
each_message(sw_msgbuf *b, void (*fn)(void *ctx, sw_msg *m), void *ctx)
{
  size_t off = 0;
  sw_diag d = { "" };
  while (off < b->n) {
    sw_msg_header h;
    assert_true(b->n - off >= SW_PROTO_HEADER_SIZE);
    if (sw_wire_parse_header(b->p + off, &h, &d) != 0)
      fail_msg("header: %s", d.msg);
    sw_msg m;
    memset(&m, 0, sizeof m);
    if (sw_proto_decode(&m, &h, b->p + off + SW_PROTO_HEADER_SIZE, &d) != 0)
      fail_msg("decode %s: %s", sw_wire_type_name(h.type), d.msg);
    fn(ctx, &m);
    sw_proto_msg_free(&m);
    off += SW_PROTO_HEADER_SIZE + h.length;
  }
  sw_msgbuf_clear(b);
}

typedef struct {
  cluster *c;
  int k;        /* worker index */
  int done;
  sw_msgbuf *replies;
} deliver_ctx;

/* When set (test_partial_steady), every STRIP's render time is replaced by
 * a clock on which all workers are equal: its FRAME's work (the samples of
 * its layers or cell rows without early termination) at g_rate samples a
 * ms.  The FRAME each worker was last sent is kept (g_frame). */
static double g_rate;
static sw_msg_frame g_frame[8];
/* With g_rate: worker k's clock runs g_skew[k] times slower (0: 1). */
static double g_skew[8];

/* The samples FRAME fm asks for, as the partitions divide them: m1 the
 * layers' (sw_partition_layer_costs), m2 the non-transparent voxels of its
 * cell rows over every layer. */
static double
frame_work(cluster *c, const sw_msg_frame *fm)
{
  sw_diag d = { "" };
  const sw_volume *vol = sw_renderer_volume(c->coord);
  sw_slice_place *place = calloc(vol->dims[0] + vol->dims[1] + vol->dims[2] + 2, sizeof *place);
  assert_non_null(place);
  sw_factor f;
  const sw_encoding *e = NULL;
  assert_int_equal(sw_renderer_factor(c->coord, &fm->view, &f, place, &d), 0);
  assert_int_equal(sw_renderer_encoding(c->coord, f.axis, &e, &d), 0);
  double work = 0.0;
  if (fm->mode == SW_FRAME_ROWS) {
    for (size_t l = 0; l < e->layers; l++)
      for (uint32_t j = fm->lo; j < fm->hi; j++)
        work += (double)(e->rows[l * e->n[1] + j].ncols - e->rows[l * e->n[1] + j].nruns);
  } else {
    double *lc = calloc(e->layers, sizeof *lc);
    assert_non_null(lc);
    sw_partition_layer_costs(e, &f, place, sw_renderer_opts(c->coord)->substeps, lc);
    for (uint32_t l = fm->lo; l < fm->hi; l++)
      work += lc[l];
    free(lc);
  }
  free(place);
  return work;
}

static void
to_worker(void *ctx, sw_msg *m)
{
  deliver_ctx *dc = ctx;
  sw_diag d = { "" };
  if (m->h.type == SW_MSG_FRAME) {
    g_frame[dc->k] = m->u.frame;
    g_frame[dc->k].strips = NULL;   /* freed with the message */
    g_frame[dc->k].ranks = NULL;
  }
  if (m->h.type == SW_MSG_ROWS)
    dc->c->rows_raw += m->u.rows.body_len;
  dc->c->drops += m->h.type == SW_MSG_DROP_ROWS;
  if (sw_wengine_handle(dc->c->w[dc->k], m, dc->replies, &d) != 0)
    fail_msg("worker %d: %s", dc->k, d.msg);
}

/* STRIPs the coordinator was sent with their body raw (exactly its floats
 * after the fixed 48 bytes, protocol 6, or run-coded, protocol 7: no zlib
 * stream), stored (a zlib stream no shorter than its floats) and deflated
 * (test_strips_by_link). */
static int g_raw, g_stored, g_deflated;

static void
to_coordinator(void *ctx, sw_msg *m)
{
  deliver_ctx *dc = ctx;
  sw_diag d = { "" };
  if (m->h.type == SW_MSG_STRIP) {
    const sw_msg_strip *st = &m->u.strip;
    size_t raw = sizeof(float) * st->width * (size_t)st->channels * (st->v1 - st->v0);
    if (st->body == SW_STRIP_BODY_RAW || st->body == SW_STRIP_BODY_RUNS)
      g_raw++;
    else if (m->h.length >= raw)
      g_stored++;
    else
      g_deflated++;
  }
  if (g_rate > 0 && m->h.type == SW_MSG_STRIP) {
    m->u.strip.render_ms = frame_work(dc->c, &g_frame[dc->k]) / g_rate *
                           (g_skew[dc->k] > 0 ? g_skew[dc->k] : 1.0);
    m->u.strip.cpu_ms = m->u.strip.cpu_share = 0.0;
  }
  int r = engine_answer(dc->c, dc->k, m, &d);
  if (r < 0)
    fail_msg("strip: %s", d.msg);
  dc->done |= r;
}

/* When set, the cluster's phantom lies in an oblique, flipped patient frame,
 * and (g_cropped) is cut to a box (test_patient_frame). */
static int g_oriented, g_cropped;
/* When set, two clip planes cut the phantom (test_clip_planes). */
static int g_clipped;
/* When set, the transfer function is opaque enough for early termination
 * to stop most rays (test_partial_steady). */
static int g_opaque;
/* The engine's weighted cost in samples alone (sw_cengine_opts.cost_samples). */
static int g_cost_samples;
static int g_fixed_on;   /* sw_cengine_opts.fixed */
static int g_tau_on;     /* sw_cengine_opts.tau */

static void
cluster_init_cache(cluster *c, int nw, sw_partition_method method, int shade, int substeps,
                   const double *slow, double stop, size_t row_cache)
{
  memset(c, 0, sizeof *c);
  sw_diag d = { "" };
  assert_int_equal(sw_volume_phantom(&c->vol, 40, &d), 0);
  if (g_oriented) {
    double s = sin(0.4), co = cos(0.4), o[3] = { 0, 0, 0 };
    double axes[3][3] = { { co, 0, s }, { 0, -1.5, 0 }, { -s, 0, co } };
    assert_int_equal(sw_orient_set(c->vol, axes, o, &d), 0);
  }
  if (g_clipped) {
    static const double p0[3] = { 20, 19, 18 }, n0[3] = { 0.7, -0.2, 0.5 };
    static const double p1[3] = { 10, 30, 30 }, n1[3] = { 0.1, -1, -0.3 };
    assert_int_equal(sw_clip_add_mm(c->vol, p0, n0, &d), 0);
    assert_int_equal(sw_clip_add_mm(c->vol, p1, n1, &d), 0);
  }
  if (g_cropped) {
    size_t lo[3] = { 5, 8, 0 }, hi[3] = { 30, 35, 39 };
    sw_volume *cut = NULL;
    assert_int_equal(sw_volume_crop(&cut, c->vol, lo, hi, &d), 0);
    sw_volume_free(c->vol);
    c->vol = cut;
  }
  const char *t = g_opaque ? "0 0 0 0 0\n25 0.6 0.2 0.3 0.9\n255 0.9 1 1 1\n"
                           : "0 0 0 0 0\n30 0 0.2 0.3 0.9\n60 0.1 1 0.7 0.3\n255 0.6 1 1 1\n";
  assert_int_equal(sw_tf_parse(&c->tf, t, strlen(t), "t.tf", &d), 0);
  sw_render_opts o = { .shade = shade, .substeps = substeps, .supersample = 1.5, .threads = 2,
                       .stop_alpha = stop };
  assert_int_equal(sw_renderer_create(&c->serial, c->vol, c->tf, &o, &d), 0);
  assert_int_equal(sw_renderer_create(&c->coord, c->vol, c->tf, &o, &d), 0);
  sw_cengine_opts eo = { .row_cache = row_cache, .bands = g_bands, .cost_samples = g_cost_samples,
                         .fixed = g_fixed_on, .tau = g_tau_on };
  assert_int_equal(sw_cengine_create(&c->ce, c->coord, method, &eo, &d), 0);
  sw_msgbuf scene;
  sw_msgbuf_init(&scene);
  assert_int_equal(sw_cengine_scene(c->ce, &scene, &d), 0);
  c->nw = nw;
  for (int k = 0; k < nw; k++) {
    assert_int_equal(sw_wengine_create(&c->w[k], 1, slow ? slow[k] : 1.0, &d), 0);
    c->id[k] = sw_cengine_add_worker(c->ce, 0.0);
    assert_true(c->id[k] >= 0);
    sw_msgbuf copy;
    sw_msgbuf_init(&copy);
    assert_int_equal(sw_msgbuf_reserve(&copy, scene.n), 0);
    memcpy(copy.p, scene.p, scene.n);
    copy.n = scene.n;
    sw_msgbuf replies;
    sw_msgbuf_init(&replies);
    deliver_ctx dc = { c, k, 0, &replies };
    each_message(&copy, to_worker, &dc);
    sw_msgbuf_free(&copy);
    sw_msgbuf_free(&replies);
  }
  sw_msgbuf_free(&scene);
}

static void
cluster_init_stop(cluster *c, int nw, sw_partition_method method, int shade, int substeps,
                  const double *slow, double stop)
{
  cluster_init_cache(c, nw, method, shade, substeps, slow, stop, 0);
}

static void
cluster_init(cluster *c, int nw, sw_partition_method method, int shade, int substeps,
             const double *slow)
{
  cluster_init_stop(c, nw, method, shade, substeps, slow, 0.0);
}

static void
cluster_free(cluster *c)
{
  for (int k = 0; k < c->nw; k++)
    sw_wengine_free(c->w[k]);
  sw_cengine_free(c->ce);
  sw_renderer_free(c->serial);
  sw_renderer_free(c->coord);
  sw_tf_free(c->tf);
  sw_volume_free(c->vol);
}

/* m1's binary swap through memory: every message a worker has for another
 * goes to that worker (none to a lost one) until none is left; what the
 * swaps answer goes to the coordinator. */
static int
route_peers(cluster *c)
{
  int done = 0, moved = 1;
  sw_diag d = { "" };
  while (moved) {
    moved = 0;
    for (int j = 0; j < c->nw; j++) {
      if (c->w[j] == NULL)
        continue;
      sw_msgbuf msg;
      sw_msgbuf_init(&msg);
      uint32_t dest;
      while (sw_wengine_peer_take(c->w[j], &dest, &msg)) {
        moved = 1;
        int k = -1;
        for (int i = 0; i < c->nw; i++)
          if (c->id[i] == (int)dest)
            k = i;
        assert_true(k >= 0 && k != j);
        if (c->w[k] != NULL) {
          sw_msg_header h;
          assert_int_equal(sw_wire_parse_header(msg.p, &h, &d), 0);
          assert_int_equal(h.type, SW_MSG_STRIP);
          sw_msg m;
          memset(&m, 0, sizeof m);
          assert_int_equal(sw_proto_decode(&m, &h, msg.p + SW_PROTO_HEADER_SIZE, &d), 0);
          sw_msgbuf replies;
          sw_msgbuf_init(&replies);
          if (sw_wengine_handle_peer(c->w[k], (uint32_t)c->id[j], &m, &replies, &d) != 0)
            fail_msg("worker %d from %d: %s", k, j, d.msg);
          sw_proto_msg_free(&m);
          deliver_ctx dc = { c, k, 0, &replies };
          each_message(&replies, to_coordinator, &dc);
          done |= dc.done;
          sw_msgbuf_free(&replies);
        }
        sw_msgbuf_clear(&msg);
      }
      sw_msgbuf_free(&msg);
    }
  }
  return done;
}

/* Tells every worker its id (PEERS) and the engine that all can swap. */
static void
cluster_enable_swap(cluster *c)
{
  sw_diag d = { "" };
  for (int k = 0; k < c->nw; k++) {
    sw_cengine_set_can_swap(c->ce, c->id[k], 1);
    sw_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = SW_MSG_PEERS;
    m.u.peers.self = (uint32_t)c->id[k];
    sw_msgbuf replies;
    sw_msgbuf_init(&replies);
    assert_int_equal(sw_wengine_handle(c->w[k], &m, &replies, &d), 0);
    sw_msgbuf_free(&replies);
  }
}

/* One frame through the cluster; worker `lose` (or -1) disappears after it
 * got its messages and before it answered. */
static sw_image *
cluster_frame(cluster *c, const sw_view *v, uint32_t frame, int lose)
{
  sw_diag d = { "" };
  if (sw_cengine_begin(c->ce, v, frame, &d) != 0)
    fail_msg("begin: %s", d.msg);
  int done = 0, lost = 0;
  for (int round = 0; round < 4 && !done; round++) {
    for (int k = 0; k < c->nw && !done; k++) {
      if (c->w[k] == NULL)
        continue;
      sw_msgbuf to, replies;
      sw_msgbuf_init(&to);
      sw_msgbuf_init(&replies);
      if (sw_cengine_messages(c->ce, c->id[k], &to, &c->bytes, &d) != 0)
        fail_msg("messages: %s", d.msg);
      size_t ahead = 0;
      if (round == 0 && c->prefetch > 0 &&
          sw_cengine_prefetch(c->ce, c->id[k], c->prefetch, &to, &ahead, &d) != 0)
        fail_msg("prefetch: %s", d.msg);
      c->bytes += ahead;
      deliver_ctx dc = { c, k, 0, &replies };
      each_message(&to, to_worker, &dc);
      if (k == lose && !lost) {
        lost = 1;
        sw_wengine_free(c->w[k]);
        c->w[k] = NULL;
        assert_int_equal(sw_cengine_drop_worker(c->ce, c->id[k], &d), 0);
      } else {
        each_message(&replies, to_coordinator, &dc);
        done |= dc.done;
      }
      sw_msgbuf_free(&to);
      sw_msgbuf_free(&replies);
      done |= route_peers(c);
    }
  }
  assert_true(done);
  sw_image *img = NULL;
  assert_int_equal(sw_cengine_finish(c->ce, &img, &d), 0);
  return img;
}

static void
expect_serial(cluster *c, const sw_view *v, const sw_image *img)
{
  sw_image *ref = NULL;
  sw_diag d = { "" };
  assert_int_equal(sw_renderer_render(c->serial, v, &ref, &d), 0);
  assert_int_equal(ref->width * ref->height * ref->channels, img->width * img->height * img->channels);
  assert_memory_equal(ref->px, img->px,
                      sizeof(float) * (size_t)img->width * (size_t)img->height * (size_t)img->channels);
  sw_image_free(ref);
}

static void
test_bit_identical(void **state)
{
  (void)state;
  const int counts[] = { 1, 2, 3, 4, 5, 8 };
  const sw_partition_method methods[] = { SW_PARTITION_M3, SW_PARTITION_M4, SW_PARTITION_WEIGHTED };
  const double views[][2] = { { 30, 20 }, { 0, 0 }, { 135, -50 }, { 45, 90 } };
  for (size_t mi = 0; mi < 3; mi++) {
    for (size_t ci = 0; ci < 6; ci++) {
      cluster c;
      cluster_init(&c, counts[ci], methods[mi], ci % 2, ci == 5 ? 2 : 1, NULL);
      for (size_t vi = 0; vi < 4; vi++) {
        sw_view v = { views[vi][0], views[vi][1], 64, 48, 1.0 };
        sw_image *img = cluster_frame(&c, &v, (uint32_t)(vi + 1), -1);
        expect_serial(&c, &v, img);
        sw_image_free(img);
      }
      cluster_free(&c);
    }
  }
}

/* The patient frame and a crop reach the workers (the SCENE carries the
 * rotation and the crop's placement): every sheared method's frame is the
 * serial renderer's, bit for bit, and differs from the plain phantom's. */
static void
test_patient_frame(void **state)
{
  (void)state;
  const sw_partition_method methods[] = { SW_PARTITION_M3, SW_PARTITION_M4, SW_PARTITION_WEIGHTED };
  for (size_t mi = 0; mi < 6; mi++) {
    cluster c, plain;
    g_oriented = 1;
    g_cropped = mi >= 3;
    cluster_init(&c, 3, methods[mi % 3], (int)mi % 2, 1, NULL);
    g_oriented = g_cropped = 0;
    cluster_init(&plain, 1, methods[mi % 3], (int)mi % 2, 1, NULL);
    sw_view v = { 30, 20, 64, 48, 1.0 };
    sw_image *img = cluster_frame(&c, &v, 1, -1);
    expect_serial(&c, &v, img);
    sw_image *other = cluster_frame(&plain, &v, 1, -1);
    assert_true(memcmp(img->px, other->px, sizeof(float) * 64 * 48 * (size_t)img->channels) != 0);
    sw_image_free(other);
    sw_image_free(img);
    cluster_free(&plain);
    cluster_free(&c);
  }
}

/* Clip planes reach the workers (the SCENE carries them): the sheared
 * methods' frames are the serial renderer's bit for bit, m1 and m2's
 * within 1e-6 as always (their partial images are composited), with
 * shading, substeps and a crop, and they differ from the unclipped ones. */
static void
test_clip_planes(void **state)
{
  (void)state;
  const sw_partition_method methods[] = { SW_PARTITION_M3, SW_PARTITION_M4,
                                          SW_PARTITION_WEIGHTED, SW_PARTITION_M1,
                                          SW_PARTITION_M2 };
  const double views[][2] = { { 30, 20 }, { 100, -40 } };
  for (size_t mi = 0; mi < 10; mi++) {
    const int partial = mi % 5 >= 3;
    cluster c, plain;
    g_clipped = 1;
    g_cropped = mi >= 5;
    cluster_init_stop(&c, 3, methods[mi % 5], (int)mi % 2, mi == 7 ? 2 : 1, NULL,
                      partial ? 1.0 : 0.0);
    if (methods[mi % 5] == SW_PARTITION_M1)
      cluster_enable_swap(&c);
    g_clipped = g_cropped = 0;
    cluster_init_stop(&plain, 1, methods[mi % 5], (int)mi % 2, 1, NULL, partial ? 1.0 : 0.0);
    for (int vi = 0; vi < 2; vi++) {
      sw_view v = { views[vi][0], views[vi][1], 64, 48, 1.0 };
      sw_image *img = cluster_frame(&c, &v, (uint32_t)(1 + vi), -1);
      if (partial) {
        sw_image *ref = NULL;
        sw_diag d = { "" };
        assert_int_equal(sw_renderer_render(c.serial, &v, &ref, &d), 0);
        sw_test_expect_image(ref, img, 1e-6);
        sw_image_free(ref);
      } else {
        expect_serial(&c, &v, img);
      }
      double sum = 0;
      for (size_t i = 0; i < 64 * 48 * (size_t)img->channels; i++)
        sum += img->px[i];
      assert_true(sum > 1.0);   /* the planes leave something to see */
      sw_image *other = cluster_frame(&plain, &v, (uint32_t)(1 + vi), -1);
      assert_true(memcmp(img->px, other->px,
                         sizeof(float) * 64 * 48 * (size_t)img->channels) != 0);
      sw_image_free(other);
      sw_image_free(img);
    }
    cluster_free(&plain);
    cluster_free(&c);
  }
}

static void
test_lost_worker(void **state)
{
  (void)state;
  cluster c;
  cluster_init(&c, 4, SW_PARTITION_WEIGHTED, 1, 1, NULL);
  sw_view v = { 70, 10, 64, 64, 1.0 };
  sw_image *img = cluster_frame(&c, &v, 1, 2);
  expect_serial(&c, &v, img);
  sw_image_free(img);
  assert_int_equal(sw_cengine_alive(c.ce), 3);
  v.azimuth = 75;
  img = cluster_frame(&c, &v, 2, -1);
  expect_serial(&c, &v, img);
  sw_image_free(img);
  cluster_free(&c);
}

/* ---- The plan that costs what changes equals the full pass ---- */

/* What the test sees a worker hold, from the ROWS and DROP_ROWS it is sent
 * (axis by axis), and what its FRAMEs need by the full pass. */
typedef struct {
  cluster *c;
  int k;
  uint8_t *has[3];
  int framed;        /* a FRAME was seen in this batch */
  size_t sent_now;   /* rows of the frame's axis sent before its FRAME */
  size_t resent;     /* rows sent that it held already */
  sw_msgbuf *replies;
} plan_watch;

static double
sum_costs(const double *cost, int v0, int v1)
{
  double s = 0.0;
  for (int v = v0; v < v1; v++)
    s += cost[v];
  return s;
}

static void
plan_to_worker(void *ctx, sw_msg *m)
{
  plan_watch *pw = ctx;
  sw_diag d = { "" };
  if (m->h.type == SW_MSG_ROWS) {
    const sw_msg_rows *r = &m->u.rows;
    for (uint32_t i = 0; i < r->count; i++) {
      pw->resent += pw->has[r->axis][r->index[i]];
      pw->has[r->axis][r->index[i]] = 1;
    }
    if (!pw->framed)
      pw->sent_now += r->count;
  } else if (m->h.type == SW_MSG_DROP_ROWS) {
    pw->c->drops++;
    for (uint32_t i = 0; i < m->u.drop_rows.count; i++)
      pw->has[m->u.drop_rows.axis][m->u.drop_rows.index[i]] = 0;
  } else if (m->h.type == SW_MSG_FRAME) {
    /* Every row its strips read by the full pass is there, and the rows of
     * this axis sent with it were all needed. */
    const sw_msg_frame *fm = &m->u.frame;
    sw_factor f;
    const sw_volume *vol = sw_renderer_volume(pw->c->coord);
    sw_slice_place *place = calloc(vol->dims[0] + vol->dims[1] + vol->dims[2] + 2, sizeof *place);
    const sw_encoding *e = NULL;
    assert_int_equal(sw_renderer_factor(pw->c->coord, &fm->view, &f, place, &d), 0);
    assert_int_equal(sw_renderer_encoding(pw->c->coord, f.axis, &e, &d), 0);
    uint8_t *need = calloc(e->nrows, 1), *all = calloc(e->nrows, 1);
    size_t want = 0;
    for (uint32_t s = 0; s < fm->nstrips; s++) {
      sw_partition_rows_for_strip(e, &f, place, sw_renderer_opts(pw->c->coord)->substeps,
                                  (int)fm->strips[s].v0, (int)fm->strips[s].v1, need);
      for (size_t row = 0; row < e->nrows; row++)
        all[row] |= need[row];
    }
    for (size_t row = 0; row < e->nrows; row++) {
      want += all[row];
      if (all[row] && !pw->has[f.axis][row])
        fail_msg("worker %d, frame %u: row %zu of axis %d is needed (full pass) and was not sent",
                 pw->k, m->h.id, row, f.axis);
    }
    assert_true(pw->sent_now <= want);
    pw->framed = 1;
    free(need);
    free(all);
    free(place);
  }
  if (sw_wengine_handle(pw->c->w[pw->k], m, pw->replies, &d) != 0)
    fail_msg("worker %d: %s", pw->k, d.msg);
}

/* An orbit over all three axes through 3 workers of different speeds:
 * each frame's strips are the full pass's weighted split of the full
 * per-scanline costs at the speeds the engine planned with, each worker is
 * sent every row its strips read by the full pass and none it holds, and
 * the images are the serial renderer's; with a small row cache (drops)
 * and with rows ahead of need too. */
static void
test_plan_equals_full(void **state)
{
  (void)state;
  const double slow[] = { 1.0, 2.5, 1.0 };
  for (int run = 0; run < 3; run++) {
    cluster c;
    g_fixed_on = 1;   /* the split with the fixed parts the workers' strips give */
    cluster_init_cache(&c, 3, SW_PARTITION_WEIGHTED, run == 1, run == 2 ? 2 : 1, slow, 0.0,
                       run == 1 ? (size_t)40000 : 0);
    g_fixed_on = 0;
    c.prefetch = run == 2 ? (size_t)20000 : 0;
    plan_watch pw[3];
    for (int k = 0; k < 3; k++) {
      memset(&pw[k], 0, sizeof pw[k]);
      pw[k].c = &c;
      pw[k].k = k;
      for (int a = 0; a < 3; a++) {
        const sw_encoding *e = NULL;
        sw_diag d = { "" };
        assert_int_equal(sw_renderer_encoding(c.coord, a, &e, &d), 0);
        pw[k].has[a] = calloc(e->nrows, 1);
      }
    }
    const double el[] = { 0, 30, 60, -30, 80 };
    for (int i = 0; i < 20; i++) {
      sw_view v = { 360.0 * i / 20 + 3.0, el[i % 5], 64, 48, 1.0 };
      sw_diag d = { "" };
      sw_cengine_cost_settle(c.ce);   /* each axis's fit lands at its third frame */
      assert_int_equal(sw_cengine_begin(c.ce, &v, (uint32_t)(i + 1), &d), 0);
      /* The strips against the full pass. */
      sw_factor f;
      sw_slice_place place[128];
      const sw_encoding *e = NULL;
      assert_int_equal(sw_renderer_factor(c.coord, &v, &f, place, &d), 0);
      assert_int_equal(sw_renderer_encoding(c.coord, f.axis, &e, &d), 0);
      double *cost = calloc((size_t)f.height, sizeof *cost), speed[3], known = 0.0;
      /* The engine's cost (sw_cost.h): its coefficients as it measured them
       * (samples until its fit landed), on the same terms. */
      double *terms = calloc((size_t)SW_COST_TERMS * (size_t)f.height, sizeof *terms);
      assert_non_null(terms);
      sw_partition_cost_terms(e, &f, place, sw_renderer_opts(c.coord)->substeps, terms);
      sw_cost_model_apply(sw_cengine_cost_model(c.ce, f.axis), terms, f.height, cost);
      free(terms);
      int nknown = 0;
      for (int k = 0; k < 3; k++)
        if (sw_cengine_speed(c.ce, c.id[k]) > 0) {
          known += sw_cengine_speed(c.ce, c.id[k]);
          nknown++;
        }
      for (int k = 0; k < 3; k++) {
        double sp = sw_cengine_speed(c.ce, c.id[k]);
        speed[k] = sp > 0 ? sp : (nknown ? known / nknown : 1.0);
      }
      /* With each worker's fixed time per strip, the weights that give
       * equal finishing times (sw_partition_fixed_speeds: the speeds while
       * none is known). */
      double fixed[3], weight[3], prop[3];
      for (int k = 0; k < 3; k++)
        prop[k] = sw_cengine_split_speed(c.ce, c.id[k], speed[k], &fixed[k]);
      assert_int_equal(sw_partition_fixed_speeds(weight, prop, fixed, 3,
                                                 sum_costs(cost, 0, f.height)), 0);
      sw_strip parts[3];
      assert_int_equal(sw_partition_weighted(parts, 3, cost, f.height, weight), 0);
      int ns = 0;
      for (int k = 0; k < 3; k++) {
        if (parts[k].v1 <= parts[k].v0)
          continue;
        int v0, v1, owner;
        double ms;
        uint64_t samples;
        assert_true(ns < sw_cengine_strip_count(c.ce));
        sw_cengine_strip_info(c.ce, ns, &v0, &v1, &owner, &ms, &samples);
        if (v0 != parts[k].v0 || v1 != parts[k].v1 || owner != c.id[k])
          fail_msg("run %d view %d: strip %d is [%d, %d) of %d, the full pass [%d, %d) of %d", run,
                   i, ns, v0, v1, owner, parts[k].v0, parts[k].v1, c.id[k]);
        assert_true(sw_cengine_strip_cost(c.ce, ns) == sum_costs(cost, v0, v1));
        ns++;
      }
      assert_int_equal(ns, sw_cengine_strip_count(c.ce));
      free(cost);
      /* The messages, watched. */
      int done = 0;
      for (int k = 0; k < 3; k++) {
        sw_msgbuf to, replies;
        sw_msgbuf_init(&to);
        sw_msgbuf_init(&replies);
        assert_int_equal(sw_cengine_messages(c.ce, c.id[k], &to, &c.bytes, &d), 0);
        if (c.prefetch > 0)
          assert_int_equal(sw_cengine_prefetch(c.ce, c.id[k], c.prefetch, &to, NULL, &d), 0);
        pw[k].framed = 0;
        pw[k].sent_now = 0;
        pw[k].replies = &replies;
        each_message(&to, plan_to_worker, &pw[k]);
        deliver_ctx dc = { &c, k, 0, &replies };
        each_message(&replies, to_coordinator, &dc);
        done |= dc.done;
        sw_msgbuf_free(&to);
        sw_msgbuf_free(&replies);
      }
      assert_true(done);
      sw_image *img = NULL;
      assert_int_equal(sw_cengine_finish(c.ce, &img, &d), 0);
      expect_serial(&c, &v, img);
      sw_image_free(img);
    }
    for (int k = 0; k < 3; k++) {
      assert_int_equal(pw[k].resent, 0);
      for (int a = 0; a < 3; a++)
        free(pw[k].has[a]);
    }
    print_message("  run %d: %d drops, %zu bytes to the workers\n", run, c.drops, c.bytes);
    if (run == 1)
      assert_true(c.drops > 0);
    cluster_free(&c);
  }
}

/* After the first frame of an orbit in 1-degree steps, the rows sent per
 * frame are a small fraction of the first frame's. */
static void
test_orbit_resends_little(void **state)
{
  (void)state;
  cluster c;
  cluster_init(&c, 3, SW_PARTITION_WEIGHTED, 0, 1, NULL);
  sw_view v = { 20, 10, 64, 64, 1.0 };
  sw_image *img = cluster_frame(&c, &v, 1, -1);
  sw_image_free(img);
  size_t first = c.bytes, total = 0;
  for (int f = 2; f <= 11; f++) {
    c.bytes = 0;
    v.azimuth += 1.0;
    img = cluster_frame(&c, &v, (uint32_t)f, -1);
    expect_serial(&c, &v, img);
    sw_image_free(img);
    total += c.bytes;
  }
  print_message("  first frame %zu bytes, then %.0f bytes per frame (%.1f%%)\n", first,
                total / 10.0, 100.0 * total / 10.0 / (double)first);
  assert_true(total / 10.0 < 0.2 * (double)first);
  cluster_free(&c);
}

/* With one worker twice as slow, weighted strips carry work in proportion
 * to speed once the speeds are measured. */
static void
test_weighted_speeds(void **state)
{
  (void)state;
  const double slow[2] = { 1.0, 2.0 };
  cluster c;
  cluster_init(&c, 2, SW_PARTITION_WEIGHTED, 0, 1, slow);
  sw_cengine_set_speed(c.ce, c.id[0], 2.0);
  sw_cengine_set_speed(c.ce, c.id[1], 1.0);
  sw_view v = { 30, 20, 96, 96, 1.0 };
  sw_image *img = cluster_frame(&c, &v, 1, -1);
  sw_image_free(img);
  double cost[2] = { 0, 0 };
  for (int i = 0; i < sw_cengine_strip_count(c.ce); i++) {
    int v0, v1, owner;
    double ms;
    uint64_t samples;
    sw_cengine_strip_info(c.ce, i, &v0, &v1, &owner, &ms, &samples);
    cost[owner == c.id[0] ? 0 : 1] += sw_cengine_strip_cost(c.ce, i);
  }
  double share = cost[0] / (cost[0] + cost[1]);
  print_message("  fast worker's share of the work: %.3f (ideal 0.667)\n", share);
  assert_true(share > 0.667 * 0.9 && share < 0.667 * 1.1);
  cluster_free(&c);
}

/* m1 (slice partition) and m2 (volume partition): partial images composited
 * with "over" agree with the serial renderer to 1e-6 without early ray
 * termination.  m1 swaps among the workers for power-of-two counts (mi 0)
 * and is composited by the coordinator otherwise, or when the workers
 * cannot swap (mi 1); a worker lost in the middle of a swap (mi 3) has the
 * frame composited by the coordinator over the others. */
static void
test_partial_methods(void **state)
{
  (void)state;
  const int counts[] = { 1, 2, 3, 4, 5, 8 };
  const double views[][2] = { { 30, 20 }, { 0, 0 }, { 135, -50 }, { 250, 70 } };
  for (int mi = 0; mi < 4; mi++) {
    sw_partition_method method = mi == 2 ? SW_PARTITION_M2 : SW_PARTITION_M1;
    for (size_t ci = 0; ci < 6; ci++) {
      const int pow2 = (counts[ci] & (counts[ci] - 1)) == 0;
      if (mi == 3 && (!pow2 || counts[ci] == 1))
        continue;
      cluster c;
      cluster_init_stop(&c, counts[ci], method, ci % 2, ci == 5 ? 2 : 1, NULL, 1.0);
      if (mi == 0 || mi == 3)
        cluster_enable_swap(&c);
      double worst = 0.0;
      int swapped = 0;
      for (size_t vi = 0; vi < 4; vi++) {
        sw_view v = { views[vi][0], views[vi][1], 64, 48, 1.0 };
        sw_diag bd = { "" };
        /* Whether it swaps is decided at begin: look before the frame. */
        assert_int_equal(sw_cengine_begin(c.ce, &v, (uint32_t)(100 + vi), &bd), 0);
        swapped += sw_cengine_swapping(c.ce);
        sw_image *img = cluster_frame(&c, &v, (uint32_t)(200 + 10 * vi),
                                      mi == 3 && vi == 1 ? (int)(vi + ci) % counts[ci] : -1);
        sw_image *ref = NULL;
        sw_diag d = { "" };
        assert_int_equal(sw_renderer_render(c.serial, &v, &ref, &d), 0);
        sw_image_error e;
        assert_int_equal(sw_image_compare(img, ref, &e, &d), 0);
        for (int i = 0; i < img->width * img->height * img->channels; i++) {
          double diff = fabs((double)img->px[i] - (double)ref->px[i]);
          worst = diff > worst ? diff : worst;
        }
        sw_image_free(img);
        sw_image_free(ref);
      }
      static const char *const how[] = { "swapping", "coordinator", "", "loss mid-swap" };
      print_message("  %s (%s) with %d workers: largest difference %.2g, %d of 4 swapped\n",
                    sw_partition_method_name(method), how[mi], counts[ci], worst, swapped);
      assert_true(worst <= 1e-6);
      /* After the loss 2 workers leave 1 (which swaps alone), 4 and 8
       * leave 3 and 7 (which do not). */
      assert_int_equal(swapped, mi == 0 && pow2 ? 4 : mi == 3 ? (counts[ci] == 2 ? 4 : 2) : 0);
      cluster_free(&c);
    }
  }
}

/* m1 composited here: a lost worker's partial goes to the fastest worker,
 * which already has its own.  Both cover [0, height); they come back in the
 * order they were sent, own first, though the lost one's strip is earlier
 * in the list (found by the m1 soak: the two were composited in swapped
 * depth order, errors up to 0.3). */
static void
test_partial_reassigned(void **state)
{
  (void)state;
  for (int nw = 2; nw <= 4; nw++) {
    cluster c;
    cluster_init_stop(&c, nw, SW_PARTITION_M1, 0, 1, NULL, 1.0);
    for (int k = 0; k < nw; k++)
      sw_cengine_set_speed(c.ce, c.id[k], k == nw - 1 ? 4000.0 : 1000.0);
    sw_view v = { 30, 20, 64, 48, 1.0 };
    sw_diag d = { "" };
    assert_int_equal(sw_cengine_begin(c.ce, &v, 1, &d), 0);
    assert_int_equal(sw_cengine_swapping(c.ce), 0);
    /* Every worker gets its FRAME and renders; nothing is answered yet. */
    sw_msgbuf replies[4];
    for (int k = 0; k < nw; k++) {
      sw_msgbuf to;
      sw_msgbuf_init(&to);
      sw_msgbuf_init(&replies[k]);
      assert_int_equal(sw_cengine_messages(c.ce, c.id[k], &to, NULL, &d), 0);
      deliver_ctx dc = { &c, k, 0, &replies[k] };
      each_message(&to, to_worker, &dc);
      sw_msgbuf_free(&to);
    }
    /* Worker 0 is lost; its partial goes to the fastest, the last one. */
    sw_wengine_free(c.w[0]);
    c.w[0] = NULL;
    sw_msgbuf_free(&replies[0]);
    assert_int_equal(sw_cengine_drop_worker(c.ce, c.id[0], &d), 0);
    sw_msgbuf to;
    sw_msgbuf_init(&to);
    assert_int_equal(sw_cengine_messages(c.ce, c.id[nw - 1], &to, NULL, &d), 0);
    deliver_ctx dl = { &c, nw - 1, 0, &replies[nw - 1] };
    each_message(&to, to_worker, &dl);
    sw_msgbuf_free(&to);
    int done = 0;
    for (int k = 1; k < nw; k++) {
      deliver_ctx dc = { &c, k, 0, &replies[k] };
      each_message(&replies[k], to_coordinator, &dc);
      done |= dc.done;
      sw_msgbuf_free(&replies[k]);
    }
    assert_true(done);
    sw_image *img = NULL, *ref = NULL;
    assert_int_equal(sw_cengine_finish(c.ce, &img, &d), 0);
    assert_int_equal(sw_renderer_render(c.serial, &v, &ref, &d), 0);
    double worst = 0.0;
    for (int i = 0; i < img->width * img->height * img->channels; i++) {
      double e = fabs((double)img->px[i] - (double)ref->px[i]);
      worst = e > worst ? e : worst;
    }
    print_message("  %d workers, worker 0 lost, its partial to worker %d: largest difference %.2g\n",
                  nw, nw - 1, worst);
    assert_true(worst <= 1e-6);
    sw_image_free(img);
    sw_image_free(ref);
    cluster_free(&c);
  }
}

/* A worker whose share rounds to nothing leaves a gap in the compositing
 * order (found with calibration speeds on 8 workers): every partial behind
 * the gap must still be composited. */
static void
test_partial_empty_share(void **state)
{
  (void)state;
  for (int mi = 0; mi < 2; mi++) {
    cluster c;
    cluster_init_stop(&c, 8, mi ? SW_PARTITION_M2 : SW_PARTITION_M1, 1, 1, NULL, 1.0);
    const double sp[8] = { 169106, 178728, 12813, 172269, 172552, 178880, 102443, 171434 };
    for (int k = 0; k < 8; k++)
      sw_cengine_set_speed(c.ce, c.id[k], mi ? sp[k] : (k == 2 ? 1e-3 : sp[k]));
    sw_view v = { 30, 20, 64, 48, 1.0 };
    sw_image *img = cluster_frame(&c, &v, 1, -1);
    sw_image *ref = NULL;
    sw_diag d = { "" };
    assert_int_equal(sw_renderer_render(c.serial, &v, &ref, &d), 0);
    for (int i = 0; i < img->width * img->height * img->channels; i++)
      assert_true(fabs((double)img->px[i] - (double)ref->px[i]) <= 1e-6);
    sw_image_free(img);
    sw_image_free(ref);
    cluster_free(&c);
  }
}

/* A lost worker's partial goes to another; the frame still agrees. */
static void
test_partial_lost_worker(void **state)
{
  (void)state;
  cluster c;
  cluster_init_stop(&c, 4, SW_PARTITION_M2, 0, 1, NULL, 1.0);
  sw_view v = { 70, 10, 64, 64, 1.0 };
  sw_image *img = cluster_frame(&c, &v, 1, 1);
  sw_image *ref = NULL;
  sw_diag d = { "" };
  assert_int_equal(sw_renderer_render(c.serial, &v, &ref, &d), 0);
  for (int i = 0; i < img->width * img->height * img->channels; i++)
    assert_true(fabs((double)img->px[i] - (double)ref->px[i]) <= 1e-6);
  sw_image_free(img);
  sw_image_free(ref);
  cluster_free(&c);
}

/* m1 and m2 on 3-8 equal workers, a fixed view, early termination on: the
 * partition stays where the first frame put it and no rows are sent after
 * the first frame.  Each worker's speed is measured on the work the
 * partition gave it (issue 16); measured on the samples it reported
 * compositing (m1: early termination cuts some slabs far more than others)
 * or on the scanlines its block covers (m2: the blocks' projections
 * overlap), equal workers looked unequal and the boundaries moved every
 * frame (m1 at p = 8 on head big re-sent a median 1.2 MiB of rows a frame). */
static void
test_partial_steady(void **state)
{
  (void)state;
  const int counts[] = { 3, 4, 6, 8 };
  g_rate = 40000.0;
  g_opaque = 1;
  for (int mi = 0; mi < 2; mi++) {
    sw_partition_method method = mi ? SW_PARTITION_M2 : SW_PARTITION_M1;
    for (size_t ci = 0; ci < 4; ci++) {
      const int p = counts[ci];
      cluster c;
      cluster_init_stop(&c, p, method, 1, 1, NULL, 0.95);
      cluster_enable_swap(&c);
      sw_view v = { 30, 20, 64, 64, 1.0 };
      uint32_t lo[8][8], hi[8][8];
      size_t first = 0, later = 0;
      int moved = 0;
      const int frames = 8;
      for (int fi = 0; fi < frames; fi++) {
        c.rows_raw = 0;
        sw_image *img = cluster_frame(&c, &v, (uint32_t)(fi + 1), -1);
        sw_image_free(img);
        if (fi == 0)
          first = c.rows_raw;
        else
          later += c.rows_raw;
        int diff = 0;
        for (int k = 0; k < p; k++) {
          lo[fi][k] = g_frame[k].lo;
          hi[fi][k] = g_frame[k].hi;
          diff |= fi > 0 && (lo[fi][k] != lo[fi - 1][k] || hi[fi][k] != hi[fi - 1][k]);
        }
        moved += diff;
      }
      print_message("  %s on %d equal workers: %d of %d frames moved the partition; rows "
                    "%zu bytes in the first frame, %.0f a frame after\n",
                    sw_partition_method_name(method), p, moved, frames - 1, first,
                    (double)later / (frames - 1));
      assert_true(first > 0);
      assert_int_equal(moved, 0);
      assert_true(later == 0);
      cluster_free(&c);
    }
  }
  g_rate = 0.0;
  g_opaque = 0;
}

/* m1 and m2 on equal workers whose clocks differ a little (up to 6%, as a
 * planned sample costs more in one slab than another), the view turned
 * round the same principal axis and back: every worker keeps its layers
 * or cell rows from either side, and no row is sent after the first two
 * frames (issue 16: before, the speeds' own boundaries wandered and m1's
 * ranges went to the workers in ray order, so the view turned round gave
 * each end of the volume to another worker: head big m1 at p = 3 was sent
 * 60-720 KB of rows in 5 of 8 frames).  A worker twice as slow still gets
 * a smaller share, and then the partition settles. */
static void
test_partial_sticks(void **state)
{
  (void)state;
  g_rate = 40000.0;
  g_opaque = 1;
  const sw_view views[2] = { { 30, 20, 64, 64, 1.0 }, { 210, -20, 64, 64, 1.0 } };
  {
    sw_factor f[2];
    cluster c;
    cluster_init_stop(&c, 1, SW_PARTITION_M1, 1, 1, NULL, 0.95);
    sw_diag d = { "" };
    for (int i = 0; i < 2; i++)
      assert_int_equal(sw_renderer_factor(c.coord, &views[i], &f[i], NULL, &d), 0);
    assert_int_equal(f[0].axis, f[1].axis);   /* one axis, from either side */
    assert_true(f[0].k_step != f[1].k_step);
    cluster_free(&c);
  }
  for (int slow = 0; slow < 2; slow++)
    for (int mi = 0; mi < 2; mi++) {
      sw_partition_method method = mi ? SW_PARTITION_M2 : SW_PARTITION_M1;
      const int p = 4;
      for (int k = 0; k < p; k++)
        g_skew[k] = slow ? (k == 0 ? 2.0 : 1.0) : 1.0 + 0.02 * k;
      cluster c;
      cluster_init_stop(&c, p, method, 1, 1, NULL, 0.95);
      cluster_enable_swap(&c);
      const int frames = 12;
      size_t late = 0;
      uint32_t lo[2][8] = { { 0 } }, hi[2][8] = { { 0 } };
      int moved = 0;
      double work0 = 0, rest = 0;
      for (int fi = 0; fi < frames; fi++) {
        c.rows_raw = 0;
        sw_image *img = cluster_frame(&c, &views[fi % 2], (uint32_t)(fi + 1), -1);
        sw_image_free(img);
        late += fi >= (slow ? frames - 4 : 2) ? c.rows_raw : 0;
        for (int k = 0; k < p; k++) {
          moved += fi >= 2 && !slow && (g_frame[k].lo != lo[fi % 2][k] || g_frame[k].hi != hi[fi % 2][k]);
          lo[fi % 2][k] = g_frame[k].lo;
          hi[fi % 2][k] = g_frame[k].hi;
        }
        if (fi == frames - 1) {
          work0 = frame_work(&c, &g_frame[0]);
          for (int k = 1; k < p; k++)
            rest += frame_work(&c, &g_frame[k]) / (p - 1);
        }
      }
      print_message("  %s, %s: %d moves after the first two frames, %zu bytes of rows in the "
                    "last frames; worker 0's work %.2f of the others'\n",
                    sw_partition_method_name(method), slow ? "worker 0 twice as slow" : "clocks 0-6% apart",
                    moved, late, work0 / rest);
      assert_int_equal(moved, 0);
      assert_true(late == 0);
      if (slow)
        assert_true(work0 < 0.7 * rest);
      else
        assert_true(work0 > 0.8 * rest && work0 < 1.25 * rest);
      /* m1: the same layers from either side (a swap's FRAME carries them). */
      for (int k = 0; k < p && method == SW_PARTITION_M1 && !slow; k++)
        assert_true(lo[0][k] == lo[1][k] && hi[0][k] == hi[1][k]);
      cluster_free(&c);
    }
  memset(g_skew, 0, sizeof g_skew);
  g_rate = 0.0;
  g_opaque = 0;
}

/* Delivers worker k's messages now and keeps its replies in *replies. */
static void
send_to(cluster *c, int k, sw_msgbuf *replies)
{
  sw_diag d = { "" };
  sw_msgbuf to;
  sw_msgbuf_init(&to);
  if (sw_cengine_messages(c->ce, c->id[k], &to, &c->bytes, &d) != 0)
    fail_msg("messages: %s", d.msg);
  deliver_ctx dc = { c, k, 0, replies };
  each_message(&to, to_worker, &dc);
  sw_msgbuf_free(&to);
}

/* Hands worker k's replies to the coordinator; returns whether the frame
 * is complete (also when k had nothing to answer: under load the measured
 * speeds may leave a worker no piece of a re-issue). */
static int
answer(cluster *c, int k, sw_msgbuf *replies)
{
  deliver_ctx dc = { c, k, 0, NULL };
  each_message(replies, to_coordinator, &dc);
  return dc.done || sw_cengine_ready(c->ce) == 1;
}

/* Straggler re-issue: worker 0's strip is planned again over workers 1 and
 * 2 while worker 0 keeps it.  Whichever copy of each scanline comes first is
 * merged; the frame completes once every scanline is covered; the image is
 * the serial renderer's in every order: the original first, the pieces
 * first, a piece, then the original, then the other piece, and the
 * straggler lost after the re-issue. */
static void
test_reissue(void **state)
{
  (void)state;
  for (int order = 0; order < 4; order++) {
    cluster c;
    cluster_init(&c, 3, SW_PARTITION_WEIGHTED, 1, 1, NULL);
    sw_view v = { 40, 25, 64, 64, 1.0 };
    sw_image *img = cluster_frame(&c, &v, 1, -1);   /* speeds measured */
    sw_image_free(img);
    v.azimuth = 47;
    sw_diag d = { "" };
    assert_int_equal(sw_cengine_begin(c.ce, &v, 2, &d), 0);
    sw_msgbuf first[3], pieces[3];
    for (int k = 0; k < 3; k++) {
      sw_msgbuf_init(&first[k]);
      sw_msgbuf_init(&pieces[k]);
      send_to(&c, k, &first[k]);
    }
    int planned = sw_cengine_reissue(c.ce, c.id[0], &d);
    assert_true(planned > 0);
    assert_int_equal(sw_cengine_reissued(c.ce, c.id[0]), 1);
    assert_int_equal(sw_cengine_reissue(c.ce, c.id[0], &d), 0);   /* once */
    for (int k = 1; k < 3; k++)
      send_to(&c, k, &pieces[k]);
    assert_true(pieces[1].n > 0 || pieces[2].n > 0);
    int done = 0;
    switch (order) {
    case 0:   /* the original first: the pieces are ignored */
      assert_false(answer(&c, 0, &first[0]));
      assert_false(answer(&c, 1, &first[1]));
      done = answer(&c, 2, &first[2]);
      assert_true(done);
      assert_true(answer(&c, 1, &pieces[1]));
      assert_true(answer(&c, 2, &pieces[2]));
      break;
    case 1:   /* the pieces first: the original is ignored */
      assert_false(answer(&c, 1, &first[1]));
      assert_false(answer(&c, 2, &first[2]));
      assert_false(answer(&c, 1, &pieces[1]));
      done = answer(&c, 2, &pieces[2]);
      assert_true(done);
      assert_true(answer(&c, 0, &first[0]));
      break;
    case 2:   /* one piece, the original (partly covered), the other piece */
      assert_false(answer(&c, 1, &first[1]));
      assert_false(answer(&c, 2, &first[2]));
      assert_false(answer(&c, 1, &pieces[1]));
      done = answer(&c, 0, &first[0]);
      assert_true(done);
      assert_true(answer(&c, 2, &pieces[2]));
      break;
    default:  /* the straggler is lost after the re-issue: nothing is planned again */
      assert_int_equal(sw_cengine_drop_worker(c.ce, c.id[0], &d), 0);
      for (int k = 1; k < 3; k++) {
        sw_msgbuf to;
        sw_msgbuf_init(&to);
        assert_int_equal(sw_cengine_messages(c.ce, c.id[k], &to, NULL, &d), 0);
        assert_int_equal(to.n, 0);
        sw_msgbuf_free(&to);
      }
      assert_false(answer(&c, 1, &first[1]));
      assert_false(answer(&c, 2, &first[2]));
      assert_false(answer(&c, 1, &pieces[1]));
      done = answer(&c, 2, &pieces[2]);
      assert_true(done);
      break;
    }
    /* Every scanline merged exactly once. */
    int merged = 0;
    for (int i = 0; i < sw_cengine_strip_count(c.ce); i++)
      merged += sw_cengine_strip_merged(c.ce, i);
    img = NULL;
    assert_int_equal(sw_cengine_finish(c.ce, &img, &d), 0);
    sw_factor f;
    assert_int_equal(sw_renderer_factor(c.coord, &v, &f, NULL, &d), 0);
    assert_int_equal(merged, f.height);
    expect_serial(&c, &v, img);
    print_message("  order %d: %d scanlines re-issued, image identical\n", order, planned);
    sw_image_free(img);
    for (int k = 0; k < 3; k++) {
      sw_msgbuf_free(&first[k]);
      sw_msgbuf_free(&pieces[k]);
    }
    /* The next frame is whole again. */
    v.azimuth = 50;
    img = cluster_frame(&c, &v, 3, -1);
    expect_serial(&c, &v, img);
    sw_image_free(img);
    cluster_free(&c);
  }
}

/* A re-issue followed by a drop: pieces of pieces go to the workers left,
 * their messages encode and the frame completes with the serial image.
 * (Under ASan's timing the sockets test once gave a worker overlapping
 * ranges, which one FRAME cannot list; cengine now splits them over
 * several FRAMEs.  This in-memory sequence does not reproduce that one.) */
static void
test_reissue_then_drop(void **state)
{
  (void)state;
  cluster c;
  cluster_init(&c, 3, SW_PARTITION_WEIGHTED, 0, 1, NULL);
  sw_view v = { 40, 25, 64, 64, 1.0 };
  sw_image *img = cluster_frame(&c, &v, 1, -1);   /* speeds measured */
  sw_image_free(img);
  img = NULL;
  v.azimuth = 47;
  sw_diag d = { "" };
  assert_int_equal(sw_cengine_begin(c.ce, &v, 2, &d), 0);
  sw_msgbuf first[3];
  for (int k = 0; k < 3; k++) {
    sw_msgbuf_init(&first[k]);
    send_to(&c, k, &first[k]);
  }
  assert_true(sw_cengine_reissue(c.ce, c.id[0], &d) > 0);
  /* Worker 1 is lost before it sends anything: its strip and its pieces
   * of worker 0's go to the others, overlapping what they already have. */
  assert_int_equal(sw_cengine_drop_worker(c.ce, c.id[1], &d), 0);
  sw_wengine_free(c.w[1]);
  c.w[1] = NULL;
  sw_msgbuf more[3];
  for (int k = 0; k < 3; k++)
    sw_msgbuf_init(&more[k]);
  send_to(&c, 2, &more[2]);
  send_to(&c, 0, &more[0]);
  int done = answer(&c, 2, &first[2]);
  done |= answer(&c, 2, &more[2]);
  done |= answer(&c, 0, &first[0]);
  done |= answer(&c, 0, &more[0]);
  assert_true(done);
  assert_int_equal(sw_cengine_finish(c.ce, &img, &d), 0);
  expect_serial(&c, &v, img);
  sw_image_free(img);
  for (int k = 0; k < 3; k++) {
    sw_msgbuf_free(&first[k]);
    sw_msgbuf_free(&more[k]);
  }
  cluster_free(&c);
}

/* The coordinator's factorization of view v (place: its 64 slices) and the
 * encoding of its axis. */
static const sw_encoding *
coord_view(cluster *c, const sw_view *v, sw_factor *f, sw_slice_place *place)
{
  sw_diag d = { "" };
  const sw_encoding *e = NULL;
  assert_int_equal(sw_renderer_factor(c->coord, v, f, place, &d), 0);
  assert_int_equal(sw_renderer_encoding(c->coord, f->axis, &e, &d), 0);
  return e;
}

/* Bytes worker k's rows take in a ROWS body (12-byte header each) for the
 * strips it owns in the current frame of view v. */
static size_t
frame_need_bytes(cluster *c, int k, const sw_view *v)
{
  sw_factor f;
  sw_slice_place place[64];
  const sw_encoding *e = coord_view(c, v, &f, place);
  uint8_t *need = malloc(e->nrows), *all = calloc(e->nrows, 1);
  assert_true(need != NULL && all != NULL);
  for (int i = 0; i < sw_cengine_strip_count(c->ce); i++) {
    int v0, v1, owner;
    double ms;
    uint64_t samples;
    sw_cengine_strip_info(c->ce, i, &v0, &v1, &owner, &ms, &samples);
    if (owner != c->id[k])
      continue;
    sw_partition_rows_for_strip(e, &f, place, 1, v0, v1, need);
    for (size_t r = 0; r < e->nrows; r++)
      all[r] |= need[r];
  }
  size_t bytes = 0;
  for (size_t r = 0; r < e->nrows; r++)
    if (all[r])
      bytes += 12 + sw_encoding_row_bytes(&e->rows[r], e->depth);
  free(need);
  free(all);
  return bytes;
}

/* DROP_ROWS: over an orbit that crosses all three principal axes, a worker
 * holds what its strips need plus at most the cache (each cached row's
 * 12-byte header at most 3/4 of its bytes, and the store's dead bytes at
 * most a quarter of its live ones), while without a bound it keeps every
 * row it was ever sent; the images are the serial renderer's either way. */
static void
test_rows_bounded(void **state)
{
  (void)state;
  const size_t caches[] = { SIZE_MAX, 16 << 10, 1 };
  size_t peak[3] = { 0, 0, 0 }, need_peak = 0;
  for (int ci = 0; ci < 3; ci++) {
    cluster c;
    cluster_init_cache(&c, 2, SW_PARTITION_WEIGHTED, 1, 1, NULL, 0.0, caches[ci]);
    int axes[3] = { 0, 0, 0 };
    for (int fi = 0; fi < 36; fi++) {
      sw_view v = { 10.0 * fi, fi % 12 < 4 ? 65.0 : 15.0, 64, 64, 1.0 };
      sw_image *img = cluster_frame(&c, &v, (uint32_t)(fi + 1), -1);
      expect_serial(&c, &v, img);
      sw_image_free(img);
      axes[sw_renderer_stats(c.serial)->axis]++;
      for (int k = 0; k < c.nw; k++) {
        size_t held = sw_wengine_bytes_held(c.w[k]), need = frame_need_bytes(&c, k, &v);
        need_peak = need > need_peak ? need : need_peak;
        if (caches[ci] != SIZE_MAX) {
          double bound = 1.25 * ((double)need + 1.75 * (double)caches[ci]);
          if ((double)held > bound)
            fail_msg("cache %zu, frame %d, worker %d: %zu bytes held, bound %.0f", caches[ci],
                     fi, k, held, bound);
        }
        peak[ci] = held > peak[ci] ? held : peak[ci];
      }
    }
    assert_true(axes[0] > 0 && axes[1] > 0 && axes[2] > 0);
    print_message("  row cache %s: a worker held at most %zu bytes (views per axis x y z: %d %d %d)\n",
                  caches[ci] == SIZE_MAX ? "unbounded" : caches[ci] == 1 ? "none" : "16 KiB",
                  peak[ci], axes[0], axes[1], axes[2]);
    cluster_free(&c);
  }
  print_message("  a worker's strips needed at most %zu bytes in one frame\n", need_peak);
  assert_true(peak[1] < peak[0] / 2 && peak[2] < peak[0] / 2);
}

/* Fake strips: every strip of the current frame is sent, then those not
 * answered yet of owner only (-1: every owner) are answered with render_ms
 * = cost / truth[owner] (times noise for owner noisy) and zero pixels.
 * Returns 1 when the frame is complete. */
/* What the fake workers report of their CPU quota (sw_msg_strip's
 * cpu_share; 0: none, as before protocol 3), and whether their wall time
 * is the quota's or a strip that fit in one quota slice (g_burst 1: it
 * reports its CPU time as wall time, 1/share too fast; 2: its strips take
 * turns, one inside a slice, the next holding both stalls, as when a
 * stall falls in the render of every other strip). */
static double g_share[2], g_got[2] = { 1.0, 1.0 };   /* g_got: the core it gets, of its share */
static int g_burst, g_turn[2];
static double g_fixed[2];   /* ms every strip takes besides its cost over truth (issue 11) */

/* Workers 0 and 1's messages (their FRAMEs and ROWS), taken and dropped:
 * the fake workers need only their strips. */
static void
fake_send_frames(cluster *c)
{
  sw_diag d = { "" };
  sw_msgbuf out;
  sw_msgbuf_init(&out);
  for (int k = 0; k < 2; k++)
    assert_int_equal(sw_cengine_messages(c->ce, k, &out, NULL, &d), 0);
  sw_msgbuf_free(&out);
}

/* Strip m (its pixels zero) from worker owner for frame id: the engine's
 * answer (1: the frame is complete). */
static int
fake_send(cluster *c, int owner, uint32_t id, sw_msg_strip *m)
{
  sw_diag d = { "" };
  float *data = calloc((size_t)m->width * (size_t)(m->v1 - m->v0) * (size_t)m->channels,
                       sizeof *data);
  assert_non_null(data);
  m->data = data;
  int r = sw_cengine_strip(c->ce, owner, id, m, &d);
  free(data);
  m->data = NULL;
  if (r < 0)
    fail_msg("strip: %s", d.msg);
  return r;
}

static int
fake_answer(cluster *c, const sw_view *v, uint32_t id, const double *truth, double noise,
            int noisy, int only)
{
  sw_diag d = { "" };
  fake_send_frames(c);
  const int ch = sw_renderer_classifier(c->coord)->channels;
  sw_factor f;
  sw_slice_place place[64];
  assert_int_equal(sw_renderer_factor(c->coord, v, &f, place, &d), 0);
  int n = sw_cengine_strip_count(c->ce), done = 0;
  for (int i = 0; i < n; i++) {
    int v0, v1, owner;
    double ms;
    uint64_t samples;
    sw_cengine_strip_info(c->ce, i, &v0, &v1, &owner, &ms, &samples);
    if (owner < 0 || ms > 0 || (only >= 0 && owner != only))
      continue;
    double cost = sw_cengine_strip_cost(c->ce, i);
    sw_msg_strip m = { .v0 = (uint32_t)v0, .v1 = (uint32_t)v1, .width = (uint32_t)f.width,
                       .channels = ch,
                       .render_ms = (g_fixed[owner] + cost / truth[owner]) *
                                    (owner == noisy ? noise : 1.0),
                       .samples = (uint64_t)cost };
    if (g_share[owner] > 0) {
      m.cpu_ms = m.render_ms * g_share[owner] * g_got[owner];   /* truth: the speed it gets */
      m.cpu_share = g_share[owner];
      if (g_burst == 1 || (g_burst == 2 && g_turn[owner] == 0))
        m.render_ms = m.cpu_ms;
      else if (g_burst == 2)
        m.render_ms = 2.0 * m.render_ms - m.cpu_ms;
      g_turn[owner] ^= 1;
    }
    done |= fake_send(c, owner, id, &m);
  }
  return done;
}

static void
fake_frame_answer(cluster *c, const sw_view *v, uint32_t id, const double *truth, int only)
{
  (void)fake_answer(c, v, id, truth, 1.0, -1, only);
}

/* Workers 0 and 1's parts of the selected frame's planned cost. */
static void
planned_shares(cluster *c, double *share)
{
  double total = 0.0;
  share[0] = share[1] = 0.0;
  for (int i = 0; i < sw_cengine_strip_count(c->ce); i++) {
    int v0, v1, owner;
    double ms;
    uint64_t samples;
    sw_cengine_strip_info(c->ce, i, &v0, &v1, &owner, &ms, &samples);
    assert_true(owner == 0 || owner == 1);
    double cost = sw_cengine_strip_cost(c->ce, i);
    share[owner] += cost;
    total += cost;
  }
  share[0] /= total;
  share[1] /= total;
}

/* One frame over workers 0 and 1 with fake strips (fake_answer; skip's
 * are not answered and the frame is left open); share: each worker's part
 * of the frame's cost. */
static void
fake_frame(cluster *c, const sw_view *v, uint32_t id, const double *truth, int nids,
           double noise, int noisy, int skip, double *share)
{
  sw_diag d = { "" };
  assert_int_equal(sw_cengine_begin(c->ce, v, id, &d), 0);
  assert_true(nids == 2);
  planned_shares(c, share);
  int done = fake_answer(c, v, id, truth, noise, noisy, skip < 0 ? -1 : 1 - skip);
  if (skip < 0) {
    assert_true(done);
    sw_image *img = NULL;
    assert_int_equal(sw_cengine_finish(c->ce, &img, &d), 0);
    sw_image_free(img);
  }
}

/* An engine with workers 0 and 1 seeded equal (fake_frame answers them).
 * fake_frame's workers take a time proportional to their samples, so the
 * speed tests plan on samples: a fitted cost landing from its thread at a
 * frame the test cannot choose would move the shares they judge (seen in
 * CI: 0.37 for 0.2).  `fitted` keeps the engine's fitted cost. */
static void
cluster_two_fake_cost(cluster *c, int fitted)
{
  g_cost_samples = !fitted;
  cluster_init(c, 0, SW_PARTITION_WEIGHTED, 0, 1, NULL);
  g_cost_samples = 0;
  assert_int_equal(sw_cengine_add_worker(c->ce, 150.0), 0);
  assert_int_equal(sw_cengine_add_worker(c->ce, 150.0), 1);
}

static void
cluster_two_fake(cluster *c)
{
  cluster_two_fake_cost(c, 0);
}

/* The shares follow the speeds measured on the frames' own strips: seeded
 * equal (a calibration that fits in a CPU quota slice), a worker 4x slower
 * gets its fifth within 6 frames, a noisy frame does not move the shares,
 * and when its quota goes back to 100% the shares follow within 5 frames
 * (issue 11: with a 0.3 per-strip average they were still 30% off). */
static void
test_speed_sustained(void **state)
{
  (void)state;
  cluster c;
  cluster_two_fake(&c);
  /* Samples per ms as the lab's workers run them (the speed's window is
   * in ms of work: sw_speed.h). */
  double truth[2] = { 40000.0, 10000.0 }, share[2];
  sw_view v = { 30, 20, 64, 64, 1.0 };
  uint32_t id = 1;
  int frames = 0;
  for (int f = 0; f < 6; f++) {
    fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
    frames++;
    if (fabs(share[1] - 0.2) <= 0.02 && fabs(share[0] - 0.8) <= 0.08)
      break;
  }
  print_message("  100/25: shares %.3f %.3f after %d frames\n", share[0], share[1], frames);
  assert_true(fabs(share[1] - 0.2) <= 0.02 && frames <= 6);   /* the first on the seed */
  /* Steady frames, then one frame 3x slower on worker 0 (noise): the next
   * frames' shares stay. */
  for (int f = 0; f < 30; f++) {
    fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
    assert_true(fabs(share[1] - 0.2) <= 0.02);
  }
  fake_frame(&c, &v, id++, truth, 2, 3.0, 0, -1, share);
  fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
  print_message("  after a noisy frame: %.3f %.3f\n", share[0], share[1]);
  assert_true(fabs(share[1] - 0.2) <= 0.02);
  /* The quota goes to 100%. */
  truth[1] = 40000.0;
  frames = 0;
  for (int f = 0; f < 5; f++) {
    fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
    frames++;
    if (fabs(share[1] - 0.5) <= 0.05)
      break;
  }
  print_message("  100/100: shares %.3f %.3f after %d frames\n", share[0], share[1], frames);
  assert_true(fabs(share[1] - 0.5) <= 0.05 && frames <= 5);
  cluster_free(&c);
}

/* A worker that reports its quota (issue 11, protocol 3): when it goes
 * from 100% to 25% of a core, the next frame's shares are the new speeds'
 * (the change detector alone took up to 6 frames above, more on the lab);
 * strips that each fit in one quota slice (wall time = CPU time) do not
 * make it look faster than its quota; back to 100%, the next frame again. */
static void
test_speed_quota_report(void **state)
{
  (void)state;
  cluster c;
  cluster_two_fake(&c);
  double truth[2] = { 40000.0, 40000.0 }, share[2];
  sw_view v = { 30, 20, 64, 64, 1.0 };
  uint32_t id = 1;
  g_share[0] = g_share[1] = 1.0;
  for (int f = 0; f < 8; f++)
    fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
  print_message("  100/100: shares %.3f %.3f\n", share[0], share[1]);
  assert_true(fabs(share[1] - 0.5) <= 0.05);
  /* The quota goes to 25%; its strips still come back at CPU speed. */
  truth[1] = 10000.0;
  g_share[1] = 0.25;
  g_burst = 1;
  fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);   /* planned before */
  for (int f = 0; f < 20; f++) {
    fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
    if (f < 3 || f == 19)
      print_message("  100/25, frame %d after: shares %.3f %.3f\n", f + 1, share[0], share[1]);
    assert_true(fabs(share[1] - 0.2) <= 0.02);
  }
  /* Back to 100%. */
  truth[1] = 40000.0;
  g_share[1] = 1.0;
  g_burst = 0;
  fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
  for (int f = 0; f < 10; f++) {
    fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
    assert_true(fabs(share[1] - 0.5) <= 0.05);
  }
  print_message("  back to 100/100: shares %.3f %.3f\n", share[0], share[1]);
  /* A busy machine gives worker 1 only 40% of a core under its 100% quota
   * (its CPU over wall time says so); a 25% quota then costs it 0.625x, not
   * the quota's 0.25x: the next frame has the shares of 40000 and 10000. */
  cluster_free(&c);
  cluster_two_fake(&c);
  truth[1] = 16000.0;
  g_got[1] = 0.4;
  for (int f = 0; f < 30; f++)
    fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
  print_message("  machine-bound at 100%%: shares %.3f %.3f\n", share[0], share[1]);
  assert_true(fabs(share[1] - 16.0 / 56.0) <= 0.03);
  truth[1] = 10000.0;
  g_share[1] = 0.25;
  g_got[1] = 1.0;
  fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
  for (int f = 0; f < 5; f++) {
    fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
    assert_true(fabs(share[1] - 0.2) <= 0.02);
  }
  print_message("  then 25%%: shares %.3f %.3f\n", share[0], share[1]);
  g_share[0] = g_share[1] = 0.0;
  g_got[1] = 1.0;
  cluster_free(&c);
}

/* A worker kept busy under a 25% quota whose stalls fall in the render of
 * every other strip (the other fits in one slice): its render times swing
 * 1x-7x its CPU time, but its CPU time over its quota is its time either
 * way, and it gets its fifth of the frames.  (Flooring each strip's wall
 * time at CPU / quota counted the stalled strips at their stall and the
 * others at the floor: 0.15.) */
static void
test_speed_quota_stall(void **state)
{
  (void)state;
  cluster c;
  cluster_two_fake(&c);
  double truth[2] = { 40000.0, 10000.0 }, share[2];
  sw_view v = { 30, 20, 64, 64, 1.0 };
  g_share[0] = 1.0;
  g_share[1] = 0.25;
  g_burst = 2;
  uint32_t id = 1;
  for (int f = 0; f < 10; f++)
    fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
  for (int f = 0; f < 20; f++) {
    fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
    assert_true(fabs(share[1] - 0.2) <= 0.02);
  }
  print_message("  stalls in every other strip: shares %.3f %.3f\n", share[0], share[1]);
  g_share[0] = g_share[1] = 0.0;
  g_burst = 0;
  cluster_free(&c);
}

/* The share that gives workers 0 and 1 equal finishing times when each
 * strip takes fixed[w] ms plus its cost over truth[w] (worked out here,
 * not by the engine's sw_partition_fixed_speeds): T = (C + sum a s) /
 * sum s, worker 1 does (T - a1) s1 of C. */
static double
equal_time_share(const double *truth, const double *fixed, double C)
{
  double T = (C + fixed[0] * truth[0] + fixed[1] * truth[1]) / (truth[0] + truth[1]);
  return (T - fixed[1]) * truth[1] / C;
}

/* Fake workers whose strips take a fixed time plus a time proportional to
 * their cost (issue 11: on the lab 67-86% of a small cthead strip's time
 * was not in its cost).  Each worker's fixed part is fitted from its
 * strips once their costs spread (a first quota change, to 50%, moves the
 * shares: the phantom's orbit alone moves a strip's cost 3%); after that,
 * when worker 1's quota goes from 100% to 25% (both parts 4x slower, the
 * quota reported) its share is within 10% of the equal-time share from
 * the 2nd frame planned after the change (the 1st was planned before it)
 * and stays there; back to 100%, the same.  Split by speed alone, the 25%
 * worker's share would tend to its speed's 0.2, 40% off the 0.14 that
 * balances. */
static void
test_speed_fixed_part(void **state)
{
  (void)state;
  cluster c;
  g_fixed_on = 1;
  cluster_two_fake(&c);
  g_fixed_on = 0;
  double truth[2] = { 40000.0, 40000.0 }, share[2];
  g_fixed[0] = g_fixed[1] = 0.1;
  g_share[0] = g_share[1] = 1.0;
  uint32_t id = 1;
  sw_view v = { 30, 20, 64, 64, 1.0 };
  for (int n = 0; n < 20; n++)
    fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
  const double quota[4] = { 0.5, 1.0, 0.25, 1.0 };
  for (int phase = 0; phase < 4; phase++) {
    const double q = quota[phase];
    double a0, a1;
    sw_cengine_split_speed(c.ce, 0, sw_cengine_speed(c.ce, 0), &a0);
    sw_cengine_split_speed(c.ce, 1, sw_cengine_speed(c.ce, 1), &a1);
    const int judged = a0 > 0 && a1 > 0;
    truth[1] = 40000.0 * q;
    g_fixed[1] = 0.1 / q;
    g_share[1] = q;
    int first_in = -1, out_after = 0;
    for (int n = 1; n <= 20; n++) {
      fake_frame(&c, &v, id++, truth, 2, 1.0, -1, -1, share);
      double target = equal_time_share(truth, g_fixed, sw_cengine_planned(c.ce));
      int in = fabs(share[1] - target) <= 0.1 * target;
      if (judged && (n <= 4 || n == 20 || !in))
        print_message("  to %.0f%%, frame %d after: share %.3f, equal-time target %.3f%s\n",
                      100.0 * q, n, share[1], target, in ? "" : " (off)");
      if (in && first_in < 0)
        first_in = n;
      if (!in && first_in > 0)
        out_after++;
    }
    sw_cengine_split_speed(c.ce, 0, sw_cengine_speed(c.ce, 0), &a0);
    sw_cengine_split_speed(c.ce, 1, sw_cengine_speed(c.ce, 1), &a1);
    print_message("  to %.0f%%: fixed parts %.3f %.3f ms (truth 0.1, %.1f), within 10%% from "
                  "frame %d after the change, out %d times after%s\n",
                  100.0 * q, a0, a1, g_fixed[1], first_in, out_after,
                  judged ? "" : " (not judged: no fixed part fitted yet)");
    if (phase >= 2)
      assert_true(judged);
    if (judged)
      assert_true(first_in > 0 && first_in <= 5 && out_after == 0);
  }
  g_share[0] = g_share[1] = 0.0;
  g_fixed[0] = g_fixed[1] = 0.0;
  cluster_free(&c);
}

/* The composited share of a scanline's counted samples in
 * test_speed_tau: a third of the image as thin as cthead's bone (a tenth
 * composited), the rest six times thicker. */
static double
tau_true(int v, int height)
{
  return 3 * v < height ? 0.1 : 0.6;
}

/* One frame of test_speed_tau: each strip takes its composited samples
 * over its worker's speed truth[] (the quota's share reported as in
 * fake_answer), and reports them; share[1] gets worker 1's part of the
 * composited samples, *target the part that finishes both together. */
static void
tau_frame(cluster *c, const sw_view *v, uint32_t id, const double *truth, double *share,
          double *target)
{
  sw_diag d = { "" };
  assert_int_equal(sw_cengine_begin(c->ce, v, id, &d), 0);
  sw_msgbuf out;
  sw_msgbuf_init(&out);
  for (int k = 0; k < 2; k++)
    assert_int_equal(sw_cengine_messages(c->ce, k, &out, NULL, &d), 0);
  sw_msgbuf_free(&out);
  sw_factor f;
  sw_slice_place place[64];
  assert_int_equal(sw_renderer_factor(c->coord, v, &f, place, &d), 0);
  const sw_encoding *e = NULL;
  assert_int_equal(sw_renderer_encoding(c->coord, f.axis, &e, &d), 0);
  double *counted = calloc((size_t)f.height, sizeof *counted);
  assert_non_null(counted);
  sw_partition_costs(e, &f, place, sw_renderer_opts(c->coord)->substeps, counted);
  double all = 0.0;
  for (int y = 0; y < f.height; y++)
    all += counted[y] * tau_true(y, f.height);
  /* Equal finishing times: worker 0's first scanlines' work over its speed
   * as the rest's over worker 1's (both take [0, s) and [s, H) in turn). */
  double w0 = 0.0, best = INFINITY;
  *target = 0.0;
  for (int y = 0; y <= f.height; y++) {
    double gap = fabs(w0 / truth[0] - (all - w0) / truth[1]);
    if (gap < best) {
      best = gap;
      *target = (all - w0) / all;
    }
    if (y < f.height)
      w0 += counted[y] * tau_true(y, f.height);
  }
  const int ch = sw_renderer_classifier(c->coord)->channels;
  int n = sw_cengine_strip_count(c->ce), done = 0;
  share[0] = share[1] = 0.0;
  for (int i = 0; i < n; i++) {
    int v0, v1, owner;
    double ms;
    uint64_t samples;
    sw_cengine_strip_info(c->ce, i, &v0, &v1, &owner, &ms, &samples);
    assert_true(owner == 0 || owner == 1);
    double work = 0.0;
    for (int y = v0; y < v1; y++)
      work += counted[y] * tau_true(y, f.height);
    share[owner] += work / all;
    sw_msg_strip m = { .v0 = (uint32_t)v0, .v1 = (uint32_t)v1, .width = (uint32_t)f.width,
                       .channels = ch, .render_ms = work / truth[owner],
                       .samples = (uint64_t)llround(work) };
    if (g_share[owner] > 0) {
      m.cpu_ms = m.render_ms * g_share[owner];
      m.cpu_share = g_share[owner];
    }
    done |= fake_send(c, owner, id, &m);
  }
  free(counted);
  assert_true(done);
  sw_image *img = NULL;
  assert_int_equal(sw_cengine_finish(c->ce, &img, &d), 0);
  sw_image_free(img);
}

/* Issue 11 on the lab: a strip's counted samples are not its work (early
 * ray termination composites 10-20% of cthead `ct-bone`'s, and not evenly),
 * so the speeds measured on one split miss on the next, and after a quota
 * change the shares took 30-120 frames to settle.  Fake workers whose
 * strips take their composited samples' time (a tenth of the counted on a
 * third of the image, 0.6 elsewhere): with the samples weighed by where
 * the last frame composited them (cengine_tau.c), worker 1's share is
 * within 10% of the equal-time share at the 3rd frame after its quota goes
 * to 25% and back, and stays there; with the counts as they are
 * (the default) it is not within 5 frames. */
static void
test_speed_tau(void **state)
{
  (void)state;
  for (int off = 0; off < 2; off++) {
    cluster c;
    g_tau_on = !off;
    cluster_two_fake(&c);
    g_tau_on = 0;
    double truth[2] = { 40000.0, 40000.0 }, share[2], target;
    g_share[0] = g_share[1] = 1.0;
    uint32_t id = 1;
    sw_view v = { 30, 20, 64, 64, 1.0 };
    for (int k = 0; k < 30; k++)
      tau_frame(&c, &v, id++, truth, share, &target);
    const double quota[2] = { 0.25, 1.0 };
    int worst = 0;
    for (int phase = 0; phase < 2; phase++) {
      truth[1] = 40000.0 * quota[phase];
      g_share[1] = quota[phase];
      int first_in = -1, out_after = 0;
      for (int k = 1; k <= 30; k++) {
        v.azimuth += 0.1;   /* the lab's slow orbit */
        tau_frame(&c, &v, id++, truth, share, &target);
        int in = fabs(share[1] - target) <= 0.1 * target;
        if (k <= 4 || (!in && !off))
          print_message("  tau %s, to %.0f%%, frame %d after: share %.3f, equal-time %.3f%s\n",
                        off ? "off" : "on", 100.0 * quota[phase], k, share[1], target,
                        in ? "" : " (off)");
        if (in && first_in < 0)
          first_in = k;
        if (!in && first_in > 0)
          out_after++;
      }
      int frames = first_in < 0 || out_after > 0 ? 99 : first_in;
      worst = frames > worst ? frames : worst;
    }
    print_message("  tau %s: within 10%% of the equal-time share %d frames after each change\n",
                  off ? "off" : "on", worst);
    if (off)
      assert_true(worst > 5);
    else
      assert_true(worst <= 3);
    g_share[0] = g_share[1] = 0.0;
    cluster_free(&c);
  }
}

/* A straggler's strips re-issued and its copy coming after the frame
 * completed: its time still counts (sw_cengine_late_strip), so its speed
 * falls and the next frames give it less, instead of re-issuing its strips
 * frame after frame at the burst speed it calibrated at. */
static void
test_speed_late_strip(void **state)
{
  (void)state;
  cluster c;
  cluster_init(&c, 0, SW_PARTITION_WEIGHTED, 0, 1, NULL);
  assert_int_equal(sw_cengine_add_worker(c.ce, 100.0), 0);
  assert_int_equal(sw_cengine_add_worker(c.ce, 100.0), 1);
  double truth[2] = { 40.0, 40.0 }, share[2];
  sw_view v = { 30, 20, 64, 64, 1.0 };
  fake_frame(&c, &v, 1, truth, 2, 1.0, -1, -1, share);
  fake_frame(&c, &v, 2, truth, 2, 1.0, -1, -1, share);
  double before = sw_cengine_speed(c.ce, 1);
  /* From frame 3 worker 1 is 4x slower and answers each frame's strips only
   * after the frame completed without them (re-issued to worker 0). */
  sw_diag d = { "" };
  int v0 = -1, v1 = -1;
  double cost = 0.0;
  for (uint32_t id = 3; id <= 7; id++) {
    assert_int_equal(sw_cengine_begin(c.ce, &v, id, &d), 0);
    if (v0 >= 0)
      assert_int_equal(sw_cengine_late_strip(c.ce, 1, id - 1, (uint32_t)v0, (uint32_t)v1,
                                             cost / 10.0), 1);
    v0 = -1;
    share[1] = 0.0;
    double total = 0.0;
    int n = sw_cengine_strip_count(c.ce);
    for (int i = 0; i < n; i++) {
      int sa, sb, owner;
      double ms;
      uint64_t samples;
      sw_cengine_strip_info(c.ce, i, &sa, &sb, &owner, &ms, &samples);
      total += sw_cengine_strip_cost(c.ce, i);
      if (owner == 1) {
        v0 = sa;
        v1 = sb;
        cost = sw_cengine_strip_cost(c.ce, i);
        share[1] += cost;
      }
    }
    share[1] /= total;
    fake_frame_answer(&c, &v, id, truth, 0);
    if (v0 >= 0) {
      assert_true(sw_cengine_reissue(c.ce, 1, &d) > 0);
      fake_frame_answer(&c, &v, id, truth, 0);
    }
    sw_image *img = NULL;
    assert_int_equal(sw_cengine_finish(c.ce, &img, &d), 0);
    sw_image_free(img);
  }
  print_message("  speed of the straggler %.1f -> %.1f, share %.3f\n", before,
                sw_cengine_speed(c.ce, 1), share[1]);
  assert_true(sw_cengine_speed(c.ce, 1) < 0.5 * before);
  assert_true(share[1] < 0.3);
  cluster_free(&c);
}

/* The cost model knows the kind of work (issue 12 item 5): the time per
 * counted sample differs by principal axis (another encoding, other early
 * termination), here 4x.  Frames that change axis every other frame keep
 * each worker's expected time (cost / speed, what deadlines and the
 * straggler rule judge by) within 15% of the truth on both axes, and the
 * shares at the workers' 4:1.  With one speed for all kinds the expected
 * times of one axis were off by 2-4x, frame after frame. */
static void
test_speed_kind(void **state)
{
  (void)state;
  cluster c;
  cluster_two_fake(&c);
  sw_view views[2] = { { 30, 20, 64, 64, 1.0 }, { 120, 20, 64, 64, 1.0 } };
  int axis[2];
  sw_diag d = { "" };
  for (int i = 0; i < 2; i++) {
    sw_factor f;
    assert_int_equal(sw_renderer_factor(c.coord, &views[i], &f, NULL, &d), 0);
    axis[i] = f.axis;
  }
  assert_int_not_equal(axis[0], axis[1]);
  const double truth[2][2] = { { 40.0, 10.0 }, { 10.0, 2.5 } };   /* [view][worker] */
  double share[2], worst = 0.0;
  for (uint32_t id = 1; id <= 12; id++) {
    int k = (int)(id % 2);
    fake_frame(&c, &views[k], id, truth[k], 2, 1.0, -1, -1, share);
    if (id <= 4)
      continue;
    /* The expected time of the next frame's strips, as begin plans them. */
    assert_int_equal(sw_cengine_begin(c.ce, &views[1 - k], id + 100, &d), 0);
    for (int i = 0; i < sw_cengine_strip_count(c.ce); i++) {
      int v0, v1, owner;
      double ms;
      uint64_t samples;
      sw_cengine_strip_info(c.ce, i, &v0, &v1, &owner, &ms, &samples);
      double cost = sw_cengine_strip_cost(c.ce, i);
      double expected = cost / sw_cengine_speed(c.ce, owner), real = cost / truth[1 - k][owner];
      worst = fmax(worst, fabs(expected / real - 1.0));
    }
    assert_true(fabs(share[1] - 0.2) <= 0.03);
  }
  print_message("  expected strip times within %.1f%% of the truth on two kinds of work; "
                "shares %.3f %.3f\n", 100.0 * worst, share[0], share[1]);
  assert_true(worst <= 0.15);
  cluster_free(&c);
}

/* Frame id's strips of worker `only`, each taking its cost over
 * truth[owner]; the frames' FRAMEs are sent first. */
static void
answer_in_flight(cluster *c, const sw_view *v, uint32_t id, const double *truth, int only)
{
  sw_diag d = { "" };
  fake_send_frames(c);
  assert_int_equal(sw_cengine_select(c->ce, id), 0);
  sw_factor f;
  assert_int_equal(sw_renderer_factor(c->coord, v, &f, NULL, &d), 0);
  const int ch = sw_renderer_classifier(c->coord)->channels;
  for (int i = 0; i < sw_cengine_strip_count(c->ce); i++) {
    int v0, v1, owner;
    double ms;
    uint64_t samples;
    sw_cengine_strip_info(c->ce, i, &v0, &v1, &owner, &ms, &samples);
    if (owner != only || ms > 0)
      continue;
    double cost = sw_cengine_strip_cost(c->ce, i);
    sw_msg_strip m = { .v0 = (uint32_t)v0, .v1 = (uint32_t)v1, .width = (uint32_t)f.width,
                       .channels = ch, .render_ms = cost / truth[owner],
                       .samples = (uint64_t)cost };
    (void)fake_send(c, owner, id, &m);
    assert_int_equal(sw_cengine_select(c->ce, id), 0);
  }
}

/* With frames in flight a worker's strips between two folds can be of
 * another axis's frame, whose costs are in that axis's units (on cthead's
 * lab orbit, which changes axis every few frames, 50x apart): folded over
 * the finishing frame's factor they made a worker look 12x faster for a
 * frame, and its share jumped from 0.28 to 0.82 (issue 11).  Two frames in
 * flight, alternating axes whose work runs at 4x different rates; worker
 * 1, 4x slower, answers each frame before the frame before it completes,
 * so each fold holds its strip of the other axis only: its share stays
 * within 10% of 0.2. */
static void
test_speed_mixed_axes(void **state)
{
  (void)state;
  cluster c;
  cluster_two_fake(&c);
  assert_int_equal(sw_cengine_set_depth(c.ce, 2), 2);
  const sw_view views[2] = { { 30, 20, 64, 64, 1.0 }, { 120, 20, 64, 64, 1.0 } };
  const double truth[2][2] = { { 40.0, 10.0 }, { 10.0, 2.5 } };   /* [view][worker] */
  double share[2];
  uint32_t id = 1;
  for (; id <= 8; id++)
    fake_frame(&c, &views[id % 2], id, truth[id % 2], 2, 1.0, -1, -1, share);
  sw_diag d = { "" };
  assert_int_equal(sw_cengine_begin(c.ce, &views[id % 2], id, &d), 0);
  answer_in_flight(&c, &views[id % 2], id, truth[id % 2], 1);
  double worst = 0.0;
  for (int t = 0; t < 24; t++, id++) {
    const uint32_t next = id + 1;
    assert_int_equal(sw_cengine_begin(c.ce, &views[next % 2], next, &d), 0);
    /* The planned share of worker 1 in the frame just begun. */
    double share1[2];
    planned_shares(&c, share1);
    if (t >= 4)
      worst = fmax(worst, fabs(share1[1] - 0.2) / 0.2);
    if (t < 6)
      print_message("  frame %u (two in flight): worker 1's share %.3f\n", next, share1[1]);
    answer_in_flight(&c, &views[next % 2], next, truth[next % 2], 1);
    answer_in_flight(&c, &views[id % 2], id, truth[id % 2], 0);
    assert_int_equal(sw_cengine_select(c.ce, id), 0);
    assert_int_equal(sw_cengine_ready(c.ce), 1);
    sw_image *img = NULL;
    assert_int_equal(sw_cengine_finish(c.ce, &img, &d), 0);
    sw_image_free(img);
  }
  print_message("  worker 1's share at most %.0f%% off 0.2 with frames of two axes in flight\n",
                100.0 * worst);
  assert_true(worst <= 0.1);
  cluster_free(&c);
}

/* The strip cost's fit runs in a thread of its own (cengine_cost.c): an
 * axis's first two frames are planned on samples and no frame waits for
 * the fit; once it lands (here at frame 3: sw_cengine_cost_settle) the
 * axis's cost counts rows, runs and scanlines too, and the kind factor
 * moves to the new units, so the expected time of a frame (cost over
 * speed, what deadlines and the straggler rule judge by) stays the true
 * one.  The fake workers' times are their samples over a fixed rate: what
 * a model lands on does not change how fast they render. */
static double
true_frame_ms(cluster *c, const sw_view *v, const double *truth, double *expected,
              double *units)
{
  sw_factor f;
  sw_slice_place place[64];
  const sw_encoding *e = coord_view(c, v, &f, place);
  double *terms = calloc((size_t)SW_COST_TERMS * (size_t)f.height, sizeof *terms);
  assert_non_null(terms);
  sw_partition_cost_terms(e, &f, place, sw_renderer_opts(c->coord)->substeps, terms);
  double real = 0.0, cost = 0.0, samples = 0.0;
  *expected = 0.0;
  for (int i = 0; i < sw_cengine_strip_count(c->ce); i++) {
    int v0, v1, owner;
    double ms;
    uint64_t n;
    sw_cengine_strip_info(c->ce, i, &v0, &v1, &owner, &ms, &n);
    double s = 0.0;
    for (int y = v0; y < v1; y++)
      s += terms[(size_t)SW_COST_SAMPLES * (size_t)f.height + (size_t)y];
    real += s / truth[owner];
    samples += s;
    cost += sw_cengine_strip_cost(c->ce, i);
    *expected += sw_cengine_strip_cost(c->ce, i) / sw_cengine_speed(c->ce, owner);
  }
  free(terms);
  *units = cost / samples;
  return real;
}

static void
test_cost_background(void **state)
{
  (void)state;
  cluster c;
  cluster_two_fake_cost(&c, 1);
  sw_view v = { 30, 20, 96, 96, 1.0 };
  const double truth[2] = { 40000.0, 10000.0 };
  sw_diag d = { "" };
  sw_factor f;
  assert_int_equal(sw_renderer_factor(c.coord, &v, &f, NULL, &d), 0);
  /* No fit before the axis's second frame, and none lands within it. */
  assert_int_equal(sw_cengine_cost_settle(c.ce), 0);
  double expected = 0.0, units = 0.0, real = 0.0;
  for (uint32_t id = 1; id <= 8; id++) {
    assert_int_equal(sw_cengine_begin(c.ce, &v, id, &d), 0);
    if (id <= 2)
      assert_true(sw_cost_model_is_samples(sw_cengine_cost_model(c.ce, f.axis)));
    else
      assert_false(sw_cost_model_is_samples(sw_cengine_cost_model(c.ce, f.axis)));
    real = true_frame_ms(&c, &v, truth, &expected, &units);
    print_message("  frame %u: cost over samples %.3f, expected time over the true %.3f\n", id,
                  units, expected / real);
    if (id >= 2)
      assert_true(fabs(expected / real - 1.0) < 0.15);
    /* The fake workers: samples / truth, whatever the model. */
    sw_msgbuf out;
    sw_msgbuf_init(&out);
    for (int k = 0; k < 2; k++)
      assert_int_equal(sw_cengine_messages(c.ce, k, &out, NULL, &d), 0);
    sw_msgbuf_free(&out);
    const int ch = sw_renderer_classifier(c.coord)->channels;
    sw_slice_place place[64];
    const sw_encoding *e = NULL;
    assert_int_equal(sw_renderer_factor(c.coord, &v, &f, place, &d), 0);
    assert_int_equal(sw_renderer_encoding(c.coord, f.axis, &e, &d), 0);
    double *terms = calloc((size_t)SW_COST_TERMS * (size_t)f.height, sizeof *terms);
    assert_non_null(terms);
    sw_partition_cost_terms(e, &f, place, sw_renderer_opts(c.coord)->substeps, terms);
    int done = 0;
    for (int i = 0; i < sw_cengine_strip_count(c.ce); i++) {
      int v0, v1, owner;
      double ms;
      uint64_t n;
      sw_cengine_strip_info(c.ce, i, &v0, &v1, &owner, &ms, &n);
      double s = 0.0;
      for (int y = v0; y < v1; y++)
        s += terms[(size_t)SW_COST_SAMPLES * (size_t)f.height + (size_t)y];
      float *data = calloc((size_t)f.width * (size_t)(v1 - v0) * (size_t)ch, sizeof *data);
      assert_non_null(data);
      sw_msg_strip m = { .v0 = (uint32_t)v0, .v1 = (uint32_t)v1, .width = (uint32_t)f.width,
                         .channels = ch, .render_ms = s / truth[owner], .samples = (uint64_t)s,
                         .data = data };
      int r = sw_cengine_strip(c.ce, owner, id, &m, &d);
      free(data);
      assert_true(r >= 0);
      done |= r;
    }
    free(terms);
    assert_true(done);
    sw_image *img = NULL;
    assert_int_equal(sw_cengine_finish(c.ce, &img, &d), 0);
    sw_image_free(img);
    /* The fit started at frame 2's begin; waited for, it lands at frame
     * 3's (without the wait, at the first begin after it is done). */
    if (id == 2)
      assert_int_equal(sw_cengine_cost_settle(c.ce), 1);
  }
  /* Landed: the phantom's scanlines and runs cost something on top of
   * their samples. */
  assert_false(sw_cost_model_is_samples(sw_cengine_cost_model(c.ce, f.axis)));
  assert_true(units > 1.0);
  assert_int_equal(sw_cengine_cost_settle(c.ce), 0);
  cluster_free(&c);
}

/* Rows compressed once per axis (issue 11): over an orbit with 4 workers
 * that cross all three axes, every ROWS sent is inflated by the workers to
 * the same rows (images bit-identical), but the coordinator deflates each
 * row at most once: what it deflated is at most the raw bytes of every
 * row of the three axes, and well under what it sent (each row going to
 * several workers). */
/* Pipelined frames through memory: up to 3 in flight; every worker gets
 * the messages of all of them at once, and their STRIPs come back in a
 * shuffled order across frames (the warp as strips come sees its rows in
 * any order); one worker is lost with frames in flight.  The frames finish
 * in order, each the serial image, into one reused image (so that a pixel
 * the piecewise warp missed would show the frame before). */
typedef struct {
  sw_msg_header h;
  sw_msg m;
  int k;
} held_strip;

static void
hold_strip(void *ctx, sw_msg *m)
{
  held_strip **q = ctx;
  assert_true(m->h.type == SW_MSG_STRIP || m->h.type == SW_MSG_BAND);
  (*q)->m = *m;
  (*q)->h = m->h;
  memset(m, 0, sizeof *m);   /* kept: freed after delivery */
  (*q)++;
}

static void
test_pipelined_memory(void **state)
{
  (void)state;
  const sw_partition_method methods[] = { SW_PARTITION_M3, SW_PARTITION_WEIGHTED,
                                          SW_PARTITION_M4, SW_PARTITION_M2 };
  for (size_t mi = 0; mi < sizeof methods / sizeof methods[0]; mi++) {
    cluster c;
    cluster_init_stop(&c, 4, methods[mi], 1, 1, NULL, 1.0);
    assert_int_equal(sw_cengine_set_depth(c.ce, 3), 3);
    enum { N = 9 };
    sw_view v[N];
    for (int i = 0; i < N; i++)
      v[i] = (sw_view){ 13.0 + 41.0 * i, (i % 5) * 22.0 - 44.0, 72 + 8 * (i % 2), 56, 1.0 + 0.4 * (i % 3) };
    v[4].elevation = 90.0;   /* straight down: the warp's rows are columns */
    unsigned seed = 12345u + (unsigned)mi;
    sw_image *img = NULL;
    sw_diag d = { "" };
    int next = 0, lose = 2;
    for (int i = 0; i < N; i++) {
      while (next < N && sw_cengine_in_flight(c.ce) < 3) {
        if (sw_cengine_begin(c.ce, &v[next], 100 + (uint32_t)next, &d) != 0)
          fail_msg("begin: %s", d.msg);
        next++;
      }
      /* Until the oldest is complete: every worker's messages, its strips
       * held, then all delivered in a shuffled order. */
      for (int round = 0; round < 4 && sw_cengine_ready(c.ce) == 0; round++) {
        held_strip held[512], *q = held;
        for (int k = 0; k < c.nw; k++) {
          if (c.w[k] == NULL)
            continue;
          sw_msgbuf to, replies;
          sw_msgbuf_init(&to);
          sw_msgbuf_init(&replies);
          if (sw_cengine_messages(c.ce, c.id[k], &to, NULL, &d) != 0)
            fail_msg("messages: %s", d.msg);
          deliver_ctx dc = { &c, k, 0, &replies };
          each_message(&to, to_worker, &dc);
          held_strip *q0 = q;
          each_message(&replies, hold_strip, &q);
          for (held_strip *h = q0; h < q; h++)
            h->k = k;
          assert_true(q - held < 400);
          sw_msgbuf_free(&to);
          sw_msgbuf_free(&replies);
        }
        int n = (int)(q - held);
        for (int a = n - 1; a > 0; a--) {
          seed = seed * 1103515245u + 12345u;
          int b = (int)((seed >> 8) % (unsigned)(a + 1));
          held_strip t = held[a];
          held[a] = held[b];
          held[b] = t;
        }
        for (int a = 0; a < n; a++) {
          int k = held[a].k;
          if (i == 1 && k == lose && c.w[k] != NULL) {
            /* Lost with frames in flight: its strips never come. */
            sw_wengine_free(c.w[k]);
            c.w[k] = NULL;
            assert_int_equal(sw_cengine_drop_worker(c.ce, c.id[k], &d), 0);
          }
          if (c.w[k] != NULL && engine_answer(&c, k, &held[a].m, &d) < 0)
            fail_msg("strip: %s", d.msg);
          sw_proto_msg_free(&held[a].m);
        }
      }
      assert_int_equal(sw_cengine_ready(c.ce), 1);
      if (sw_cengine_finish(c.ce, &img, &d) != 0)
        fail_msg("finish: %s", d.msg);
      assert_int_equal(sw_cengine_frame_id(c.ce), 100 + (uint32_t)i);
      sw_image *ref = NULL;
      assert_int_equal(sw_renderer_render(c.serial, &v[i], &ref, &d), 0);
      sw_test_expect_image(ref, img, methods[mi] == SW_PARTITION_M2 ? 1e-6 : 0.0);
      sw_image_free(ref);
    }
    sw_image_free(img);
    cluster_free(&c);
  }
}

static void
test_rows_deflated_once(void **state)
{
  (void)state;
  cluster c;
  cluster_init(&c, 4, SW_PARTITION_WEIGHTED, 1, 1, NULL);
  for (int k = 0; k < 4; k++)
    sw_cengine_set_link(c.ce, c.id[k], 1000.0);   /* slow: rows go deflated */
  size_t all = 0;
  for (int a = 0; a < 3; a++) {
    const sw_encoding *e = NULL;
    sw_diag d = { "" };
    assert_int_equal(sw_renderer_encoding(c.coord, a, &e, &d), 0);
    for (size_t r = 0; r < e->nrows; r++)
      if (e->rows[r].nruns || e->rows[r].ncols)
        all += 12 + 8 * (size_t)e->rows[r].nruns + (size_t)e->rows[r].ncols * 28u * (size_t)e->depth;
  }
  for (int f = 0; f < 12; f++) {
    sw_view v = { 30.0 * f, 20 - 5 * (f % 3), 64, 48, 1.0 };
    sw_image *img = cluster_frame(&c, &v, (uint32_t)(f + 1), -1);
    expect_serial(&c, &v, img);
    sw_image_free(img);
  }
  uint64_t deflated = sw_cengine_rows_deflated(c.ce);
  print_message("  rows sent %zu raw bytes, deflated %llu (every row of the 3 axes: %zu)\n",
                c.rows_raw, (unsigned long long)deflated, all);
  assert_true(deflated > 0);
  assert_true(deflated <= all);
  assert_true((double)deflated < 0.7 * (double)c.rows_raw);
  cluster_free(&c);
}

/* Rows deflated over several threads are the bytes one thread makes (each
 * row is deflated alone), and rows sent stored (a link faster than the
 * compressor) inflate to the same body: the worker cannot tell them apart. */
static void
test_rows_threads_and_stored(void **state)
{
  (void)state;
  cluster c;
  cluster_init(&c, 0, SW_PARTITION_WEIGHTED, 1, 1, NULL);
  const sw_encoding *e = NULL;
  sw_diag d = { "" };
  assert_int_equal(sw_renderer_encoding(c.coord, 2, &e, &d), 0);
  uint32_t *index = malloc(e->nrows * sizeof *index);
  assert_non_null(index);
  size_t n = 0;
  for (size_t r = 0; r < e->nrows; r++)
    if (e->rows[r].nruns)
      index[n++] = (uint32_t)r;
  assert_true(n > 100);
  sw_rowz z1, z4, zs;
  memset(&z1, 0, sizeof z1);
  memset(&z4, 0, sizeof z4);
  memset(&zs, 0, sizeof zs);
  z1.threads = 1;
  z4.threads = 4;
  sw_msgbuf b1, b4, bs, bz;
  sw_msgbuf_init(&b1);
  sw_msgbuf_init(&b4);
  sw_msgbuf_init(&bs);
  sw_msgbuf_init(&bz);
  assert_int_equal(sw_proto_encode_rows_cached(&b1, 7, e, index, n, 1, 0, &z1, &d), 0);
  assert_int_equal(sw_proto_encode_rows_cached(&b4, 7, e, index, n, 1, 0, &z4, &d), 0);
  assert_int_equal(b1.n, b4.n);
  assert_memory_equal(b1.p, b4.p, b1.n);
  assert_true(z4.deflated > 0 && z4.deflated == z1.deflated);
  /* Stored: nothing deflated; half the rows deflated first, the rest
   * stored, in one message. */
  assert_int_equal(sw_proto_encode_rows_cached(&bs, 7, e, index, n, 1, 1, &zs, &d), 0);
  assert_int_equal(zs.deflated, 0);
  assert_int_equal(sw_rowz_prepare(&zs, e, index, n / 2, 1), 0);
  assert_int_equal(sw_proto_encode_rows_cached(&bz, 7, e, index, n, 1, 1, &zs, &d), 0);
  assert_true(bs.n > b1.n && bz.n < bs.n && bz.n > b1.n);
  sw_msg_rows r1, rs, rz;
  const size_t h = SW_PROTO_HEADER_SIZE;
  assert_int_equal(sw_proto_decode_rows(&r1, b1.p + h, b1.n - h, &d), 0);
  assert_int_equal(sw_proto_decode_rows(&rs, bs.p + h, bs.n - h, &d), 0);
  if (sw_proto_decode_rows(&rz, bz.p + h, bz.n - h, &d) != 0)
    fail_msg("mixed: %s", d.msg);
  assert_int_equal(r1.body_len, rs.body_len);
  assert_memory_equal(r1.body, rs.body, r1.body_len);
  assert_int_equal(r1.body_len, rz.body_len);
  assert_memory_equal(r1.body, rz.body, r1.body_len);
  print_message("  %zu rows: %zu bytes deflated (1 or 4 threads), %zu stored, %zu half and half\n",
                n, b1.n, bs.n, bz.n);
  sw_proto_rows_free(&r1);
  sw_proto_rows_free(&rs);
  sw_proto_rows_free(&rz);
  sw_msgbuf_free(&b1);
  sw_msgbuf_free(&b4);
  sw_msgbuf_free(&bs);
  sw_msgbuf_free(&bz);
  sw_rowz_free(&z1);
  sw_rowz_free(&z4);
  sw_rowz_free(&zs);
  free(index);
  cluster_free(&c);
}

/* A link faster than the compressor (loopback) is sent its rows stored:
 * an orbit over the three axes deflates nothing and every image is the
 * serial one; a slow link (1 MB/s) gets them deflated. */
static void
test_rows_by_link(void **state)
{
  (void)state;
  for (int fast = 1; fast >= 0; fast--) {
    cluster c;
    cluster_init(&c, 2, SW_PARTITION_WEIGHTED, 1, 1, NULL);
    for (int k = 0; k < 2; k++)
      sw_cengine_set_link(c.ce, c.id[k], fast ? INFINITY : 1000.0);
    for (int f = 0; f < 6; f++) {
      sw_view v = { 50.0 * f, 20 - 10 * (f % 3), 64, 48, 1.0 };
      sw_image *img = cluster_frame(&c, &v, (uint32_t)(f + 1), -1);
      expect_serial(&c, &v, img);
      sw_image_free(img);
    }
    print_message("  %s link: %llu raw bytes deflated, %zu sent\n", fast ? "fast" : "slow",
                  (unsigned long long)sw_cengine_rows_deflated(c.ce), c.bytes);
    if (fast)
      assert_int_equal(sw_cengine_rows_deflated(c.ce), 0);
    else
      assert_true(sw_cengine_rows_deflated(c.ce) > 0);
    cluster_free(&c);
  }
}

/* Rows ahead of need (issue 12 item 3): with the other axes' rows shipped
 * behind each frame, after the first frames an axis switch sends no rows.
 * Within a row cache smaller than an axis the rows ahead stop at 3/4 of
 * it: a worker holds no more than test_rows_bounded's bound, and the orbit
 * sends about what it sends without them (no rows shipped only to be
 * dropped and sent again).  Every image is the serial one. */
static void
test_prefetch(void **state)
{
  (void)state;
  sw_view views[3] = { { 10, 10, 64, 48, 1.0 }, { 100, 10, 64, 48, 1.0 }, { 20, 80, 64, 48, 1.0 } };
  const size_t cache = 16 << 10;
  size_t sent[3];
  int drops[3];
  for (int run = 0; run < 3; run++) {   /* unbounded, bounded with and without */
    cluster c;
    cluster_init_cache(&c, 2, SW_PARTITION_WEIGHTED, 1, 1, NULL, 0.0, run ? cache : 0);
    for (int a = 0; a < 3; a++) {
      sw_diag d = { "" };
      assert_int_equal(sw_renderer_prepare_axis(c.coord, a, &d), 0);
    }
    c.prefetch = run < 2 ? (size_t)1 << 30 : 0;
    size_t switch_bytes = 0;
    for (int f = 0; f < 9; f++) {
      const sw_view *v = &views[f % 3];
      size_t b0 = c.bytes;
      sw_image *img = cluster_frame(&c, v, (uint32_t)(f + 1), -1);
      expect_serial(&c, v, img);
      sw_image_free(img);
      if (f >= 3)
        switch_bytes += c.bytes - b0;
      for (int k = 0; run > 0 && k < c.nw; k++) {
        size_t held = sw_wengine_bytes_held(c.w[k]), need = frame_need_bytes(&c, k, v);
        assert_true((double)held <= 1.25 * ((double)need + 1.75 * (double)cache));
      }
    }
    sent[run] = c.bytes;
    drops[run] = c.drops;
    if (run == 0) {
      print_message("  axis switches after the first 3 frames sent %zu bytes\n", switch_bytes);
      assert_true(switch_bytes < 6 * 200);   /* FRAMEs only, no ROWS */
    }
    cluster_free(&c);
  }
  print_message("  row cache 16 KiB: %zu bytes and %d DROP_ROWS sent with rows ahead, %zu and %d "
                "without\n", sent[1], drops[1], sent[2], drops[2]);
  assert_true((double)sent[1] < 1.2 * (double)sent[2]);
}

/* ---- Workers warp their bands (sw_cengine_opts.bands) ---- */

/* Whatever a band test did, the next test's workers answer STRIPs. */
static int
bands_off(void **state)
{
  (void)state;
  g_bands = 0;
  return 0;
}

/* An orbit over all three axes through 5 workers that lose one every few
 * frames, by every sheared method: each frame is answered in BANDs only
 * and is the serial image bit for bit. */
static void
test_bands_orbit_drops(void **state)
{
  (void)state;
  const sw_partition_method methods[] = { SW_PARTITION_M3, SW_PARTITION_M4, SW_PARTITION_WEIGHTED };
  g_bands = 1;
  for (size_t mi = 0; mi < 3; mi++) {
    cluster c;
    cluster_init(&c, 5, methods[mi], mi != 1, 1, NULL);
    for (int i = 0; i < 14; i++) {
      sw_view v = { 17.0 + 37.0 * i, (i % 4) * 30.0 - 45.0, 61 + (i % 3) * 9, 47, 1.0 };
      if (i == 6)
        v.elevation = 90.0;
      int lose = i % 4 == 1 && sw_cengine_alive(c.ce) > 2 ? i % 5 : -1;
      if (lose >= 0 && c.w[lose] == NULL)
        lose = -1;
      sw_image *img = cluster_frame(&c, &v, (uint32_t)(i + 1), lose);
      expect_serial(&c, &v, img);
      sw_image_free(img);
    }
    assert_true(sw_cengine_alive(c.ce) < 5);
    assert_int_equal(c.strips, 0);
    assert_true(c.bands > 14);
    cluster_free(&c);
  }
  g_bands = 0;
}

/* SW_CENGINE_BANDS_AUTO: a final image smaller than the intermediate one
 * comes in BANDs, a larger one in STRIPs; both the serial image.  A lone
 * worker on loopback (its link INFINITY) answers in STRIPs at any size (the
 * coordinator's idle core warps), also when it is the last one left of
 * several; a lone remote one (a link measured, or none yet) in BANDs. */
static void
test_bands_auto(void **state)
{
  (void)state;
  g_bands = SW_CENGINE_BANDS_AUTO;
  cluster c;
  cluster_init(&c, 3, SW_PARTITION_WEIGHTED, 1, 1, NULL);
  const int sizes[] = { 24, 160, 32, 200 };
  for (int i = 0; i < 4; i++) {
    sw_view v = { 20.0 + 50.0 * i, 15.0, sizes[i], sizes[i], 1.0 };
    int strips = c.strips, bands = c.bands;
    sw_image *img = cluster_frame(&c, &v, (uint32_t)(i + 1), i == 2 ? 1 : -1);
    expect_serial(&c, &v, img);
    sw_image_free(img);
    if (i % 2 == 0)
      assert_true(c.bands > bands && c.strips == strips);
    else
      assert_true(c.strips > strips && c.bands == bands);
  }
  cluster_free(&c);
  /* Two workers on loopback, one lost in the first frame (begun in bands):
   * the frames after it come in strips; a cluster of one from the start;
   * and one whose link is 1 GB/s or unknown, in bands. */
  const double links[] = { INFINITY, INFINITY, 1e6, 0.0 };
  for (int t = 0; t < 4; t++) {
    const int nw = t == 0 ? 2 : 1;
    cluster_init(&c, nw, SW_PARTITION_WEIGHTED, 1, 1, NULL);
    for (int k = 0; k < nw; k++)
      sw_cengine_set_link(c.ce, c.id[k], links[t]);
    for (int i = 0; i < 3; i++) {
      sw_view v = { 30.0 + 70.0 * i, 20.0, 24, 24, 1.0 };
      int strips = c.strips, bands = c.bands;
      sw_image *img = cluster_frame(&c, &v, (uint32_t)(i + 1), t == 0 && i == 0 ? 1 : -1);
      expect_serial(&c, &v, img);
      sw_image_free(img);
      if ((t == 0 && i == 0) || t >= 2)
        assert_true(c.bands > bands && c.strips == strips);
      else
        assert_true(c.strips > strips && c.bands == bands);
    }
    cluster_free(&c);
  }
  g_bands = 0;
}

/* The band tests of the strips' path: many workers and views, a lost
 * worker, a straggler's re-issue in every order of arrival, a re-issue
 * then a drop, frames pipelined with a loss (m2 keeps its partials). */
static void
test_bands_faults(void **state)
{
  g_bands = 1;
  test_bit_identical(state);
  test_lost_worker(state);
  test_reissue(state);
  test_reissue_then_drop(state);
  test_pipelined_memory(state);
  g_bands = 0;
}

/* A band that does not fit its strip is refused before anything is
 * written, and so is a STRIP for a frame that asked for bands. */
static void
test_bands_refused(void **state)
{
  (void)state;
  g_bands = 1;
  cluster c;
  cluster_init(&c, 2, SW_PARTITION_WEIGHTED, 0, 1, NULL);
  sw_view v = { 30, 20, 64, 48, 1.0 };
  sw_diag d = { "" };
  assert_int_equal(sw_cengine_begin(c.ce, &v, 1, &d), 0);
  sw_msgbuf to, replies;
  sw_msgbuf_init(&to);
  sw_msgbuf_init(&replies);
  assert_int_equal(sw_cengine_messages(c.ce, c.id[0], &to, NULL, &d), 0);
  deliver_ctx dc = { &c, 0, 0, &replies };
  each_message(&to, to_worker, &dc);
  sw_msg_header h;
  assert_int_equal(sw_wire_parse_header(replies.p, &h, &d), 0);
  assert_int_equal(h.type, SW_MSG_BAND);
  sw_msg m;
  memset(&m, 0, sizeof m);
  assert_int_equal(sw_proto_decode(&m, &h, replies.p + SW_PROTO_HEADER_SIZE, &d), 0);
  sw_msg_band *b = &m.u.band;
  assert_true(b->y1 > b->y0);
  /* A row whose band is not the whole row: its run one pixel wider. */
  sw_factor f;
  assert_int_equal(sw_renderer_factor(c.coord, &v, &f, NULL, &d), 0);
  long lo, hi;
  sw_band_rows((int)b->strip.v0, (int)b->strip.v1, f.height, &lo, &hi);
  int bad = 0;
  for (uint32_t y = b->y0; y < b->y1 && !bad; y++) {
    int a, e;
    sw_band_span(&f, v.width, (int)y, lo, hi, &a, &e);
    sw_band_run *q = &b->runs[y - b->y0];
    if (e > a && e < v.width)
      *q = (sw_band_run){ (uint32_t)a, (uint32_t)e + 1 }, bad = 1;
    else if (e > a && a > 0)
      *q = (sw_band_run){ (uint32_t)a - 1, (uint32_t)e }, bad = 1;
  }
  assert_true(bad);
  assert_int_equal(sw_cengine_band(c.ce, c.id[0], 1, b, &d), SW_EPROTO);
  print_message("  %s\n", d.msg);
  sw_msg_strip st = b->strip;
  float *px = calloc((size_t)st.width * (size_t)st.channels * (st.v1 - st.v0), sizeof *px);
  st.data = px;
  assert_int_equal(sw_cengine_strip(c.ce, c.id[0], 1, &st, &d), SW_EPROTO);
  free(px);
  sw_proto_msg_free(&m);
  sw_msgbuf_free(&to);
  sw_msgbuf_free(&replies);
  cluster_free(&c);
  g_bands = 0;
}

/* The strip of worker id in the current frame: its first scanline past it
 * (the split of two workers), -1 when it has none. */
static int
split_of(const cluster *c, int id)
{
  for (int i = 0; i < sw_cengine_strip_count(c->ce); i++) {
    int v0, v1, owner;
    double ms;
    uint64_t samples;
    sw_cengine_strip_info(c->ce, i, &v0, &v1, &owner, &ms, &samples);
    if (owner == id)
      return v1;
  }
  return -1;
}

/* The dead band on the shares (issue 12): on a slow link a small change of
 * speed does not move the split of a frame (the rows it would send cost
 * more link time than the balance gains), a large one does, and on loopback
 * (or an unmeasured link) the split follows every change; every image is
 * the serial one.  Speeds are set before each frame, so the split is the
 * plan's alone. */
static void
test_shares_dead_band(void **state)
{
  (void)state;
  /* Bytes per ms.  At these speeds the 5% change moves the split one
   * scanline, whose rows take 300 bytes/ms longer than it gains, and the
   * 3x change eleven, which gain more (at 1000 bytes/ms the 5% change moves
   * it, at 100 the 3x one does not: the band is the gain against the cost). */
  const double links[3] = { INFINITY, 0.0, 300.0 };
  for (int li = 0; li < 3; li++) {
    cluster c;
    cluster_init(&c, 2, SW_PARTITION_WEIGHTED, 0, 1, NULL);
    for (int k = 0; k < 2; k++)
      sw_cengine_set_link(c.ce, c.id[k], links[li]);
    sw_view v = { 30, 20, 64, 64, 1.0 };
    /* Frame by frame: worker 0's speed (worker 1 stays at 100). */
    const double s0[4] = { 100, 105, 100, 300 };
    int split[4];
    for (int f = 0; f < 4; f++) {
      sw_cengine_set_speed(c.ce, c.id[0], s0[f]);
      sw_cengine_set_speed(c.ce, c.id[1], 100);
      sw_image *img = cluster_frame(&c, &v, (uint32_t)(f + 1), -1);
      expect_serial(&c, &v, img);
      sw_image_free(img);
      split[f] = split_of(&c, c.id[0]);
    }
    print_message("  link %g: splits %d %d %d %d, %llu frames held\n", links[li], split[0],
                  split[1], split[2], split[3],
                  (unsigned long long)sw_cengine_shares_held(c.ce));
    assert_true(split[3] > split[0]);   /* 3x the speed moves it on any link */
    if (li < 2) {
      assert_true(split[1] > split[0]);   /* 5% moves it where rows cost nothing */
      assert_int_equal(split[2], split[0]);
      assert_int_equal(sw_cengine_shares_held(c.ce), 0);
    } else {
      assert_int_equal(split[1], split[0]);
      assert_int_equal(split[2], split[0]);
      /* Frame 3's speeds are the held ones again: the same split either way. */
      assert_int_equal(sw_cengine_shares_held(c.ce), 1);
    }
    cluster_free(&c);
  }
}

/* The strips' level by the link: on loopback the FRAMEs ask for raw
 * strips (no zlib stream) and a worker that follows the coordinator
 * (strip_auto) sends them so; one with a level of its own, or a link not measured, keeps
 * level 1; and the choice on a measured link follows the worker's render,
 * the link and the inflate (cengine_link.c), with a margin either way. */
static void
test_strips_by_link(void **state)
{
  (void)state;
  for (int mode = 0; mode < 3; mode++) {   /* 0: loopback, 1: own level, 2: unmeasured */
    cluster c;
    cluster_init(&c, 2, SW_PARTITION_WEIGHTED, 0, 1, NULL);
    for (int k = 0; k < 2; k++) {
      sw_cengine_set_link(c.ce, c.id[k], mode == 2 ? 0.0 : INFINITY);
      sw_wengine_set_strip_auto(c.w[k], mode != 1);
    }
    g_raw = g_stored = g_deflated = 0;
    for (int f = 0; f < 3; f++) {
      sw_view v = { 40.0 * f, 10, 64, 48, 1.0 };
      sw_image *img = cluster_frame(&c, &v, (uint32_t)(f + 1), -1);
      expect_serial(&c, &v, img);
      sw_image_free(img);
    }
    print_message("  mode %d: %d strips raw, %d stored, %d deflated\n", mode, g_raw, g_stored,
                  g_deflated);
    assert_true(g_raw + g_stored + g_deflated >= 6);
    assert_int_equal(g_stored, 0);
    assert_int_equal(mode == 0 ? g_deflated : g_raw, 0);
    cluster_free(&c);
  }
  cluster c;
  cluster_init(&c, 1, SW_PARTITION_WEIGHTED, 0, 1, NULL);
  const int id = c.id[0];
  /* 800 KiB of strips 4:1 deflated, 4 ms to inflate and merge, 12 ms to
   * render: about 5 ns a byte to inflate, 15 ns a byte to render. */
  const double raw = 800e3, wire = 200e3;
  sw_cengine_set_link(c.ce, id, 125e3);   /* 1 Gbit/s */
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 0);   /* nothing measured */
  for (int i = 0; i < 8; i++)
    sw_cengine_strip_wire(c.ce, id, raw, wire, 4.0, 12.0);
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 1);   /* 8 ns a byte on the link */
  sw_cengine_set_link(c.ce, id, 12.5e3);   /* 100 Mbit/s: 80 ns, against 30 deflated */
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 0);
  /* Near 14 ns a byte the deflated path is the one to beat (half the
   * render, 7.5, hides less): a link at 15 ns (within the margin) keeps
   * the level either way, at 11 it goes raw. */
  sw_cengine_set_link(c.ce, id, 1.0 / 15e-6);
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 0);
  sw_cengine_set_link(c.ce, id, 1.0 / 11e-6);
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 1);
  sw_cengine_set_link(c.ce, id, 1.0 / 15e-6);
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 1);
  /* A render slower than the deflated path hides a link of up to half of
   * it: 24 ms a strip (30 ns a byte, half 15) against a link at 20 ns
   * stays deflated, at 12 goes raw. */
  cluster_free(&c);
  cluster_init(&c, 1, SW_PARTITION_WEIGHTED, 0, 1, NULL);
  sw_cengine_set_link(c.ce, c.id[0], 1.0 / 20e-6);
  for (int i = 0; i < 8; i++)
    sw_cengine_strip_wire(c.ce, c.id[0], raw, wire, 4.0, 24.0);
  assert_int_equal(sw_cengine_strips_stored(c.ce, c.id[0]), 0);
  sw_cengine_set_link(c.ce, c.id[0], 1.0 / 12e-6);
  assert_int_equal(sw_cengine_strips_stored(c.ce, c.id[0]), 1);
  cluster_free(&c);
  cluster_init(&c, 1, SW_PARTITION_WEIGHTED, 0, 1, NULL);
  assert_int_equal(c.id[0], id);
  sw_cengine_set_link(c.ce, id, 1.0 / 11e-6);
  for (int i = 0; i < 8; i++)
    sw_cengine_strip_wire(c.ce, id, raw, wire, 4.0, 12.0);
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 1);
  /* Bad figures change nothing. */
  sw_cengine_strip_wire(c.ce, id, -1.0, wire, 4.0, 12.0);
  sw_cengine_strip_wire(c.ce, id, raw, wire, NAN, 12.0);
  sw_cengine_strip_wire(c.ce, 99, raw, wire, 4.0, 12.0);
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 1);
  assert_int_equal(sw_cengine_strips_stored(c.ce, 99), 0);
  /* The strips' arrival: our writes read 100 Mbit/s (deflated), the
   * strips came at 1 Gbit/s: the faster is the link, and they go stored. */
  sw_cengine_set_link(c.ce, id, 12.5e3);
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 0);
  assert_true(sw_cengine_link(c.ce, id) == 12.5e3);
  sw_cengine_strip_arrival(c.ce, id, 100e3, 0.1);    /* too small to measure */
  sw_cengine_strip_arrival(c.ce, id, 800e3, NAN);    /* bad figures */
  sw_cengine_strip_arrival(c.ce, id, 800e3, -1.0);
  sw_cengine_strip_arrival(c.ce, 99, 800e3, 6.4);
  assert_true(sw_cengine_link(c.ce, id) == 12.5e3);
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 0);
  for (int i = 0; i < 8; i++)
    sw_cengine_strip_arrival(c.ce, id, 800e3, 6.4);
  assert_true(fabs(sw_cengine_link(c.ce, id) - 125e3) < 1.0);
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 1);
  /* Slow arrivals with fast writes: the writes' reading stands. */
  sw_cengine_set_link(c.ce, id, 125e3);
  for (int i = 0; i < 40; i++)
    sw_cengine_strip_arrival(c.ce, id, 800e3, 64.0);
  assert_true(sw_cengine_link(c.ce, id) == 125e3);
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 1);
  /* Both slow: deflated; one strip read in a burst (memory speed) among
   * slow ones changes nothing (the median of the last five). */
  sw_cengine_set_link(c.ce, id, 12.5e3);
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 0);
  sw_cengine_strip_arrival(c.ce, id, 800e3, 0.0);
  sw_cengine_strip_arrival(c.ce, id, 800e3, 0.01);
  assert_true(fabs(sw_cengine_link(c.ce, id) - 12.5e3) < 1.0);
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 0);
  sw_cengine_strip_arrival(c.ce, id, 800e3, 0.01);   /* three of five fast: it is fast */
  assert_true(sw_cengine_link(c.ce, id) > 1e7);
  assert_int_equal(sw_cengine_strips_stored(c.ce, id), 1);
  assert_true(sw_cengine_link(c.ce, 99) == 0.0);
  cluster_free(&c);
  cluster_init(&c, 1, SW_PARTITION_WEIGHTED, 0, 1, NULL);
  sw_cengine_strip_arrival(c.ce, c.id[0], 800e3, 0.0);
  assert_true(isinf(sw_cengine_link(c.ce, c.id[0])));
  cluster_free(&c);
  /* Protocol 7: the raw path is run-coded, priced at the bytes the strips
   * would take so (counted on the deflated ones' floats).  At 15 ns a byte
   * the deflated path (3.75 + 2 x 5 ns) beats raw floats (15) but not runs
   * in 0.3 of them (4.5); at 100 Mbit/s (80 ns) runs take 24 ns against
   * 30 deflated; strips that leave nothing out price as raw. */
  const double rates[] = { 1.0 / 15e-6, 12.5e3, 1.0 / 15e-6 };
  const double runs[] = { 0.3 * raw, 0.3 * raw, raw };
  for (int k = 0; k < 3; k++) {
    cluster_init(&c, 1, SW_PARTITION_WEIGHTED, 0, 1, NULL);
    sw_cengine_set_link(c.ce, c.id[0], rates[k]);
    for (int i = 0; i < 8; i++)
      sw_cengine_strip_body(c.ce, c.id[0], raw, wire, 4.0, 12.0, 1, runs[k]);
    assert_int_equal(sw_cengine_strips_stored(c.ce, c.id[0]), k < 2);
    sw_cengine_strip_body(c.ce, c.id[0], raw, wire, 4.0, 12.0, 1, NAN);   /* ignored */
    sw_cengine_strip_body(c.ce, c.id[0], raw, wire, 4.0, 12.0, 1, 0.0);
    assert_int_equal(sw_cengine_strips_stored(c.ce, c.id[0]), k < 2);
    cluster_free(&c);
  }
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_bit_identical),
    cmocka_unit_test_teardown(test_bands_orbit_drops, bands_off),
    cmocka_unit_test_teardown(test_bands_faults, bands_off),
    cmocka_unit_test_teardown(test_bands_refused, bands_off),
    cmocka_unit_test_teardown(test_bands_auto, bands_off),
    cmocka_unit_test(test_patient_frame),
    cmocka_unit_test(test_clip_planes),
    cmocka_unit_test(test_lost_worker),
    cmocka_unit_test(test_orbit_resends_little),
    cmocka_unit_test(test_plan_equals_full),
    cmocka_unit_test(test_weighted_speeds),
    cmocka_unit_test(test_partial_methods),
    cmocka_unit_test(test_partial_lost_worker),
    cmocka_unit_test(test_partial_empty_share),
    cmocka_unit_test(test_partial_steady),
    cmocka_unit_test(test_partial_sticks),
    cmocka_unit_test(test_partial_reassigned),
    cmocka_unit_test(test_reissue_then_drop),
    cmocka_unit_test(test_reissue),
    cmocka_unit_test(test_rows_bounded),
    cmocka_unit_test(test_speed_sustained),
    cmocka_unit_test(test_speed_late_strip),
    cmocka_unit_test(test_speed_quota_report),
    cmocka_unit_test(test_speed_quota_stall),
    cmocka_unit_test(test_speed_fixed_part),
    cmocka_unit_test(test_speed_tau),
    cmocka_unit_test(test_speed_kind),
    cmocka_unit_test(test_speed_mixed_axes),
    cmocka_unit_test(test_cost_background),
    cmocka_unit_test(test_rows_deflated_once),
    cmocka_unit_test(test_pipelined_memory),
    cmocka_unit_test(test_rows_threads_and_stored),
    cmocka_unit_test(test_rows_by_link),
    cmocka_unit_test(test_prefetch),
    cmocka_unit_test(test_shares_dead_band),
    cmocka_unit_test(test_strips_by_link),
  };
  /* SW_TEST_FILTER=NAME runs the tests it matches (cmocka's pattern). */
  const char *only = getenv("SW_TEST_FILTER");
  if (only != NULL && *only)
    cmocka_set_test_filter(only);
  return cmocka_run_group_tests_name("cluster (in memory)", tests, NULL, NULL);
}
