/* test_partition.c: the socket-free partition and merge logic (sw_partition.h):
 * per-scanline costs against the compositor's own counts, the rows a strip
 * reads, strip partitions (m3, m4, weighted) and their merge bit for bit,
 * the speed model, m4's geometry against the paper's printed formulas, and
 * the "over" algebra of m1 (slice partition, binary swap) and m2 (volume
 * partition, overlapping strips) on synthetic and on rendered partials. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "m4_paper.h"
#include "sw_test.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sw_camera.h"
#include "sw_classify.h"
#include "sw_composite.h"
#include "sw_factor.h"
#include "sw_bswap.h"
#include "sw_partition.h"
#include "sw_tf.h"
#include "sw_planes.h"
#include "sw_volume.h"

/* ---- Fixtures: a classified volume and one view's compositing job ---- */

typedef struct {
  sw_volume *vol;
  sw_classifier cls;
  sw_encoding *enc[3];
  int depth, substeps, shade;
  float *tab_full, *tab_half;
  double tab_delta;
} scene;

typedef struct {
  scene *sc;
  sw_factor f;
  sw_slice_place *place;
  sw_composite_job job;
  sw_composite_scratch scr;
  size_t row_floats, inter_floats;
} frame;

static const char *RAMP_TF = "0 0 0\n40 0 0\n80 0.05 0.5\n160 0.3 0.8\n255 0.8 1\n";
static const char *RGB_TF = "0 0 0 0 0\n60 0 0.2 0.1 0\n120 0.2 1 0.6 0.4\n255 0.9 1 1 1\n";

static void *
xcalloc(size_t n, size_t size)
{
  void *p = calloc(n ? n : 1, size);
  assert_non_null(p);
  return p;
}

static void
scene_init(scene *sc, sw_volume *vol, sw_tf *tf, int substeps, int shade)
{
  sw_diag d = { "" };
  memset(sc, 0, sizeof *sc);
  sc->vol = vol;
  sc->substeps = substeps;
  sc->depth = substeps > 1 ? 2 : 1;
  sc->shade = shade;
  sc->tab_delta = -1.0;
  if (sw_classifier_init(&sc->cls, vol, tf, 0, &d) != 0)
    fail_msg("classifier: %s", d.msg);
  sw_tf_free(tf);
}

static scene *
scene_phantom(size_t n, const char *tf_text, int substeps, int shade)
{
  sw_volume *vol = NULL;
  sw_tf *tf = NULL;
  sw_diag d = { "" };
  if (sw_volume_phantom(&vol, n, &d) != 0)
    fail_msg("phantom: %s", d.msg);
  if (sw_tf_parse(&tf, tf_text, strlen(tf_text), "test.tf", &d) != 0)
    fail_msg("tf: %s", d.msg);
  scene *sc = xcalloc(1, sizeof *sc);
  scene_init(sc, vol, tf, substeps, shade);
  return sc;
}

static void
scene_free(scene *sc)
{
  for (int a = 0; a < 3; a++)
    sw_encoding_free(sc->enc[a]);
  sw_classifier_destroy(&sc->cls);
  free(sc->tab_full);
  free(sc->tab_half);
  sw_volume_free(sc->vol);
  free(sc);
}

/* The renderer's opacity-corrected tables (frame.c's sw__frame_tables). */
static void
scene_tables(scene *sc, double delta)
{
  if (sc->tab_full != NULL && sc->tab_delta == delta)
    return;
  size_t bins = sc->cls.bins, stride = 1 + (size_t)sc->cls.channels;
  free(sc->tab_full);
  free(sc->tab_half);
  sc->tab_full = xcalloc(bins * stride, sizeof(float));
  sc->tab_half = xcalloc(bins * stride, sizeof(float));
  for (size_t b = 0; b < bins; b++) {
    double a = sc->cls.alpha[b];
    double l = a < 1.0 ? log1p(-a) : -INFINITY;
    double af = a > 0 ? -expm1(delta * l) : 0.0;
    double ah = a > 0 ? -expm1(0.5 * delta * l) : 0.0;
    float *f = sc->tab_full + b * stride, *h = sc->tab_half + b * stride;
    f[0] = (float)af;
    h[0] = (float)ah;
    for (size_t c = 0; c < stride - 1; c++) {
      double col = sc->cls.color[b * (stride - 1) + c];
      f[1 + c] = (float)(af * col);
      h[1 + c] = (float)(ah * col);
    }
  }
  sc->tab_delta = delta;
}

static void
frame_init(frame *fr, scene *sc, double az, double el, int size, double supersample,
           float stop_alpha)
{
  sw_diag d = { "" };
  sw_view view = { az, el, size, size, 1.0 };
  sw_camera cam;
  if (sw_camera_setup(&cam, &view, sc->vol->dims, sc->vol->spacing, &d) != 0)
    fail_msg("camera: %s", d.msg);
  memset(fr, 0, sizeof *fr);
  fr->sc = sc;
  if (sw_factor_view(&fr->f, &cam, sc->vol->dims, sc->vol->spacing, supersample, &d) != 0)
    fail_msg("%s", d.msg);
  int axis = fr->f.axis;
  if (sc->enc[axis] == NULL &&
      sw_encoding_build(&sc->enc[axis], sc->vol, &sc->cls, axis, sc->depth, sc->shade, &d) != 0)
    fail_msg("encode: %s", d.msg);
  fr->place = xcalloc(fr->f.n[2], sizeof *fr->place);
  for (size_t k = 0; k < fr->f.n[2]; k++)
    sw_factor_slice(&fr->f, k, &fr->place[k]);
  scene_tables(sc, sc->depth == 2 ? fr->f.delta / sc->substeps : fr->f.delta);
  fr->job = (sw_composite_job){
    .enc = sc->enc[axis], .f = &fr->f, .place = fr->place,
    .tab_full = sc->tab_full, .tab_half = sc->tab_half,
    .channels = sc->cls.channels, .shade = sc->shade, .substeps = sc->substeps,
    .tscale = sc->cls.tscale, .stop_alpha = stop_alpha,
    .eye = { (float)fr->f.eye[0], (float)fr->f.eye[1], (float)fr->f.eye[2] },
  };
  fr->scr.alpha = xcalloc(SW_COMPOSITE_BLOCK * (size_t)fr->f.width, sizeof(float));
  fr->scr.next = xcalloc(SW_COMPOSITE_BLOCK * ((size_t)fr->f.width + 1), sizeof(uint32_t));
  fr->row_floats = (size_t)fr->f.width * (size_t)sc->cls.channels;
  fr->inter_floats = fr->row_floats * (size_t)fr->f.height;
}

static void
frame_free(frame *fr)
{
  free(fr->place);
  free(fr->scr.alpha);
  free(fr->scr.next);
}

static const sw_encoding *
frame_enc(const frame *fr)
{
  return fr->job.enc;
}

/* A copy of e whose rows outside keep are empty (rows points into `rows`). */
static sw_encoding
restricted(const sw_encoding *e, const uint8_t *keep, sw_enc_row *rows)
{
  sw_encoding r = *e;
  for (size_t i = 0; i < e->nrows; i++)
    rows[i] = keep[i] ? e->rows[i] : (sw_enc_row){ 0 };
  r.rows = rows;
  return r;
}

/* Renders [v0, v1) with encoding enc (the frame's when NULL), opacity into
 * alpha when it is not NULL. */
static void
render_a(frame *fr, const sw_encoding *enc, int v0, int v1, float *inter, float *alpha,
         sw_composite_stats *st)
{
  sw_composite_job job = fr->job;
  if (enc != NULL)
    job.enc = enc;
  sw_composite_stats dummy = { 0, 0, 0, 0 };
  sw_composite_rows(&job, v0, v1, inter, alpha, &fr->scr, st != NULL ? st : &dummy);
}

static void
render(frame *fr, const sw_encoding *enc, int v0, int v1, float *inter, sw_composite_stats *st)
{
  render_a(fr, enc, v0, v1, inter, NULL, st);
}

/* The partial image (C, A) of enc over the whole intermediate image. */
static void
render_partial(frame *fr, const sw_encoding *enc, float *C, float *A)
{
  render_a(fr, enc, 0, fr->f.height, C, A, NULL);
}

static const double VIEWS[][2] = { { 0, 0 },   { 45, 0 },   { 90, 0 },    { 30, 20 },
                                   { 0, 60 },  { 0, -60 },  { 135, -30 }, { 200, 35 },
                                   { 60, 75 }, { -20, -45 } };
#define NVIEWS (sizeof VIEWS / sizeof VIEWS[0])
static const int PS[] = { 1, 2, 3, 4, 5, 8 };
#define NPS (sizeof PS / sizeof PS[0])

static double
sum_range(const double *c, int v0, int v1)
{
  double s = 0.0;
  for (int v = v0; v < v1; v++)
    s += c[v];
  return s;
}

/* max over workers of (cost / speed) over the ideal total / sum(speed). */
static double
imbalance(const sw_strip *s, int p, const double *cost, const double *speed)
{
  double total = 0.0, ssum = 0.0, worst = 0.0;
  for (int w = 0; w < p; w++) {
    double sp = speed != NULL ? speed[w] : 1.0;
    double c = sum_range(cost, s[w].v0, s[w].v1);
    total += c;
    ssum += sp;
    if (sp > 0.0 && c / sp > worst)
      worst = c / sp;
  }
  return total > 0.0 ? worst / (total / ssum) : 1.0;
}

/* ---- 1. Costs ---- */

static void
check_costs(scene *sc, double az, double el, double ss)
{
  frame fr;
  /* No early termination: the compositor counts every run exactly. */
  frame_init(&fr, sc, az, el, 64, ss, 2.0f);
  double *cost = xcalloc((size_t)fr.f.height, sizeof *cost);
  double *lcost = xcalloc(frame_enc(&fr)->layers, sizeof *lcost);
  float *inter = xcalloc(fr.inter_floats, sizeof *inter);
  sw_partition_costs(frame_enc(&fr), &fr.f, fr.place, sc->substeps, cost);
  sw_partition_layer_costs(frame_enc(&fr), &fr.f, fr.place, sc->substeps, lcost);
  uint64_t total = 0;
  for (int v = 0; v < fr.f.height; v++) {
    sw_composite_stats st = { 0, 0, 0, 0 };
    render(&fr, NULL, v, v + 1, inter, &st);
    if ((double)st.run_pixels != cost[v])
      fail_msg("az %g el %g depth %d: scanline %d costs %.0f, the compositor took %llu", az, el,
               sc->depth, v, cost[v], (unsigned long long)st.run_pixels);
    total += st.run_pixels;
  }
  assert_true(total > 0);
  assert_true(sum_range(lcost, 0, (int)frame_enc(&fr)->layers) == (double)total);
  free(cost);
  free(lcost);
  free(inter);
  frame_free(&fr);
}

static void
test_costs_match_run_pixels(void **state)
{
  (void)state;
  for (int depth = 1; depth <= 2; depth++) {
    scene *sc = scene_phantom(40, RAMP_TF, depth == 1 ? 1 : 3, 0);
    for (size_t i = 0; i < NVIEWS; i++)
      check_costs(sc, VIEWS[i][0], VIEWS[i][1], 1.0);
    scene_free(sc);
  }
  /* Anisotropic spacing and a fractional supersample: pixel scales != 1. */
  scene *sc = scene_phantom(32, RAMP_TF, 2, 0);
  sc->vol->spacing[2] = 2.0;
  for (size_t i = 0; i < NVIEWS; i += 2)
    check_costs(sc, VIEWS[i][0], VIEWS[i][1], 1.3);
  scene_free(sc);
}

/* ---- 2. Rows a strip reads ---- */

static void
test_rows_for_strip(void **state)
{
  (void)state;
  scene *sc = scene_phantom(48, RGB_TF, 1, 1);   /* shaded RGB: codes and gradient codes */
  for (size_t i = 0; i < NVIEWS; i++) {
    frame fr;
    frame_init(&fr, sc, VIEWS[i][0], VIEWS[i][1], 64, 1.0, 0.995f);
    const sw_encoding *e = frame_enc(&fr);
    const int H = fr.f.height;
    double *cost = xcalloc((size_t)H, sizeof *cost);
    sw_partition_costs(e, &fr.f, fr.place, sc->substeps, cost);
    float *full = xcalloc(fr.inter_floats, sizeof *full);
    float *part = xcalloc(fr.inter_floats, sizeof *part);
    uint8_t *need = xcalloc(e->nrows, 1);
    sw_enc_row *rows = xcalloc(e->nrows, sizeof *rows);
    render(&fr, NULL, 0, H, full, NULL);
    for (size_t pi = 0; pi < NPS; pi++) {
      int p = PS[pi];
      sw_strip s[8];
      assert_int_equal(sw_partition_weighted(s, p, cost, H, NULL), 0);
      size_t sum_marked = 0;
      for (int w = 0; w < p; w++) {
        size_t marked =
            sw_partition_rows_for_strip(e, &fr.f, fr.place, sc->substeps, s[w].v0, s[w].v1, need);
        sum_marked += marked;
        sw_encoding r = restricted(e, need, rows);
        memset(part, 0xff, fr.inter_floats * sizeof *part);
        render(&fr, &r, s[w].v0, s[w].v1, part, NULL);
        size_t off = (size_t)s[w].v0 * fr.row_floats;
        size_t len = (size_t)(s[w].v1 - s[w].v0) * fr.row_floats;
        if (len && memcmp(part + off, full + off, len * sizeof *part) != 0)
          fail_msg("az %g el %g p %d: strip %d [%d, %d) differs with only its rows",
                   VIEWS[i][0], VIEWS[i][1], p, w, s[w].v0, s[w].v1);
      }
      if (p == 1) {
        size_t nonempty = 0;
        for (size_t row = 0; row < e->nrows; row++)
          nonempty += e->rows[row].nruns != 0;
        assert_true(sum_marked == nonempty);   /* the whole image reads every row */
      }
      if (p == 8)
        print_message("  az %6.1f el %5.1f: 8 strips read %zu of %zu rows in total (%.2fx one copy)\n",
                      VIEWS[i][0], VIEWS[i][1], sum_marked, e->nrows,
                      (double)sum_marked / (double)e->nrows);
    }
    free(cost);
    free(full);
    free(part);
    free(need);
    free(rows);
    frame_free(&fr);
  }
  scene_free(sc);
}

/* ---- 2b. Planning by row intervals (sw_planes.h) equals the full pass ---- */

/* On every view of an orbit: the cost of every prefix and of ranges, the
 * rows of strips, and the weighted strips (whole image and sub-ranges, as
 * a re-plan asks), from sw_planes against sw_partition's full pass over
 * every scanline and plane.  Returns the frames planned by prefix sums. */
static int
check_planes_orbit(scene *sc, double ss, int nviews)
{
  static const double EL[] = { 0, 30, 60, -30, 89, -75 };
  static const double SPEEDS[][5] = { { 1, 1, 1, 1, 1 }, { 3, 1, 0.5, 2, 1 }, { 1, 0, 2, 0, 1 } };
  sw_planes_axis ax[3];
  memset(ax, 0, sizeof ax);
  sw_planes_frame pf;
  memset(&pf, 0, sizeof pf);
  sw_diag d = { "" };
  int unit = 0;
  for (int i = 0; i < nviews; i++) {
    frame fr;
    frame_init(&fr, sc, 360.0 * i / nviews + 7.5, EL[i % 6], 64, ss, 0.995f);
    const sw_encoding *e = frame_enc(&fr);
    const int H = fr.f.height, a = fr.f.axis;
    if (ax[a].enc != e)
      assert_int_equal(sw_planes_axis_build(&ax[a], e, &d), 0);
    double *cost = xcalloc((size_t)H, sizeof *cost);
    sw_partition_costs(e, &fr.f, fr.place, sc->substeps, cost);
    uint8_t *need = xcalloc(e->nrows, 1);
    sw_rowspan *span = xcalloc(e->layers, sizeof *span);
    /* Samples, then a cost of rows, runs and scanlines too (sw_cost.h:
     * coefficients as a fit gives them), then m4's footprint. */
    double *terms = xcalloc((size_t)SW_COST_TERMS * (size_t)H, sizeof *terms);
    sw_partition_cost_terms(e, &fr.f, fr.place, sc->substeps, terms);
    /* Passes 3 and 4: 0 and 1 with the samples weighed (sw_planes_tau):
     * three segments and a rest, each scanline's samples term times its
     * factor. */
    sw_planes_tau tau = { .n = 3, .v0 = { H / 7, H / 3, H / 2 }, .v1 = { H / 4, H / 2, H },
                          .tau = { 3 * SW_PLANES_TAU_ONE / 2, 1, 5 * SW_PLANES_TAU_ONE },
                          .rest = SW_PLANES_TAU_ONE / 4 };
    for (int pass = 0; pass <= 4; pass++) {
      const int m4 = pass == 2, weighed = pass >= 3;
      sw_cost_model model;
      sw_cost_model_samples(&model);
      if (pass == 1 || pass == 4) {
        model.q[SW_COST_ROWS] = 37;
        model.q[SW_COST_RUNS] = 5;
        model.q[SW_COST_LINES] = 1234;
      }
      sw_cost_model_apply(&model, terms, H, cost);
      if (m4)
        sw_partition_footprint(e, &fr.f, fr.place, sc->substeps, SW_FOOTPRINT_DENSITY, cost);
      assert_int_equal(sw_planes_frame_set(&pf, &ax[a], &fr.f, fr.place, sc->substeps,
                                           m4 ? cost : NULL, &model, &d), 0);
      if (weighed) {
        for (int v = 0; v < H; v++) {
          int32_t t = tau.rest;
          for (int k = 0; k < tau.n; k++)
            if (v >= tau.v0[k] && v < tau.v1[k])
              t = tau.tau[k];
          cost[v] += terms[(size_t)SW_COST_SAMPLES * H + v] * (double)(t - SW_PLANES_TAU_ONE) /
                     SW_PLANES_TAU_ONE;
        }
        /* Segments out of order, past the image, or a factor of 0: refused,
         * the frame left with none. */
        sw_planes_tau bad = tau;
        bad.v0[1] = bad.v1[0] - 1;
        assert_int_equal(sw_planes_frame_tau(&pf, &bad), SW_EINVAL);
        bad = tau;
        bad.v1[2] = H + 1;
        assert_int_equal(sw_planes_frame_tau(&pf, &bad), SW_EINVAL);
        bad = tau;
        bad.tau[0] = 0;
        assert_int_equal(sw_planes_frame_tau(&pf, &bad), SW_EINVAL);
        assert_true(pf.tau.n == 0 && pf.tau.rest == 0);
        assert_int_equal(sw_planes_frame_tau(&pf, &tau), 0);
      }
      if (!m4)
        assert_true(sw_planes_samples(&pf, 0, H) == sum_range(terms, 0, H));
      unit += pf.unit;
      double pre = 0.0;
      for (int v = 0; v <= H; v++) {
        if (sw_planes_cost(&pf, 0, v) != pre)
          fail_msg("view %d pass %d: the cost of [0, %d) is %.0f, the full pass %.0f", i, pass, v,
                   sw_planes_cost(&pf, 0, v), pre);
        if (v < H)
          pre += cost[v];
      }
      for (int v0 = 0; v0 < H; v0 += 7)
        assert_true(sw_planes_cost(&pf, v0, v0 + 13) == sum_range(cost, v0, v0 + 13 < H ? v0 + 13 : H));
      for (size_t pi = 0; pi < NPS; pi++)
        for (size_t si = 0; si < 3; si++) {
          const int p = PS[pi] < 5 ? PS[pi] : 5;
          const int ranges[3][2] = { { 0, H }, { H / 5, H - H / 3 }, { H / 2, H / 2 + 1 } };
          for (int r = 0; r < 3; r++) {
            sw_strip want[8], got[8];
            int v0 = ranges[r][0], v1 = ranges[r][1];
            assert_int_equal(sw_partition_weighted(want, p, cost + v0, v1 - v0, SPEEDS[si]), 0);
            assert_int_equal(sw_planes_weighted(got, p, &pf, v0, v1, SPEEDS[si]), 0);
            for (int w = 0; w < p; w++)
              if (got[w].v0 != want[w].v0 || got[w].v1 != want[w].v1)
                fail_msg("view %d pass %d p %d speeds %zu range %d: strip %d is [%d, %d), the full "
                         "split [%d, %d)", i, pass, p, si, r, w, got[w].v0, got[w].v1, want[w].v0,
                         want[w].v1);
          }
        }
    }
    /* Rows of strips: the weighted ones and single scanlines. */
    sw_strip s[5];
    assert_int_equal(sw_partition_weighted(s, 5, cost, H, NULL), 0);
    for (int t = 0; t < 5 + H; t += 1) {
      int v0 = t < 5 ? s[t].v0 : t - 5, v1 = t < 5 ? s[t].v1 : t - 4;
      sw_partition_rows_for_strip(e, &fr.f, fr.place, sc->substeps, v0, v1, need);
      sw_planes_strip_rows(&pf, v0, v1, span);
      const size_t nj = e->n[1];
      for (size_t k = 0; k < e->layers; k++)
        for (size_t j = 0; j < nj; j++) {
          size_t row = k * nj + j;
          int in = (long)j >= span[k].lo && (long)j < span[k].hi && e->rows[row].nruns != 0;
          if (in != need[row])
            fail_msg("view %d strip [%d, %d): row %zu of layer %zu is %s by the intervals, %s "
                     "by the full pass", i, v0, v1, j, k, in ? "read" : "not read",
                     need[row] ? "read" : "not read");
        }
    }
    free(cost);
    free(terms);
    free(need);
    free(span);
    frame_free(&fr);
  }
  sw_planes_frame_free(&pf);
  for (int a = 0; a < 3; a++)
    sw_planes_axis_free(&ax[a]);
  return unit;
}

static void
test_planes_equal_full(void **state)
{
  (void)state;
  /* One pixel per voxel (by prefix sums), slices and slabs. */
  scene *sc = scene_phantom(40, RAMP_TF, 1, 0);
  int unit = check_planes_orbit(sc, 1.0, 36);
  scene_free(sc);
  sc = scene_phantom(33, RGB_TF, 3, 1);
  unit += check_planes_orbit(sc, 1.0, 24);
  scene_free(sc);
  /* Every voxel visible: runs reach the last cell, which a fractional
   * offset leaves out. */
  sc = scene_phantom(30, "0 0.05 0.4\n255 0.8 1\n", 1, 0);
  unit += check_planes_orbit(sc, 1.0, 24);
  scene_free(sc);
  print_message("  unit pixel scale: %d of 84 frames by prefix sums\n", unit);
  assert_true(unit >= 70);
  /* Two pixels a voxel along one axis (spacing 1:1:2, as cthead): by prefix
   * sums on whole scales, every voxel visible too; a fractional supersample
   * takes the per-scanline path.  Same answers. */
  sc = scene_phantom(32, RAMP_TF, 2, 0);
  sc->vol->spacing[2] = 2.0;
  int two = check_planes_orbit(sc, 1.0, 12);
  assert_int_equal(check_planes_orbit(sc, 1.3, 12), 0);
  scene_free(sc);
  sc = scene_phantom(30, "0 0.05 0.4\n255 0.8 1\n", 1, 0);
  sc->vol->spacing[2] = 2.0;
  two += check_planes_orbit(sc, 1.0, 24);
  scene_free(sc);
  print_message("  spacing 1:1:2: %d of 36 frames by prefix sums\n", two);
  assert_true(two >= 30);
}

/* In an orbit of 1-degree steps a worker keeping its rows is sent little. */
static void
test_rows_missing_orbit(void **state)
{
  (void)state;
  scene *sc = scene_phantom(64, RAMP_TF, 1, 0);
  frame fr;
  frame_init(&fr, sc, 10, 15, 96, 1.0, 0.995f);
  const sw_encoding *e = frame_enc(&fr);
  uint8_t *need = xcalloc(e->nrows, 1), *has = xcalloc(e->nrows, 1);
  uint8_t *missing = xcalloc(e->nrows, 1);
  size_t first = 0, later = 0, nonempty = 0;
  for (size_t row = 0; row < e->nrows; row++)
    nonempty += e->rows[row].nruns != 0;
  for (int step = 0; step < 10; step++) {
    if (step > 0) {
      frame_free(&fr);
      frame_init(&fr, sc, 10 + step, 15, 96, 1.0, 0.995f);
      assert_ptr_equal(frame_enc(&fr), e);   /* same principal axis */
    }
    const int H = fr.f.height;
    sw_strip s[3];
    assert_int_equal(sw_partition_equal(s, 3, H), 0);
    /* Worker 1 of 3, the middle strip. */
    size_t n = sw_partition_rows_for_strip(e, &fr.f, fr.place, 1, s[1].v0, s[1].v1, need);
    size_t m = sw_partition_rows_missing(missing, need, has, e->nrows);
    for (size_t row = 0; row < e->nrows; row++) {
      assert_true(!need[row] || has[row] || missing[row]);
      assert_true(!missing[row] || (need[row] && !has[row]));
      has[row] |= missing[row];
    }
    if (step == 0) {
      assert_true(m == n);
      first = m;
    } else {
      later += m;
    }
  }
  print_message("  orbit, worker 1 of 3: first frame %zu rows (of %zu non-empty), then %.1f rows a "
                "frame\n",
                first, nonempty, (double)later / 9.0);
  assert_true((double)later / 9.0 < 0.2 * (double)first);
  free(need);
  free(has);
  free(missing);
  frame_free(&fr);
  scene_free(sc);
}

/* ---- 3. Strip partitions ---- */

static void
test_strip_partitions(void **state)
{
  (void)state;
  scene *sc = scene_phantom(64, RAMP_TF, 1, 0);
  for (size_t i = 0; i < NVIEWS; i++) {
    frame fr;
    frame_init(&fr, sc, VIEWS[i][0], VIEWS[i][1], 96, 1.0, 0.995f);
    const int H = fr.f.height;
    double *cost = xcalloc((size_t)H, sizeof *cost), *area = xcalloc((size_t)H, sizeof *area);
    sw_partition_costs(frame_enc(&fr), &fr.f, fr.place, 1, cost);
    sw_partition_footprint(frame_enc(&fr), &fr.f, fr.place, 1, SW_FOOTPRINT_DENSITY, area);
    for (size_t pi = 0; pi < NPS; pi++) {
      int p = PS[pi];
      sw_strip s[8];
      double speed[8];
      for (int w = 0; w < p; w++)
        speed[w] = 1.0 + w % 3;
      assert_int_equal(sw_partition_equal(s, p, H), 0);
      assert_int_equal(sw_partition_strips_check(s, p, H), 0);
      for (int w = 0; w < p; w++)
        assert_true(abs((s[w].v1 - s[w].v0) - H / p) <= 1);
      assert_int_equal(sw_partition_weighted(s, p, area, H, NULL), 0);   /* m4 */
      assert_int_equal(sw_partition_strips_check(s, p, H), 0);
      assert_int_equal(sw_partition_weighted(s, p, cost, H, speed), 0);
      assert_int_equal(sw_partition_strips_check(s, p, H), 0);
      assert_int_equal(sw_partition_strips_cover_once(s, (size_t)p, H), 0);
      if (p == 1)
        assert_true(s[0].v0 == 0 && s[0].v1 == H);
      /* Each boundary is the nearest prefix: a share is off by at most one
       * scanline's cost. */
      double total = sum_range(cost, 0, H), cmax = 0.0, ssum = 0.0, cum = 0.0;
      for (int v = 0; v < H; v++)
        cmax = fmax(cmax, cost[v]);
      for (int w = 0; w < p; w++)
        ssum += speed[w];
      for (int w = 0; w < p - 1; w++) {
        cum += speed[w];
        double got = sum_range(cost, 0, s[w].v1), want = total * cum / ssum;
        assert_true(fabs(got - want) <= 0.5 * cmax + 1e-9);
      }
      /* A zero-speed worker gets nothing, wherever it is. */
      for (int z = 0; z < p && p > 1; z++) {
        double sp[8];
        for (int w = 0; w < p; w++)
          sp[w] = w == z ? 0.0 : speed[w];
        assert_int_equal(sw_partition_weighted(s, p, cost, H, sp), 0);
        assert_int_equal(sw_partition_strips_check(s, p, H), 0);
        assert_int_equal(s[z].v0, s[z].v1);
      }
      /* Deterministic. */
      sw_strip s2[8];
      assert_int_equal(sw_partition_weighted(s, p, cost, H, speed), 0);
      assert_int_equal(sw_partition_weighted(s2, p, cost, H, speed), 0);
      assert_memory_equal(s, s2, (size_t)p * sizeof *s);
    }
    free(cost);
    free(area);
    frame_free(&fr);
  }
  scene_free(sc);
}

static void
test_weighted_edge_cases(void **state)
{
  (void)state;
  sw_strip s[8];
  /* Zero costs everywhere: every scanline counts as 1 (speed-proportional). */
  double zero[12] = { 0 };
  double sp2[2] = { 1, 2 };
  assert_int_equal(sw_partition_weighted(s, 2, zero, 12, sp2), 0);
  assert_true(s[0].v0 == 0 && s[0].v1 == 4 && s[1].v1 == 12);
  /* Zero-cost scanlines between two objects are split down the middle. */
  double gap[10] = { 5, 5, 0, 0, 0, 0, 0, 0, 5, 5 };
  assert_int_equal(sw_partition_weighted(s, 2, gap, 10, NULL), 0);
  assert_int_equal(s[0].v1, 5);
  /* Empty margins go with the outer strips. */
  double margin[10] = { 0, 0, 0, 4, 4, 4, 4, 0, 0, 0 };
  assert_int_equal(sw_partition_weighted(s, 2, margin, 10, NULL), 0);
  assert_int_equal(s[0].v1, 5);
  assert_int_equal(sw_partition_strips_check(s, 2, 10), 0);
  /* More workers than scanlines: some strips are empty, still a partition. */
  double three[3] = { 1, 1, 1 };
  assert_int_equal(sw_partition_weighted(s, 8, three, 3, NULL), 0);
  assert_int_equal(sw_partition_strips_check(s, 8, 3), 0);
  assert_int_equal(sw_partition_equal(s, 8, 3), 0);
  assert_int_equal(sw_partition_strips_check(s, 8, 3), 0);
  /* A height of 0. */
  assert_int_equal(sw_partition_weighted(s, 3, NULL, 0, NULL), 0);
  assert_int_equal(sw_partition_strips_check(s, 3, 0), 0);
  /* Bad arguments. */
  double bad[3] = { 1, -1, 1 }, nan3[3] = { 1, NAN, 1 }, zs[2] = { 0, 0 }, neg[2] = { 1, -2 };
  assert_int_equal(sw_partition_weighted(s, 0, three, 3, NULL), SW_EINVAL);
  assert_int_equal(sw_partition_weighted(s, 2, bad, 3, NULL), SW_EINVAL);
  assert_int_equal(sw_partition_weighted(s, 2, nan3, 3, NULL), SW_EINVAL);
  assert_int_equal(sw_partition_weighted(s, 2, three, 3, zs), SW_EINVAL);
  assert_int_equal(sw_partition_weighted(s, 2, three, 3, neg), SW_EINVAL);
  assert_int_equal(sw_partition_equal(s, 0, 3), SW_EINVAL);
  /* The checks reject gaps, overlaps, disorder and overruns. */
  sw_strip gapped[2] = { { 0, 4 }, { 5, 10 } }, over[2] = { { 0, 6 }, { 5, 10 } };
  sw_strip swapped[2] = { { 5, 10 }, { 0, 5 } }, beyond[2] = { { 0, 5 }, { 5, 11 } };
  assert_int_equal(sw_partition_strips_check(gapped, 2, 10), SW_EINVAL);
  assert_int_equal(sw_partition_strips_check(over, 2, 10), SW_EINVAL);
  assert_int_equal(sw_partition_strips_check(swapped, 2, 10), SW_EINVAL);
  assert_int_equal(sw_partition_strips_check(beyond, 2, 10), SW_EINVAL);
  assert_int_equal(sw_partition_strips_cover_once(swapped, 2, 10), 0);   /* any order */
  assert_int_equal(sw_partition_strips_cover_once(gapped, 2, 10), SW_EINVAL);
  assert_int_equal(sw_partition_strips_cover_once(over, 2, 10), SW_EINVAL);
  assert_int_equal(sw_partition_strips_cover_once(beyond, 2, 10), SW_EINVAL);
  sw_strip dup[3] = { { 0, 5 }, { 5, 10 }, { 0, 5 } };
  assert_int_equal(sw_partition_strips_cover_once(dup, 3, 10), SW_EINVAL);
  /* Method names. */
  for (int m = SW_PARTITION_M1; m < SW_PARTITION_LAST; m++)
    assert_int_equal(sw_partition_method_from_name(sw_partition_method_name(m)), m);
  assert_int_equal(sw_partition_method_from_name("m5"), SW_PARTITION_UNKNOWN);
  assert_string_equal(sw_partition_method_name(SW_PARTITION_LAST), "unknown");
}

static void
test_weighted_shares(void **state)
{
  (void)state;
  scene *sc = scene_phantom(64, RAMP_TF, 1, 0);
  const double sp[2] = { 1, 2 };
  for (size_t i = 0; i < NVIEWS; i++) {
    frame fr;
    frame_init(&fr, sc, VIEWS[i][0], VIEWS[i][1], 96, 1.0, 0.995f);
    const int H = fr.f.height;
    double *cost = xcalloc((size_t)H, sizeof *cost);
    sw_partition_costs(frame_enc(&fr), &fr.f, fr.place, 1, cost);
    sw_strip s[2], m3[2];
    assert_int_equal(sw_partition_weighted(s, 2, cost, H, sp), 0);
    assert_int_equal(sw_partition_equal(m3, 2, H), 0);
    double c0 = sum_range(cost, s[0].v0, s[0].v1), c1 = sum_range(cost, s[1].v0, s[1].v1);
    double ratio = c1 / c0;
    print_message("  az %6.1f el %5.1f: speeds 1:2, costs 1:%.3f (m3 imbalance %.3f, weighted "
                  "%.3f)\n",
                  VIEWS[i][0], VIEWS[i][1], ratio, imbalance(m3, 2, cost, sp),
                  imbalance(s, 2, cost, sp));
    assert_true(fabs(c0 / (c0 + c1) - 1.0 / 3.0) <= 0.1 / 3.0);
    assert_true(fabs(c1 / (c0 + c1) - 2.0 / 3.0) <= 0.1 * 2.0 / 3.0);
    free(cost);
    frame_free(&fr);
  }
  scene_free(sc);
}

/* ---- Speed model ---- */

static void
test_speed_update(void **state)
{
  (void)state;
  double s = 0.0;
  sw_partition_speed_update(&s, 1000.0, 0.0, 0.5);   /* no time: no information */
  assert_true(s == 0.0);
  sw_partition_speed_update(&s, 0.0, 3.0, 0.5);      /* empty strip */
  assert_true(s == 0.0);
  sw_partition_speed_update(&s, 1000.0, 4.0, 0.5);   /* calibration: taken as is */
  assert_true(s == 250.0);
  sw_partition_speed_update(&s, 1000.0, 2.0, 0.5);   /* 500 measured: halfway */
  assert_true(s == 375.0);
  sw_partition_speed_update(&s, 1000.0, 2.0, 7.0);   /* bad alpha: the default */
  assert_true(fabs(s - (375.0 + SW_SPEED_ALPHA * 125.0)) < 1e-12);
  sw_partition_speed_update(&s, NAN, 2.0, 0.5);
  sw_partition_speed_update(&s, 10.0, INFINITY, 0.5);
  assert_true(isfinite(s) && s > 375.0);
  /* Converges to a steady measurement. */
  for (int i = 0; i < 100; i++)
    sw_partition_speed_update(&s, 300.0, 1.0, SW_SPEED_ALPHA);
  assert_true(fabs(s - 300.0) < 1e-6);
}

/* ---- 4. Merge: strips rendered apart reproduce the frame bit for bit ---- */

static void
check_merge(scene *sc, double az, double el)
{
  frame fr;
  frame_init(&fr, sc, az, el, 96, 1.0, 0.995f);
  const sw_encoding *e = frame_enc(&fr);
  const int H = fr.f.height;
  double *cost = xcalloc((size_t)H, sizeof *cost);
  sw_partition_costs(e, &fr.f, fr.place, sc->substeps, cost);
  float *full = xcalloc(fr.inter_floats, sizeof *full);
  float *merged = xcalloc(fr.inter_floats, sizeof *merged);
  float *tmp = xcalloc(fr.inter_floats, sizeof *tmp);
  uint8_t *need = xcalloc(e->nrows, 1);
  sw_enc_row *rows = xcalloc(e->nrows, sizeof *rows);
  render(&fr, NULL, 0, H, full, NULL);
  for (size_t pi = 0; pi < NPS; pi++) {
    int p = PS[pi];
    double speed[8] = { 1, 2, 0.5, 3, 1, 0, 2, 1 };
    sw_strip s[8];
    for (int method = 0; method < 2; method++) {
      if (method == 0)
        assert_int_equal(sw_partition_equal(s, p, H), 0);
      else
        assert_int_equal(sw_partition_weighted(s, p, cost, H, p > 1 ? speed : NULL), 0);
      memset(merged, 0xff, fr.inter_floats * sizeof *merged);   /* NaN until merged */
      /* Strips arrive in reverse order. */
      for (int w = p - 1; w >= 0; w--) {
        sw_partition_rows_for_strip(e, &fr.f, fr.place, sc->substeps, s[w].v0, s[w].v1, need);
        sw_encoding r = restricted(e, need, rows);
        memset(tmp, 0xff, fr.inter_floats * sizeof *tmp);
        render(&fr, &r, s[w].v0, s[w].v1, tmp, NULL);
        sw_partition_merge_strip(merged, fr.f.width, sc->cls.channels, s[w].v0, s[w].v1,
                                 tmp + (size_t)s[w].v0 * fr.row_floats);
      }
      assert_int_equal(sw_partition_strips_cover_once(s, (size_t)p, H), 0);
      if (memcmp(merged, full, fr.inter_floats * sizeof *full) != 0)
        fail_msg("az %g el %g p %d %s: merged strips differ from the full frame", az, el, p,
                 method ? "weighted" : "m3");
    }
  }
  free(cost);
  free(full);
  free(merged);
  free(tmp);
  free(need);
  free(rows);
  frame_free(&fr);
}

static void
test_merge_bit_identical(void **state)
{
  (void)state;
  scene *gray = scene_phantom(64, RAMP_TF, 1, 0);
  scene *rgb = scene_phantom(40, RGB_TF, 3, 1);   /* slabs, shaded, RGB */
  for (size_t i = 0; i < NVIEWS; i++) {
    check_merge(gray, VIEWS[i][0], VIEWS[i][1]);
    check_merge(rgb, VIEWS[i][0], VIEWS[i][1]);
  }
  scene_free(gray);
  scene_free(rgb);
}

/* ---- m4: geometry and the paper's formulas ---- */

static void
test_m4_formulas(void **state)
{
  (void)state;
  const double n = 256.0;
  const int ps[] = { 2, 3, 4, 5, 8, 16, 32 };
  double ex[32], pa[32];
  print_message("  p    t      case  exact sizes (end, next, middle) / printed (end, next, "
                "middle), px of n = 256\n");
  for (size_t pi = 0; pi < sizeof ps / sizeof ps[0]; pi++) {
    int p = ps[pi];
    const double c = cbrt(2.0 / p);
    const double ts[] = { 0.05, 1.0 / (3.0 * p) * 4.0, 2.0 / p, 0.3, c, 0.8, 1.0, 1.5 };
    for (size_t ti = 0; ti < sizeof ts / sizeof ts[0]; ti++) {
      double t = ts[ti];
      sw_m4_exact_sizes(ex, p, n, t);
      /* The exact partition: sizes sum to the footprint, areas are equal. */
      double sum = 0.0;
      for (int w = 0; w < p; w++) {
        sum += ex[w];
        assert_true(ex[w] > 0.0);
        assert_true(fabs(ex[w] - ex[p - 1 - w]) < 1e-9 * n);   /* symmetric */
      }
      assert_true(fabs(sum - n * (1.0 + t)) < 1e-9 * n);
      if (p >= 3 && t <= 2.0 / p + 1e-12) {
        /* Small shear: (6) is exact, the middle rectangles are n/p. */
        assert_true(fabs(ex[0] - n * (t / 2 + 1.0 / p)) < 1e-9 * n);
        assert_true(fabs(ex[1] - n / p) < 1e-9 * n);
      }
      if (fabs(t - 2.0 / p) < 1e-12)
        assert_true(fabs(ex[0] - n * t) < 1e-9 * n);   /* (4): the corner triangle */
      if (t >= 2.0 / p && t <= 4.0 / p && t <= 1.0 && p >= 5) {
        assert_true(fabs(ex[0] - n * sqrt(2 * t / p)) < 1e-9 * n);   /* case 1, end */
        assert_true(fabs(ex[1] - n * (2.0 / p + t / 2 - sqrt(2 * t / p))) < 1e-9 * n);
      }
      int pc = sw_m4_paper_case(p, t);
      int err = sw_m4_paper_sizes(pa, p, n, t);
      char line[256];
      int len = snprintf(line, sizeof line, "  %-3d  %-5.3f  %d     %7.2f %7.2f %7.2f / ", p, t,
                         pc, ex[0], ex[p > 2 ? 1 : 0], ex[p / 2]);
      if (err == 0)
        snprintf(line + len, sizeof line - (size_t)len, "%9.2f %9.2f %9.2f%s", pa[0],
                 pa[p > 2 ? 1 : 0], pa[p / 2],
                 pa[p / 2] < 0 || pa[0] < 0 ? "  (negative)" : "");
      else
        snprintf(line + len, sizeof line - (size_t)len, "undefined (%s)", sw_err_name(err));
      print_message("%s\n", line);
      if (err == 0 && pc == 3 && p > 2) {
        /* Case 3 as printed sums to n (1 + 4/p - 2t) and is exact only at
         * t = 4/(3p). */
        double psum = 0.0;
        for (int w = 0; w < p; w++)
          psum += pa[w];
        assert_true(fabs(psum - n * (1.0 + 4.0 / p - 2.0 * t)) < 1e-9 * n);
      }
    }
    /* (3) and (5): undefined at p = 4 (case 2 there), negative beyond. */
    if (p == 4)
      assert_int_equal(sw_m4_paper_sizes(pa, p, n, c), SW_ERANGE);
    if (p > 4) {
      assert_int_equal(sw_m4_paper_sizes(pa, p, n, 0.5 * c), 0);
      assert_true(pa[p / 2] < 0.0);               /* (3) */
      assert_true(pa[0] > n * (1.0 + 0.5 * c));   /* (1) beyond the footprint */
      assert_int_equal(sw_m4_paper_sizes(pa, p, n, c), 0);
      assert_true(pa[p / 2] < 0.0);               /* (5) */
      double case2_end = pa[0];
      assert_int_equal(sw_m4_paper_sizes(pa, p, n, c * (1.0 - 1e-6)), 0);
      print_message("  p %d at cbrt(2/p) = %.3f: case 1 end %.1f, case 2 end %.1f (no continuity)\n",
                    p, c, pa[0], case2_end);
      assert_true(fabs(pa[0] - case2_end) > 0.1 * n);
    }
    /* Case 3 at t = 4/(3p) (which the paper assigns to case 1) is exact. */
    if (p >= 3) {
      double t = 4.0 / (3.0 * p);
      double e6 = n * (t + 1.0 / p - 0.5 * t), e7 = n * (1.0 + 2.0 / p - 3.0 * t) / (p - 2.0);
      sw_m4_exact_sizes(ex, p, n, t);
      assert_true(fabs(ex[0] - e6) < 1e-9 * n && fabs(ex[1] - e7) < 1e-9 * n);
    }
  }
  assert_int_equal(sw_m4_paper_sizes(pa, 0, n, 0.2), SW_EINVAL);
  assert_int_equal(sw_m4_paper_sizes(pa, 1, n, 0.2), 0);
  assert_true(pa[0] == n * 1.2);
  assert_int_equal(sw_m4_paper_sizes(pa, 3, n, 0.1), SW_ERANGE);   /* case 1 needs 4 parts */
  sw_m4_exact_sizes(ex, 4, n, 0.0);                                 /* no shear: n/p each */
  for (int w = 0; w < 4; w++)
    assert_true(fabs(ex[w] - n / 4) < 1e-9 * n);
}

/* On a real view the DENSITY footprint's equal-area strips match the exact
 * continuous partition of the paper's parallelogram. */
static void
test_m4_footprint(void **state)
{
  (void)state;
  scene *sc = scene_phantom(64, RAMP_TF, 1, 0);
  double worst = 0.0;
  for (size_t i = 0; i < NVIEWS; i++) {
    frame fr;
    frame_init(&fr, sc, VIEWS[i][0], VIEWS[i][1], 96, 1.0, 0.995f);
    const int H = fr.f.height;
    double *area = xcalloc((size_t)H, sizeof *area), *ext = xcalloc((size_t)H, sizeof *ext);
    double *cost = xcalloc((size_t)H, sizeof *cost);
    sw_partition_footprint(frame_enc(&fr), &fr.f, fr.place, 1, SW_FOOTPRINT_DENSITY, area);
    sw_partition_footprint(frame_enc(&fr), &fr.f, fr.place, 1, SW_FOOTPRINT_EXTENT, ext);
    sw_partition_costs(frame_enc(&fr), &fr.f, fr.place, 1, cost);
    double n, t;
    sw_m4_params(&fr.f, &n, &t);
    int first = 0;
    while (first < H && area[first] == 0.0)
      first++;
    for (size_t pi = 0; pi < NPS; pi++) {
      int p = PS[pi];
      sw_strip s[8], sx[8], m3[8];
      double ex[8];
      assert_int_equal(sw_partition_weighted(s, p, area, H, NULL), 0);
      assert_int_equal(sw_partition_weighted(sx, p, ext, H, NULL), 0);
      assert_int_equal(sw_partition_equal(m3, p, H), 0);
      assert_int_equal(sw_partition_strips_check(sx, p, H), 0);
      sw_m4_exact_sizes(ex, p, n, t);
      double x = (double)first;
      for (int w = 0; w < p - 1; w++) {
        x += ex[w];
        worst = fmax(worst, fabs((double)s[w].v1 - x));
      }
      if (p == 4)
        print_message("  az %6.1f el %5.1f: n %.0f t %.3f, p 4 cost imbalance: m3 %.3f, m4 "
                      "%.3f, m4 by extent %.3f\n",
                      VIEWS[i][0], VIEWS[i][1], n, t, imbalance(m3, p, cost, NULL),
                      imbalance(s, p, cost, NULL), imbalance(sx, p, cost, NULL));
    }
    free(area);
    free(ext);
    free(cost);
    frame_free(&fr);
  }
  print_message("  discrete m4 boundaries within %.2f scanlines of the exact partition\n", worst);
  assert_true(worst <= 2.5);
  scene_free(sc);
}

/* ---- 5. m1 and m2: "over", binary swap, partial images ---- */

static uint32_t rng_state = 12345u;
static float
frand(void)
{
  rng_state = rng_state * 1664525u + 1013904223u;
  return (float)(rng_state >> 8) / 16777216.0f;
}

/* acc = acc over P (acc in front). */
static void
over_into_front(float *C, float *A, const float *Cb, const float *Ab, size_t npix, int ch)
{
  sw_partition_over(C, A, C, A, Cb, Ab, npix, ch);
}

static void
test_over_algebra(void **state)
{
  (void)state;
  const int ch = 3;
  const size_t npix = 257;
  float c[3][3 * 257], a[3][257];
  for (int i = 0; i < 3; i++)
    for (size_t x = 0; x < npix; x++) {
      a[i][x] = x % 7 == 0 ? 0.0f : (x % 11 == 0 ? 1.0f : frand());
      for (int q = 0; q < ch; q++)
        c[i][x * ch + q] = a[i][x] * frand();
    }
  float ab_c[3 * 257], ab_a[257], ba_c[3 * 257], ba_a[257], t_c[3 * 257], t_a[257];
  /* Transparent front and back are identities; an opaque front hides the back. */
  for (size_t x = 0; x < npix; x++) {
    sw_partition_over(t_c, t_a, c[0], a[0], c[1], a[1], npix, ch);
    if (a[0][x] == 0.0f) {
      assert_true(t_a[x] == a[1][x]);
      for (int q = 0; q < ch; q++)
        assert_true(t_c[x * ch + q] == c[0][x * ch + q] + c[1][x * ch + q]);
    }
    if (a[0][x] == 1.0f) {
      assert_true(t_a[x] == 1.0f);
      for (int q = 0; q < ch; q++)
        assert_true(t_c[x * ch + q] == c[0][x * ch + q]);
    }
  }
  /* Not commutative. */
  sw_partition_over(ab_c, ab_a, c[0], a[0], c[1], a[1], npix, ch);
  sw_partition_over(ba_c, ba_a, c[1], a[1], c[0], a[0], npix, ch);
  assert_true(memcmp(ab_c, ba_c, sizeof ab_c) != 0);
  /* Associative (to rounding): (0 over 1) over 2 == 0 over (1 over 2). */
  float l_c[3 * 257], l_a[257], r_c[3 * 257], r_a[257];
  sw_partition_over(l_c, l_a, ab_c, ab_a, c[2], a[2], npix, ch);
  sw_partition_over(r_c, r_a, c[1], a[1], c[2], a[2], npix, ch);
  sw_partition_over(r_c, r_a, c[0], a[0], r_c, r_a, npix, ch);   /* dst aliases back */
  for (size_t x = 0; x < npix; x++) {
    assert_true(fabsf(l_a[x] - r_a[x]) <= 1e-6f);
    for (int q = 0; q < ch; q++)
      assert_true(fabsf(l_c[x * ch + q] - r_c[x * ch + q]) <= 1e-6f);
  }
  /* On rows [5, 9) of a 16 x 16 image only. */
  float fc[256], fa[256], bc[256], ba[256], dc[256], da[256];
  for (int x = 0; x < 256; x++) {
    fa[x] = frand();
    fc[x] = fa[x] * frand();
    ba[x] = frand();
    bc[x] = ba[x] * frand();
    dc[x] = da[x] = -1.0f;
  }
  sw_partition_over_rows(dc, da, fc, fa, bc, ba, 16, 1, 5, 9);
  for (int x = 0; x < 256; x++) {
    int in = x / 16 >= 5 && x / 16 < 9;
    if (!in) {
      assert_true(dc[x] == -1.0f && da[x] == -1.0f);
    } else {
      assert_true(dc[x] == fc[x] + (1.0f - fa[x]) * bc[x]);
      assert_true(da[x] == fa[x] + (1.0f - fa[x]) * ba[x]);
    }
  }
}

/* Binary swap over p partial images (C, A) of width x height; returns the
 * result assembled from the final regions.  `reversed` makes the wrong
 * partner the front. */
static void
binary_swap(int p, int width, int height, int ch, float **C, float **A, float *outC,
            float *outA, int reversed)
{
  const size_t npix = (size_t)width * (size_t)height;
  int m = sw_bswap_rounds(p);
  assert_true(m >= 0);
  float **sC = xcalloc((size_t)p, sizeof *sC), **sA = xcalloc((size_t)p, sizeof *sA);
  for (int w = 0; w < p; w++) {
    sC[w] = xcalloc(npix * (size_t)ch, sizeof(float));
    sA[w] = xcalloc(npix, sizeof(float));
  }
  for (int r = 0; r < m; r++) {
    /* Everyone sends at once: snapshot. */
    for (int w = 0; w < p; w++) {
      memcpy(sC[w], C[w], npix * (size_t)ch * sizeof(float));
      memcpy(sA[w], A[w], npix * sizeof(float));
    }
    for (int w = 0; w < p; w++) {
      sw_bswap_step st, pst;
      assert_int_equal(sw_bswap_step_at(&st, p, height, w, r), 0);
      assert_int_equal(sw_bswap_step_at(&pst, p, height, st.partner, r), 0);
      assert_int_equal(pst.partner, w);
      assert_int_equal(pst.front, !st.front);
      assert_memory_equal(&pst.send, &st.keep, sizeof st.keep);   /* it sends what I keep */
      int front = reversed ? !st.front : st.front;
      const int P = st.partner;
      if (front)
        sw_partition_over_rows(C[w], A[w], sC[w], sA[w], sC[P], sA[P], width, ch, st.keep.v0,
                               st.keep.v1);
      else
        sw_partition_over_rows(C[w], A[w], sC[P], sA[P], sC[w], sA[w], width, ch, st.keep.v0,
                               st.keep.v1);
    }
  }
  sw_strip *reg = xcalloc((size_t)p, sizeof *reg);
  for (int w = 0; w < p; w++) {
    assert_int_equal(sw_bswap_region(&reg[w], p, height, w, m), 0);
    assert_true(abs((reg[w].v1 - reg[w].v0) - height / p) <= 1);
    size_t off = (size_t)reg[w].v0 * (size_t)width, len = (size_t)(reg[w].v1 - reg[w].v0) * width;
    memcpy(outC + off * (size_t)ch, C[w] + off * (size_t)ch, len * (size_t)ch * sizeof(float));
    memcpy(outA + off, A[w] + off, len * sizeof(float));
  }
  assert_int_equal(sw_partition_strips_cover_once(reg, (size_t)p, height), 0);
  /* Ordering of final regions follows bitreverse(w). */
  for (int w = 0; w < p; w++)
    for (int w2 = 0; w2 < p; w2++) {
      int rw = 0, rw2 = 0;
      for (int b = 0; b < m; b++) {
        rw |= ((w >> b) & 1) << (m - 1 - b);
        rw2 |= ((w2 >> b) & 1) << (m - 1 - b);
      }
      if (rw < rw2)
        assert_true(reg[w].v1 <= reg[w2].v0);
    }
  for (int w = 0; w < p; w++) {
    free(sC[w]);
    free(sA[w]);
  }
  free(sC);
  free(sA);
  free(reg);
}

/* Tree-order reference: ((0 over 1) over (2 over 3)) ..., as binary swap
 * associates. */
static void
tree_over(int lo, int hi, size_t npix, int ch, float **C, float **A, float *outC, float *outA)
{
  if (hi - lo == 1) {
    memcpy(outC, C[lo], npix * (size_t)ch * sizeof(float));
    memcpy(outA, A[lo], npix * sizeof(float));
    return;
  }
  int mid = lo + (hi - lo) / 2;
  float *bC = xcalloc(npix * (size_t)ch, sizeof(float)), *bA = xcalloc(npix, sizeof(float));
  tree_over(lo, mid, npix, ch, C, A, outC, outA);
  tree_over(mid, hi, npix, ch, C, A, bC, bA);
  sw_partition_over(outC, outA, outC, outA, bC, bA, npix, ch);
  free(bC);
  free(bA);
}

static double
max_diff(const float *a, const float *b, size_t n)
{
  double m = 0.0;
  for (size_t i = 0; i < n; i++)
    m = fmax(m, fabs((double)a[i] - (double)b[i]));
  return m;
}

static void
test_binary_swap_synthetic(void **state)
{
  (void)state;
  for (int p = 3; p <= 7; p += 2)
    assert_int_equal(sw_bswap_rounds(p), SW_EINVAL);
  assert_int_equal(sw_bswap_rounds(6), SW_EINVAL);
  assert_int_equal(sw_bswap_rounds(0), SW_EINVAL);
  assert_int_equal(sw_bswap_rounds(1), 0);
  assert_int_equal(sw_bswap_rounds(8), 3);
  sw_bswap_step st;
  assert_int_equal(sw_bswap_step_at(&st, 4, 10, 0, 2), SW_EINVAL);
  assert_int_equal(sw_bswap_step_at(&st, 4, 10, 4, 0), SW_EINVAL);
  assert_int_equal(sw_bswap_step_at(&st, 3, 10, 0, 0), SW_EINVAL);
  const int W = 13, H = 37, ch = 1;
  const size_t npix = (size_t)W * H;
  for (int p = 1; p <= 8; p *= 2) {
    float *C[8], *A[8], *C0[8], *A0[8];
    for (int w = 0; w < p; w++) {
      C[w] = xcalloc(npix, sizeof(float));
      A[w] = xcalloc(npix, sizeof(float));
      C0[w] = xcalloc(npix, sizeof(float));
      A0[w] = xcalloc(npix, sizeof(float));
      for (size_t x = 0; x < npix; x++) {
        A[w][x] = frand() * 0.7f;
        C[w][x] = A[w][x] * frand();
      }
      memcpy(C0[w], C[w], npix * sizeof(float));
      memcpy(A0[w], A[w], npix * sizeof(float));
    }
    float *outC = xcalloc(npix, sizeof(float)), *outA = xcalloc(npix, sizeof(float));
    float *refC = xcalloc(npix, sizeof(float)), *refA = xcalloc(npix, sizeof(float));
    float *linC = xcalloc(npix, sizeof(float)), *linA = xcalloc(npix, sizeof(float));
    binary_swap(p, W, H, ch, C, A, outC, outA, 0);
    tree_over(0, p, npix, ch, C0, A0, refC, refA);
    assert_memory_equal(outC, refC, npix * sizeof(float));   /* bit for bit, same association */
    assert_memory_equal(outA, refA, npix * sizeof(float));
    memcpy(linC, C0[0], npix * sizeof(float));
    memcpy(linA, A0[0], npix * sizeof(float));
    for (int w = 1; w < p; w++)
      over_into_front(linC, linA, C0[w], A0[w], npix, ch);
    double dc = max_diff(outC, linC, npix), da = max_diff(outA, linA, npix);
    assert_true(dc <= 1e-6 && da <= 1e-6);
    if (p > 1) {
      /* The wrong front gives a different image. */
      for (int w = 0; w < p; w++) {
        memcpy(C[w], C0[w], npix * sizeof(float));
        memcpy(A[w], A0[w], npix * sizeof(float));
      }
      binary_swap(p, W, H, ch, C, A, outC, outA, 1);
      assert_true(max_diff(outC, linC, npix) > 1e-3);
    }
    for (int w = 0; w < p; w++) {
      free(C[w]);
      free(A[w]);
      free(C0[w]);
      free(A0[w]);
    }
    free(outC);
    free(outA);
    free(refC);
    free(refA);
    free(linC);
    free(linA);
  }
}

/* m1 on rendered partials: the job's layer range, opacity out, no early
 * termination. */
static void
test_m1_rendered(void **state)
{
  (void)state;
  scene *sc = scene_phantom(48, RAMP_TF, 1, 0);
  double worst = 0.0;
  for (size_t i = 0; i < NVIEWS; i += 2) {
    frame fr;
    frame_init(&fr, sc, VIEWS[i][0], VIEWS[i][1], 64, 1.0, 1.0f);
    const sw_encoding *e = frame_enc(&fr);
    const size_t npix = (size_t)fr.f.width * (size_t)fr.f.height;
    const size_t nj = fr.f.n[1];
    float *fullC = xcalloc(npix, sizeof(float)), *fullA = xcalloc(npix, sizeof(float));
    float *tmpC = xcalloc(npix, sizeof(float)), *tmpA = xcalloc(npix, sizeof(float));
    render_partial(&fr, NULL, fullC, fullA);
    double *lcost = xcalloc(e->layers, sizeof *lcost);
    sw_partition_layer_costs(e, &fr.f, fr.place, 1, lcost);
    uint8_t *keep = xcalloc(e->nrows, 1);
    sw_enc_row *rows = xcalloc(e->nrows, sizeof *rows);
    for (int p = 1; p <= 8; p *= 2) {
      sw_strip sl[8];
      assert_int_equal(sw_partition_slices(sl, p, (int)e->layers, fr.f.k_step, lcost, NULL), 0);
      /* Contiguous, covering, front to back in ray order. */
      sw_strip lr[8];
      memcpy(lr, sl, sizeof sl);
      assert_int_equal(sw_partition_strips_cover_once(lr, (size_t)p, (int)e->layers), 0);
      for (int w = 1; w < p; w++) {
        if (fr.f.k_step > 0)
          assert_true(sl[w].v0 == sl[w - 1].v1);
        else
          assert_true(sl[w].v1 == sl[w - 1].v0);
      }
      float *C[8], *A[8];
      for (int w = 0; w < p; w++) {
        C[w] = xcalloc(npix, sizeof(float));
        A[w] = xcalloc(npix, sizeof(float));
        if (sl[w].v0 == sl[w].v1)
          continue;   /* nothing: a transparent partial (layer_hi 0 would mean all) */
        fr.job.layer_lo = (size_t)sl[w].v0;
        fr.job.layer_hi = (size_t)sl[w].v1;
        render_partial(&fr, NULL, C[w], A[w]);
        /* The same partial from an encoding holding only those layers' rows. */
        for (size_t row = 0; row < e->nrows; row++) {
          long k = (long)(row / nj);
          keep[row] = k >= sl[w].v0 && k < sl[w].v1;
        }
        sw_encoding r = restricted(e, keep, rows);
        fr.job.layer_lo = fr.job.layer_hi = 0;
        render_partial(&fr, &r, tmpC, tmpA);
        assert_memory_equal(tmpC, C[w], npix * sizeof(float));
        assert_memory_equal(tmpA, A[w], npix * sizeof(float));
      }
      float *outC = xcalloc(npix, sizeof(float)), *outA = xcalloc(npix, sizeof(float));
      binary_swap(p, fr.f.width, fr.f.height, 1, C, A, outC, outA, 0);
      double d = fmax(max_diff(outC, fullC, npix), max_diff(outA, fullA, npix));
      worst = fmax(worst, d);
      if (!(d <= 1e-5))
        fail_msg("m1 az %g el %g p %d: binary swap differs from the full frame by %g",
                 VIEWS[i][0], VIEWS[i][1], p, d);
      for (int w = 0; w < p; w++) {
        free(C[w]);
        free(A[w]);
      }
      free(outC);
      free(outA);
    }
    free(fullC);
    free(fullA);
    free(tmpC);
    free(tmpA);
    free(lcost);
    free(keep);
    free(rows);
    frame_free(&fr);
  }
  print_message("  m1 (binary swap of rendered partials): max difference %.3g\n", worst);
  scene_free(sc);
}

/* m2: cell-row slabs, overlapping scanline ranges, composited in ray order. */
static void
test_m2_rendered(void **state)
{
  (void)state;
  scene *sc = scene_phantom(48, RAMP_TF, 2, 0);
  double worst = 0.0, worst_wrong = 0.0;
  for (size_t i = 0; i < NVIEWS; i++) {
    frame fr;
    frame_init(&fr, sc, VIEWS[i][0], VIEWS[i][1], 64, 1.0, 1.0f);
    const sw_encoding *e = frame_enc(&fr);
    const int W = fr.f.width, H = fr.f.height;
    const size_t npix = (size_t)W * (size_t)H;
    const size_t nj = fr.f.n[1];
    float *fullC = xcalloc(npix, sizeof(float)), *fullA = xcalloc(npix, sizeof(float));
    render_partial(&fr, NULL, fullC, fullA);
    uint8_t *keep = xcalloc(e->nrows, 1);
    sw_enc_row *rows = xcalloc(e->nrows, sizeof *rows);
    for (size_t pi = 1; pi < NPS; pi++) {
      int p = PS[pi];
      sw_strip slab[8], vs[8];
      int order[8];
      assert_int_equal(sw_partition_equal(slab, p, (int)nj), 0);
      sw_partition_volume_order(order, p, &fr.f);
      float *C[8], *A[8];
      for (int w = 0; w < p; w++) {
        for (size_t row = 0; row < e->nrows; row++) {
          long j = (long)(row % nj);
          keep[row] = j >= slab[w].v0 && j < slab[w].v1;
        }
        sw_partition_volume_strip(&vs[w], e, &fr.f, fr.place, sc->substeps, slab[w].v0,
                                  slab[w].v1);
        sw_encoding r = restricted(e, keep, rows);
        C[w] = xcalloc(npix, sizeof(float));
        A[w] = xcalloc(npix, sizeof(float));
        render_partial(&fr, &r, C[w], A[w]);
        /* Nothing outside its scanline range. */
        for (int v = 0; v < H; v++) {
          if (v >= vs[w].v0 && v < vs[w].v1)
            continue;
          for (int u = 0; u < W; u++)
            assert_true(A[w][(size_t)v * W + u] == 0.0f && C[w][(size_t)v * W + u] == 0.0f);
        }
      }
      /* Neighbouring ranges overlap when the rows shear along v. */
      if (fabs(fr.f.sh[1]) > 0.1 && p <= 4)
        for (int w = 1; w < p; w++)
          assert_true(vs[w].v0 < vs[w - 1].v1);
      /* Composite each worker's range only, front to back. */
      float *accC = xcalloc(npix, sizeof(float)), *accA = xcalloc(npix, sizeof(float));
      float *badC = xcalloc(npix, sizeof(float)), *badA = xcalloc(npix, sizeof(float));
      for (int i2 = 0; i2 < p; i2++) {
        int w = order[i2], wb = order[p - 1 - i2];
        /* acc (front) over C[w] on w's range. */
        sw_partition_over_rows(accC, accA, accC, accA, C[w], A[w], W, 1, vs[w].v0, vs[w].v1);
        sw_partition_over_rows(badC, badA, badC, badA, C[wb], A[wb], W, 1, vs[wb].v0, vs[wb].v1);
      }
      double d = fmax(max_diff(accC, fullC, npix), max_diff(accA, fullA, npix));
      worst = fmax(worst, d);
      if (!(d <= 1e-5))
        fail_msg("m2 az %g el %g p %d: composited slabs differ from the full frame by %g",
                 VIEWS[i][0], VIEWS[i][1], p, d);
      if (fabs(fr.f.sh[1]) > 0.1)
        worst_wrong = fmax(worst_wrong, max_diff(badC, fullC, npix));
      for (int w = 0; w < p; w++) {
        free(C[w]);
        free(A[w]);
      }
      free(accC);
      free(accA);
      free(badC);
      free(badA);
    }
    free(fullC);
    free(fullA);
    free(keep);
    free(rows);
    frame_free(&fr);
  }
  print_message("  m2 (over in ray order): max difference %.3g; in the reverse order %.3g\n",
                worst, worst_wrong);
  assert_true(worst_wrong > 1e-3);
  scene_free(sc);
}

/* ---- Measurements on the CT head ---- */

static void
test_cthead_balance(void **state)
{
  (void)state;
  const char *path = sw_test_data_path("cthead.nhdr");
  sw_volume *vol = NULL;
  sw_tf *tf = NULL;
  sw_diag d = { "" };
  if (sw_volume_load(&vol, path, NULL, &d) != 0)
    fail_msg("cthead: %s", d.msg);
  if (sw_tf_preset(&tf, "ct-bone", vol->vmin, vol->vmax, &d) != 0)
    fail_msg("ct-bone: %s", d.msg);
  scene *sc = xcalloc(1, sizeof *sc);
  scene_init(sc, vol, tf, 1, 0);
  const double views[][2] = { { 0, 0 }, { 30, 20 }, { 90, 0 }, { 45, 30 }, { 0, 90 } };
  const double sp12[2] = { 1, 2 };
  for (size_t i = 0; i < sizeof views / sizeof views[0]; i++) {
    frame fr;
    frame_init(&fr, sc, views[i][0], views[i][1], 256, 1.0, 0.995f);
    const int H = fr.f.height;
    double *cost = xcalloc((size_t)H, sizeof *cost), *area = xcalloc((size_t)H, sizeof *area);
    sw_partition_costs(frame_enc(&fr), &fr.f, fr.place, 1, cost);
    sw_partition_footprint(frame_enc(&fr), &fr.f, fr.place, 1, SW_FOOTPRINT_DENSITY, area);
    char line[512];
    int len = snprintf(line, sizeof line, "  cthead az %5.1f el %5.1f (%dx%d):", views[i][0],
                       views[i][1], fr.f.width, H);
    const int ps[] = { 2, 4, 8 };
    for (int pi = 0; pi < 3; pi++) {
      int p = ps[pi];
      sw_strip m3[8], m4[8], wt[8];
      assert_int_equal(sw_partition_equal(m3, p, H), 0);
      assert_int_equal(sw_partition_weighted(m4, p, area, H, NULL), 0);
      assert_int_equal(sw_partition_weighted(wt, p, cost, H, NULL), 0);
      double iw = imbalance(wt, p, cost, NULL);
      len += snprintf(line + len, sizeof line - (size_t)len, " p%d m3 %.2f m4 %.2f wt %.3f;", p,
                      imbalance(m3, p, cost, NULL), imbalance(m4, p, cost, NULL), iw);
      assert_true(iw <= imbalance(m3, p, cost, NULL) + 1e-9);
      assert_true(iw < 1.05);
    }
    sw_strip m3[2], wt[2];
    assert_int_equal(sw_partition_equal(m3, 2, H), 0);
    assert_int_equal(sw_partition_weighted(wt, 2, cost, H, sp12), 0);
    snprintf(line + len, sizeof line - (size_t)len, " speeds 1:2 m3 %.2f wt %.3f",
             imbalance(m3, 2, cost, sp12), imbalance(wt, 2, cost, sp12));
    print_message("%s\n", line);
    free(cost);
    free(area);
    frame_free(&fr);
  }
  scene_free(sc);
}

/* Equal finishing times with a fixed time per strip (issue 11): the
 * weights give every worker the same fixed part plus cost over speed, add
 * up to the total, hold a worker whose fixed time would leave it almost
 * nothing at the floor, are the speeds bit for bit with no fixed time, and
 * the split on them is sw_partition_weighted's on those weights. */
static void
test_fixed_speeds(void **state)
{
  (void)state;
  double eff[3];
  const double speed[3] = { 4.0, 1.0, 2.5 }, fixed[3] = { 0.5, 2.0, 1.25 };
  assert_int_equal(sw_partition_fixed_speeds(eff, speed, fixed, 2, 100.0), 0);
  /* T = (100 + 0.5 * 4 + 2 * 1) / 5 = 20.8 */
  assert_true(fabs(eff[0] - 81.2) < 1e-9 && fabs(eff[1] - 18.8) < 1e-9);
  assert_true(fabs((fixed[0] + eff[0] / speed[0]) - (fixed[1] + eff[1] / speed[1])) < 1e-9);
  assert_int_equal(sw_partition_fixed_speeds(eff, speed, fixed, 3, 37.0), 0);
  const double t0 = fixed[0] + eff[0] / speed[0];
  for (int w = 1; w < 3; w++)
    assert_true(fabs(fixed[w] + eff[w] / speed[w] - t0) < 1e-9);
  assert_true(fabs(eff[0] + eff[1] + eff[2] - 37.0) < 1e-9);
  /* The split on them: 1000 items of 0.1, worker 0 gets 812 (81.2 of 100). */
  double *cost = malloc(1000 * sizeof *cost);
  assert_non_null(cost);
  for (int i = 0; i < 1000; i++)
    cost[i] = 0.1;
  sw_strip out[2];
  assert_int_equal(sw_partition_fixed_speeds(eff, speed, fixed, 2, 100.0), 0);
  assert_int_equal(sw_partition_weighted(out, 2, cost, 1000, eff), 0);
  assert_true(abs(out[0].v1 - 812) <= 1 && out[1].v1 == 1000);
  free(cost);
  /* A fixed time past the frame's: held at the floor, T solved without it. */
  const double one[2] = { 1.0, 1.0 }, big[2] = { 0.0, 50.0 };
  assert_int_equal(sw_partition_fixed_speeds(eff, one, big, 2, 10.0), 0);
  const double T = 10.0 / (1.0 + SW_PARTITION_FIXED_FLOOR);
  assert_true(fabs(eff[0] - T) < 1e-9 && fabs(eff[1] - SW_PARTITION_FIXED_FLOOR * T) < 1e-9);
  /* No fixed time (or nothing to split): the speeds themselves. */
  const double zero[3] = { 0.0, 0.0, 0.0 };
  assert_int_equal(sw_partition_fixed_speeds(eff, speed, zero, 3, 37.0), 0);
  assert_memory_equal(eff, speed, sizeof speed);
  assert_int_equal(sw_partition_fixed_speeds(eff, speed, NULL, 3, 37.0), 0);
  assert_memory_equal(eff, speed, sizeof speed);
  assert_int_equal(sw_partition_fixed_speeds(eff, speed, fixed, 3, 0.0), 0);
  assert_memory_equal(eff, speed, sizeof speed);
  /* Speed 0 stays 0, in place too. */
  double sp[3] = { 2.0, 0.0, 2.0 };
  assert_int_equal(sw_partition_fixed_speeds(sp, sp, fixed, 3, 10.0), 0);
  assert_true(sp[1] == 0.0 && fabs(sp[0] + sp[2] - 10.0) < 1e-9);
  /* Bad input. */
  const double neg[2] = { 0.0, -1.0 }, nan2[2] = { 0.0, NAN };
  assert_int_equal(sw_partition_fixed_speeds(eff, speed, neg, 2, 10.0), SW_EINVAL);
  assert_int_equal(sw_partition_fixed_speeds(eff, speed, nan2, 2, 10.0), SW_EINVAL);
  assert_int_equal(sw_partition_fixed_speeds(eff, speed, fixed, 2, -1.0), SW_EINVAL);
  assert_int_equal(sw_partition_fixed_speeds(eff, speed, fixed, 2, INFINITY), SW_EINVAL);
  assert_int_equal(sw_partition_fixed_speeds(eff, speed, fixed, 0, 10.0), SW_EINVAL);
  assert_int_equal(sw_partition_fixed_speeds(eff, zero, fixed, 2, 10.0), SW_EINVAL);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_costs_match_run_pixels),
    cmocka_unit_test(test_rows_for_strip),
    cmocka_unit_test(test_planes_equal_full),
    cmocka_unit_test(test_rows_missing_orbit),
    cmocka_unit_test(test_strip_partitions),
    cmocka_unit_test(test_weighted_edge_cases),
    cmocka_unit_test(test_weighted_shares),
    cmocka_unit_test(test_fixed_speeds),
    cmocka_unit_test(test_speed_update),
    cmocka_unit_test(test_merge_bit_identical),
    cmocka_unit_test(test_m4_formulas),
    cmocka_unit_test(test_m4_footprint),
    cmocka_unit_test(test_over_algebra),
    cmocka_unit_test(test_binary_swap_synthetic),
    cmocka_unit_test(test_m1_rendered),
    cmocka_unit_test(test_m2_rendered),
    cmocka_unit_test(test_cthead_balance),
  };
  return cmocka_run_group_tests_name("partition", tests, NULL, NULL);
}
