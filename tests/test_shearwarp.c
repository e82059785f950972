/* test_shearwarp.c: the shear-warp renderer against the reference ray caster
 * on the phantom and on the hard cases of issue 2, plus its invariants
 * (thread count, reuse of encodings, gray against RGB). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <signal.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "sw_classify.h"
#include "sw_raycast.h"
#include "sw_renderer.h"
#include "sw_test.h"

static sw_tf *
tf_from(const char *text)
{
  sw_tf *tf = NULL;
  sw_diag d = { "" };
  int err = sw_tf_parse(&tf, text, strlen(text), "test.tf", &d);
  if (err)
    fail_msg("tf: %s", d.msg);
  return tf;
}

static sw_volume *
phantom(size_t n)
{
  sw_volume *v = NULL;
  sw_diag d = { "" };
  if (sw_volume_phantom(&v, n, &d) != 0)
    fail_msg("phantom: %s", d.msg);
  return v;
}

static sw_image *
render_sw(const sw_volume *vol, const sw_tf *tf, const sw_view *view,
          const sw_render_opts *opts)
{
  sw_renderer *r = NULL;
  sw_image *img = NULL;
  sw_diag d = { "" };
  if (sw_renderer_create(&r, vol, tf, opts, &d) != 0 ||
      sw_renderer_render(r, view, &img, &d) != 0)
    fail_msg("shearwarp: %s", d.msg);
  sw_renderer_free(r);
  return img;
}

static sw_image *
render_ref(const sw_volume *vol, const sw_tf *tf, const sw_view *view, int shade)
{
  sw_image *img = NULL;
  sw_diag d = { "" };
  sw_raycast_opts o = { 0, 0, shade, 0, 0 };
  if (sw_raycast_render(&img, vol, tf, view, &o, &d) != 0)
    fail_msg("reference: %s", d.msg);
  return img;
}

static sw_image_error
compare(const sw_image *a, const sw_image *b)
{
  sw_image_error e;
  sw_diag d = { "" };
  if (sw_image_compare(a, b, &e, &d) != 0)
    fail_msg("compare: %s", d.msg);
  return e;
}

/* Renders both ways and checks the PSNR floor; returns the PSNR. */
static double
check_view(const sw_volume *vol, const sw_tf *tf, sw_view v, int shade, double floor_db,
           const char *what)
{
  sw_render_opts o = { .shade = shade, .stop_alpha = 0, .tf_bins = 0, .threads = 0 };
  sw_image *a = render_sw(vol, tf, &v, &o);
  sw_image *b = render_ref(vol, tf, &v, shade);
  sw_image_error e = compare(a, b);
  print_message("  %-28s az %8.3f el %7.3f: PSNR %6.2f dB, max %.4f\n", what, v.azimuth,
                v.elevation, e.psnr, e.maxdiff);
  if (!(e.psnr >= floor_db))
    fail_msg("%s at az %g el %g: PSNR %.2f dB below the floor %.1f dB", what, v.azimuth,
             v.elevation, e.psnr, floor_db);
  sw_image_free(a);
  sw_image_free(b);
  return e.psnr;
}

static const char *RAMP_TF = "# soft ramp over the phantom's tissues\n"
                             "0 0 0\n40 0 0\n80 0.05 0.5\n160 0.3 0.8\n255 0.8 1\n";

static void
test_phantom_views(void **state)
{
  (void)state;
  sw_volume *vol = phantom(64);
  sw_tf *tf = tf_from(RAMP_TF);
  const double views[][2] = { { 0, 0 }, { 30, 20 }, { 45, 0 }, { 90, 0 }, { 135, 10 },
                              { 180, 0 }, { -45, 0 }, { 200, -35 }, { 0, 90 }, { 0, -90 } };
  for (size_t i = 0; i < sizeof views / sizeof views[0]; i++) {
    sw_view v = { views[i][0], views[i][1], 96, 96, 1.0 };
    check_view(vol, tf, v, 0, 26.5, "phantom gray");
  }
  sw_tf_free(tf);
  sw_volume_free(vol);
}

static void
test_phantom_shaded_rgb(void **state)
{
  (void)state;
  sw_volume *vol = phantom(64);
  sw_tf *tf = tf_from("0 0 0 0 0\n60 0 0.2 0.1 0\n120 0.2 1 0.6 0.4\n255 0.9 1 1 1\n");
  sw_view v = { 30, 25, 96, 96, 1.0 };
  check_view(vol, tf, v, 1, 32.0, "phantom rgb shaded");
  v.azimuth = 120;
  check_view(vol, tf, v, 1, 32.0, "phantom rgb shaded");
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* The principal axis switches at 45 degrees: both sides approximate the same
 * exact image, so they must agree closely with each other too. */
static void
test_axis_switch_no_pop(void **state)
{
  (void)state;
  sw_volume *vol = phantom(64);
  sw_tf *tf = tf_from(RAMP_TF);
  sw_view a = { 44.999, 0, 128, 128, 1.0 }, b = { 45.001, 0, 128, 128, 1.0 };
  sw_render_opts o = { .shade = 0, .stop_alpha = 0, .tf_bins = 0, .threads = 0 };
  sw_renderer *r = NULL;
  sw_diag d = { "" };
  sw_image *ia = NULL, *ib = NULL;
  assert_int_equal(sw_renderer_create(&r, vol, tf, &o, &d), 0);
  assert_int_equal(sw_renderer_render(r, &a, &ia, &d), 0);
  int axis_a = sw_renderer_stats(r)->axis;
  assert_int_equal(sw_renderer_render(r, &b, &ib, &d), 0);
  int axis_b = sw_renderer_stats(r)->axis;
  assert_int_not_equal(axis_a, axis_b);
  sw_image_error e = compare(ia, ib);
  print_message("  44.999 vs 45.001 (axes %d and %d): PSNR %.2f dB, max %.4f\n", axis_a, axis_b,
                e.psnr, e.maxdiff);
  assert_true(e.psnr >= 70.0);
  sw_image_free(ia);
  sw_image_free(ib);
  sw_renderer_free(r);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

static sw_volume *
const_volume(size_t nx, size_t ny, size_t nz, double sx, double sy, double sz, uint8_t val)
{
  sw_volume *v = NULL;
  sw_diag d = { "" };
  if (sw_volume_create(&v, nx, ny, nz, SW_TYPE_UINT8, &d) != 0)
    fail_msg("create: %s", d.msg);
  memset(v->data, val, v->nvoxels);
  v->spacing[0] = sx;
  v->spacing[1] = sy;
  v->spacing[2] = sz;
  assert_int_equal(sw_volume_update_range(v, &d), 0);
  return v;
}

/* Degenerate shapes: a single voxel, single slices in each orientation. */
static void
test_degenerate_shapes(void **state)
{
  (void)state;
  sw_tf *tf = tf_from("0 0.5 1\n");
  const size_t shapes[][3] = { { 1, 1, 1 }, { 1, 24, 24 }, { 24, 24, 1 }, { 24, 1, 24 } };
  /* A single voxel fills 28 pixels here: the intermediate image has one
   * sample per voxel corner, so its silhouette is a one-voxel ramp. */
  const double floors[] = { 9.0, 20.0, 20.0, 20.0 };
  const double views[][2] = { { 0, 0 }, { 30, 20 }, { 90, 0 }, { 60, -40 }, { 0, 90 } };
  for (size_t s = 0; s < 4; s++) {
    sw_volume *vol = const_volume(shapes[s][0], shapes[s][1], shapes[s][2], 1, 1, 1, 7);
    for (size_t i = 0; i < 5; i++) {
      sw_view v = { views[i][0], views[i][1], 48, 48, 1.0 };
      char what[64];
      snprintf(what, sizeof what, "const %zux%zux%zu", shapes[s][0], shapes[s][1], shapes[s][2]);
      check_view(vol, tf, v, 0, floors[s], what);
    }
    sw_volume_free(vol);
  }
  sw_tf_free(tf);
}

/* A constant box: away from the silhouette every pixel is 1-(1-a)^L. */
static void
test_constant_box_anisotropic(void **state)
{
  (void)state;
  sw_tf *tf = tf_from("0 0.05 1\n");
  sw_volume *vol = const_volume(32, 32, 8, 1, 1, 4, 100);
  const double views[][2] = { { 0, 0 }, { 20, 30 }, { 90, 0 }, { 45, 45 }, { 0, 90 } };
  for (size_t i = 0; i < 5; i++) {
    sw_view v = { views[i][0], views[i][1], 64, 64, 1.0 };
    check_view(vol, tf, v, 0, 18.5, "const box 1:1:4");
  }
  /* Axis-aligned: the box spans 28 units along z, exactly. */
  sw_view v = { 0, 0, 64, 64, 1.0 };
  sw_render_opts o = { .shade = 0, .stop_alpha = 1.0, .tf_bins = 0, .threads = 0 };
  sw_image *img = render_sw(vol, tf, &v, &o);
  double expect = 1.0 - pow(0.95, 28.0);
  assert_float_equal(img->px[32 * 64 + 32], expect, 1e-4);
  sw_image_free(img);
  sw_volume_free(vol);
  sw_tf_free(tf);
}

static void
test_transparent_and_opaque(void **state)
{
  (void)state;
  sw_volume *vol = phantom(32);
  sw_tf *clear = tf_from("0 0 1\n255 0 1\n");
  sw_view v = { 30, 20, 40, 40, 1.0 };
  sw_render_opts o = { .shade = 0, .stop_alpha = 0, .tf_bins = 0, .threads = 0 };
  sw_image *img = render_sw(vol, clear, &v, &o);
  for (int i = 0; i < 40 * 40; i++)
    assert_true(img->px[i] == 0.0f);
  sw_image_free(img);
  sw_tf *opaque = tf_from("0 1 0.25\n255 1 1\n");
  check_view(vol, opaque, v, 0, 31.5, "fully opaque");
  v.azimuth = 0;
  v.elevation = 0;
  check_view(vol, opaque, v, 0, 31.5, "fully opaque");
  sw_tf_free(clear);
  sw_tf_free(opaque);
  sw_volume_free(vol);
}

/* 2048 slices of tiny alpha: float accumulation must stay close to the
 * double reference. */
static void
test_many_slices_tiny_alpha(void **state)
{
  (void)state;
  sw_volume *vol = const_volume(8, 8, 2048, 1, 1, 1, 9);
  sw_tf *tf = tf_from("0 0.0005 1\n");
  /* Zoomed so that the 8x8 image sees only the box's 8x8 core, seen end on. */
  sw_view v = { 0, 0, 8, 8, 600.0 };
  sw_render_opts o = { .shade = 0, .stop_alpha = 0, .tf_bins = 0, .threads = 0 };
  sw_image *a = render_sw(vol, tf, &v, &o);
  double expect = 1.0 - pow(1.0 - 0.0005, 2047.0);
  assert_float_equal(a->px[4 * 8 + 4], expect, 1e-4);
  sw_image *b = render_ref(vol, tf, &v, 0);
  assert_float_equal(b->px[4 * 8 + 4], expect, 1e-6);
  sw_image_free(a);
  sw_image_free(b);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

static void
test_zoom_and_sizes(void **state)
{
  (void)state;
  sw_volume *vol = phantom(48);
  sw_tf *tf = tf_from(RAMP_TF);
  sw_view v = { 25, 15, 64, 64, 0.1 };
  check_view(vol, tf, v, 0, 48.5, "zoom 0.1");
  v.zoom = 8;
  check_view(vol, tf, v, 0, 25.5, "zoom 8");
  sw_view one = { 25, 15, 1, 1, 1.0 };
  check_view(vol, tf, one, 0, 29.0, "1x1 image");
  sw_view wide = { 25, 15, 4096, 16, 1.0 };
  check_view(vol, tf, wide, 0, 29.0, "4096x16 image");
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* Any thread count gives the same image, bit for bit; encodings are built
 * once per axis and reused. */
static void
test_threads_and_reuse(void **state)
{
  (void)state;
  sw_volume *vol = phantom(64);
  sw_tf *tf = tf_from(RAMP_TF);
  sw_diag d = { "" };
  sw_image *ref = NULL;
  sw_view v = { 33, 12, 128, 96, 1.3 };
  for (int t = 1; t <= 5; t++) {
    sw_render_opts o = { .shade = 1, .stop_alpha = 0, .tf_bins = 0, .threads = t };
    sw_renderer *r = NULL;
    sw_image *img = NULL;
    assert_int_equal(sw_renderer_create(&r, vol, tf, &o, &d), 0);
    assert_int_equal(sw_renderer_render(r, &v, &img, &d), 0);
    size_t bytes = sw_renderer_stats(r)->encode_bytes[sw_renderer_stats(r)->axis];
    double ms = sw_renderer_stats(r)->encode_ms[sw_renderer_stats(r)->axis];
    assert_int_equal(sw_renderer_render(r, &v, &img, &d), 0);
    assert_int_equal(sw_renderer_stats(r)->encode_bytes[sw_renderer_stats(r)->axis], bytes);
    assert_true(sw_renderer_stats(r)->encode_ms[sw_renderer_stats(r)->axis] == ms);
    if (ref == NULL) {
      ref = img;
    } else {
      assert_memory_equal(ref->px, img->px, sizeof(float) * 128 * 96);
      sw_image_free(img);
    }
    sw_renderer_free(r);
  }
  sw_image_free(ref);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* An RGB function with r = g = b renders the gray image exactly. */
static void
test_gray_equals_rgb(void **state)
{
  (void)state;
  sw_volume *vol = phantom(48);
  sw_tf *g = tf_from("0 0 0\n60 0.1 0.5\n255 0.7 1\n");
  sw_tf *c = tf_from("0 0 0 0 0\n60 0.1 0.5 0.5 0.5\n255 0.7 1 1 1\n");
  sw_view v = { 70, -20, 64, 64, 1.0 };
  sw_render_opts o = { .shade = 1, .stop_alpha = 0, .tf_bins = 0, .threads = 1 };
  sw_image *a = render_sw(vol, g, &v, &o);
  sw_image *b = render_sw(vol, c, &v, &o);
  for (int i = 0; i < 64 * 64; i++)
    for (int ch = 0; ch < 3; ch++)
      assert_true(a->px[i] == b->px[3 * i + ch]);
  sw_image_free(a);
  sw_image_free(b);
  sw_tf_free(g);
  sw_tf_free(c);
  sw_volume_free(vol);
}

/* Sampling between slices (substeps, depth-2 slab encodings) and a finer
 * intermediate image each bring the image closer to the exact one. */
static void
test_quality_settings(void **state)
{
  (void)state;
  sw_volume *vol = phantom(64);
  sw_tf *tf = tf_from(RAMP_TF);
  const struct { double ss; int sub; double floor_db; } q[] = {
    { 1, 1, 27.0 }, { 1, 2, 30.5 }, { 2, 1, 31.5 }, { 2, 2, 39.0 }, { 3, 3, 45.5 },
  };
  const double views[][2] = { { 0, 0 }, { 30, 20 }, { 135, -40 } };
  for (size_t i = 0; i < sizeof q / sizeof q[0]; i++) {
    double worst = INFINITY;
    for (size_t j = 0; j < 3; j++) {
      sw_view v = { views[j][0], views[j][1], 96, 96, 1.0 };
      sw_render_opts o = { .supersample = q[i].ss, .substeps = q[i].sub };
      sw_image *a = render_sw(vol, tf, &v, &o);
      sw_image *b = render_ref(vol, tf, &v, 0);
      sw_image_error e = compare(a, b);
      worst = e.psnr < worst ? e.psnr : worst;
      sw_image_free(a);
      sw_image_free(b);
    }
    print_message("  supersample %.0f substeps %d: worst PSNR %.2f dB\n", q[i].ss, q[i].sub, worst);
    assert_true(worst >= q[i].floor_db);
  }
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* Slab encodings keep the analytic box exact along the principal axis and
 * keep every invariant of the slice path. */
static void
test_substeps_invariants(void **state)
{
  (void)state;
  sw_tf *tf = tf_from("0 0.05 1\n");
  sw_volume *box = const_volume(32, 32, 8, 1, 1, 4, 100);
  sw_view v = { 0, 0, 64, 64, 1.0 };
  for (int sub = 2; sub <= 4; sub++) {
    sw_render_opts o = { .stop_alpha = 1.0, .substeps = sub };
    sw_image *img = render_sw(box, tf, &v, &o);
    assert_float_equal(img->px[32 * 64 + 32], 1.0 - pow(0.95, 28.0), 1e-4);
    sw_image_free(img);
  }
  sw_volume_free(box);
  sw_tf_free(tf);

  sw_volume *vol = phantom(48);
  sw_tf *g = tf_from("0 0 0\n60 0.1 0.5\n255 0.7 1\n");
  sw_tf *c = tf_from("0 0 0 0 0\n60 0.1 0.5 0.5 0.5\n255 0.7 1 1 1\n");
  sw_view w = { 70, -20, 64, 48, 1.0 };
  sw_render_opts o1 = { .shade = 1, .threads = 1, .substeps = 3, .supersample = 1.5 };
  sw_render_opts o3 = { .shade = 1, .threads = 3, .substeps = 3, .supersample = 1.5 };
  sw_image *a = render_sw(vol, g, &w, &o1);
  sw_image *b = render_sw(vol, g, &w, &o3);
  sw_image *rgb = render_sw(vol, c, &w, &o3);
  assert_memory_equal(a->px, b->px, sizeof(float) * 64 * 48);
  for (int i = 0; i < 64 * 48; i++)
    assert_true(a->px[i] == rgb->px[3 * i] && a->px[i] == rgb->px[3 * i + 2]);
  sw_image_free(a);
  sw_image_free(b);
  sw_image_free(rgb);
  sw_render_opts bad = { .substeps = 17 };
  sw_renderer *r = NULL;
  sw_diag d = { "" };
  assert_int_equal(sw_renderer_create(&r, vol, g, &bad, &d), SW_ERANGE);
  bad = (sw_render_opts){ .supersample = 0.5 };
  assert_int_equal(sw_renderer_create(&r, vol, g, &bad, &d), SW_ERANGE);
  assert_null(r);
  sw_tf_free(g);
  sw_tf_free(c);
  sw_volume_free(vol);
}

static void
test_bad_views(void **state)
{
  (void)state;
  sw_volume *vol = phantom(16);
  sw_tf *tf = tf_from(RAMP_TF);
  sw_renderer *r = NULL;
  sw_image *img = NULL;
  sw_diag d = { "" };
  assert_int_equal(sw_renderer_create(&r, vol, tf, NULL, &d), 0);
  sw_view v = { NAN, 0, 16, 16, 1.0 };
  assert_int_not_equal(sw_renderer_render(r, &v, &img, &d), 0);
  v = (sw_view){ 0, 91, 16, 16, 1.0 };
  assert_int_not_equal(sw_renderer_render(r, &v, &img, &d), 0);
  v = (sw_view){ 0, 0, 0, 16, 1.0 };
  assert_int_not_equal(sw_renderer_render(r, &v, &img, &d), 0);
  v = (sw_view){ 0, 0, 16, 16, 0.0 };
  assert_int_not_equal(sw_renderer_render(r, &v, &img, &d), 0);
  assert_null(img);
  sw_render_opts bad = { .shade = 0, .stop_alpha = 1.5, .tf_bins = 0, .threads = 0 };
  sw_renderer *r2 = NULL;
  assert_int_not_equal(sw_renderer_create(&r2, vol, tf, &bad, &d), 0);
  assert_null(r2);
  sw_renderer_free(r);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* Gradient codes (sw_classify.h): the direction comes back within the
 * octahedral grid's spacing, the length within half a log step, a zero
 * gradient as length 0, and the length table is 2^((c - bias) / steps). */
static void
test_grad_codes(void **state)
{
  (void)state;
  uint16_t dir;
  uint8_t len;
  sw_grad_code(0.0f, 0.0f, 0.0f, 1.0, &dir, &len);
  assert_int_equal(len, 0);
  assert_true(sw_grad_len[0] == 0.0f);
  for (int c = 1; c < 256; c++)
    assert_true(fabs(sw_grad_len[c] / exp2((double)(c - SW_GRAD_BIAS) / SW_GRAD_STEPS) - 1.0) <
                1e-6);
  unsigned seed = 12345;
  double worst = 0.0;
  for (int i = 0; i < 20000; i++) {
    float g[3];
    for (int a = 0; a < 3; a++) {
      seed = seed * 1103515245u + 12345u;
      g[a] = (float)((double)(seed >> 8) / (1 << 24) * 2.0 - 1.0);
    }
    if (i % 7 == 0)
      g[i % 3] = 0.0f;   /* on the octahedron's edges */
    double scale = exp2((double)(i % 30) - 10.0);
    sw_grad_code(g[0], g[1], g[2], scale, &dir, &len);
    float v[3];
    sw_grad_decode(dir, v);
    double l1 = fabs(g[0]) + fabs(g[1]) + fabs(g[2]);
    if (!(l1 > 0))
      continue;
    double dn = sqrt((double)v[0] * v[0] + (double)v[1] * v[1] + (double)v[2] * v[2]);
    double gn = sqrt((double)g[0] * g[0] + (double)g[1] * g[1] + (double)g[2] * g[2]);
    double cosang = (v[0] * g[0] + v[1] * g[1] + v[2] * g[2]) / (dn * gn);
    double ang = acos(cosang > 1 ? 1 : cosang) * 180.0 / M_PI;
    if (ang > worst)
      worst = ang;
    assert_true(fabs(fabs(v[0]) + fabs(v[1]) + fabs(v[2]) - 1.0) < 1e-6);
    double want = l1 * scale;
    if (want < exp2(-11.8) || want > exp2(19.8)) {   /* clamped to the codes' range */
      if (want < exp2(-12.0) || want > exp2(20.0))
        assert_int_equal(len, want < 1 ? 1 : 255);
      continue;
    }
    double ratio = sw_grad_len[len] / want;
    assert_true(ratio < exp2(0.5 / SW_GRAD_STEPS) * 1.0001 &&
                ratio > exp2(-0.5 / SW_GRAD_STEPS) / 1.0001);
  }
  print_message("  worst direction error %.3f degrees\n", worst);
  assert_true(worst < 1.0);
}

/* Encodings built with a cache kept across axes (the gradient volume and
 * its head start filled by the first shaded build), in any order and over
 * threads, are byte for byte those built alone. */
static void
assert_same_encoding(const sw_encoding *a, const sw_encoding *b)
{
  assert_int_equal(a->nrows, b->nrows);
  assert_int_equal(a->ncols, b->ncols);
  assert_int_equal(a->nruns, b->nruns);
  for (size_t k = 0; k < a->nrows; k++) {
    const sw_enc_row *x = &a->rows[k], *y = &b->rows[k];
    assert_int_equal(x->nruns, y->nruns);
    assert_int_equal(x->ncols, y->ncols);
    if (x->nruns == 0)
      continue;
    assert_memory_equal(x->runs, y->runs, x->nruns * sizeof *x->runs);
    assert_true((x->norm == NULL) == (y->norm == NULL));
    /* The columns each side reads, not the arrays' layout. */
    sw_test_row_cols_equal(x, a->depth, y, b->depth, x->norm != NULL);
  }
}

static void
test_encode_cache(void **state)
{
  (void)state;
  sw_diag d = { "" };
  sw_tf *tf = tf_from(RAMP_TF);
  /* The phantom (uint8, its own codes), and a float copy (a code volume). */
  sw_volume *vols[2] = { phantom(24), NULL };
  assert_int_equal(sw_volume_create(&vols[1], 24, 20, 17, SW_TYPE_FLOAT32, &d), 0);
  float *fv = vols[1]->data;
  for (size_t i = 0; i < vols[1]->nvoxels; i++)
    fv[i] = (float)((i * 7919u) % 251u) * 0.5f + (float)(i % 24u);
  vols[1]->spacing[2] = 2.0;
  assert_int_equal(sw_volume_update_range(vols[1], &d), 0);
  for (int vi = 0; vi < 2; vi++) {
    sw_classifier c;
    assert_int_equal(sw_classifier_init(&c, vols[vi], tf, 0, &d), 0);
    for (int depth = 1; depth <= 2; depth++)
      for (int threads = 1; threads <= 3; threads += 2) {
        sw_encode_cache cache = { 0 };
        static const int order[3] = { 0, 2, 1 };
        for (int o = 0; o < 3; o++) {
          sw_encoding *a = NULL, *b = NULL;
          assert_int_equal(sw_encoding_build_mt(&a, vols[vi], &c, order[o], depth, 1, threads,
                                                &cache, &d), 0);
          assert_int_equal(sw_encoding_build(&b, vols[vi], &c, order[o], depth, 1, &d), 0);
          assert_same_encoding(a, b);
          sw_encoding_free(a);
          sw_encoding_free(b);
        }
        sw_encode_cache_free(&cache);
      }
    sw_classifier_destroy(&c);
    sw_volume_free(vols[vi]);
  }
  sw_tf_free(tf);
}

/* A renderer whose pool threads run forks; the child renders with threads
 * of its own (it has none of its parent's) and gets the parent's image. */
static void
test_pool_after_fork(void **state)
{
  (void)state;
  sw_volume *vol = phantom(32);
  sw_tf *tf = tf_from(RAMP_TF);
  sw_diag d = { "" };
  sw_render_opts o = { .shade = 1, .threads = 2 };
  sw_renderer *r = NULL;
  sw_image *img = NULL;
  sw_view v = { 20, 10, 64, 64, 1 };
  assert_int_equal(sw_renderer_create(&r, vol, tf, &o, &d), 0);
  assert_int_equal(sw_renderer_render(r, &v, &img, &d), 0);
  fflush(NULL);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    sw_image *again = NULL;
    int bad = sw_renderer_render(r, &v, &again, &d) != 0 ||
              memcmp(again->px, img->px, sizeof(float) * 64 * 64) != 0;
    sw_image_free(again);
    sw_renderer_free(r);
    _exit(bad);
  }
  int status = 0;
  pid_t got = 0;
  for (int i = 0; i < 3000 && got == 0; i++) {   /* 30 s: a lost pool hangs */
    got = waitpid(pid, &status, WNOHANG);
    if (got == 0)
      usleep(10000);
  }
  if (got == 0) {
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
    fail_msg("the forked child's render hung");
  }
  assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  sw_image_free(img);
  sw_renderer_free(r);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_phantom_views),
    cmocka_unit_test(test_phantom_shaded_rgb),
    cmocka_unit_test(test_axis_switch_no_pop),
    cmocka_unit_test(test_degenerate_shapes),
    cmocka_unit_test(test_constant_box_anisotropic),
    cmocka_unit_test(test_transparent_and_opaque),
    cmocka_unit_test(test_many_slices_tiny_alpha),
    cmocka_unit_test(test_zoom_and_sizes),
    cmocka_unit_test(test_threads_and_reuse),
    cmocka_unit_test(test_gray_equals_rgb),
    cmocka_unit_test(test_quality_settings),
    cmocka_unit_test(test_substeps_invariants),
    cmocka_unit_test(test_bad_views),
    cmocka_unit_test(test_grad_codes),
    cmocka_unit_test(test_encode_cache),
    cmocka_unit_test(test_pool_after_fork),
  };
  return cmocka_run_group_tests_name("shearwarp", tests, NULL, NULL);
}
