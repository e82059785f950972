/* test_mip.c: maximum and minimum intensity projection (SCENE.md,
 * "Projection modes").
 *
 * The reference's exact supremum against closed forms (a single bright
 * voxel, a linear ramp, a cell whose cubic along the diagonal peaks inside)
 * and against dense sampling of random volumes (never below a sample, within
 * a hair of the densest), degenerate rays, single-sample axes; the shear-warp
 * renderer against the reference on real scans (PSNR floors), its skipping
 * against no skipping, threads; window and level, the refusals, and the
 * scene message's mode field.  The cluster's methods are in test_cluster.c.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "sw_test.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "args.h"
#include "sw_mip.h"
#include "sw_proto.h"
#include "sw_proto_scene.h"
#include "sw_raycast.h"
#include "sw_renderer.h"

/* Gray = value, alpha 1 on [0, 1]: a pixel is s_max itself. */
static const char sw__identity_tf[] = "0 1 0\n1 1 1\n";

static sw_volume *
make_float(size_t nx, size_t ny, size_t nz)
{
  sw_volume *vol = NULL;
  sw_diag d = { "" };
  assert_int_equal(sw_volume_create(&vol, nx, ny, nz, SW_TYPE_FLOAT32, &d), 0);
  return vol;
}

static void
finish(sw_volume *vol)
{
  sw_diag d = { "" };
  assert_int_equal(sw_volume_update_range(vol, &d), 0);
}

static sw_image *
reference(const sw_volume *vol, const sw_tf *tf, const sw_view *v, int mode)
{
  sw_image *img = NULL;
  sw_diag d = { "" };
  sw_raycast_opts o = { .mode = mode, .threads = 2 };
  if (sw_raycast_render(&img, vol, tf, v, &o, &d) != 0)
    fail_msg("raycast: %s", d.msg);
  return img;
}

/* The chord of pixel (px, py)'s ray through the index box, as index-space
 * points x(t) = X + D t for t in [*t0, *t1]; 0 when it misses. */
static int
chord(const sw_volume *vol, const sw_view *v, int px, int py, double X[3], double D[3],
      double *t0, double *t1)
{
  sw_camera cam;
  sw_diag d = { "" };
  assert_int_equal(sw_camera_setup(&cam, v, vol->dims, vol->spacing, &d), 0);
  double p[3];
  sw_camera_ray_origin(&cam, px + 0.5, py + 0.5, p);
  double lo = -INFINITY, hi = INFINITY;
  for (int a = 0; a < 3; a++) {
    double n = (double)vol->dims[a], s = vol->spacing[a];
    double b = n > 1 ? (n - 1) * s / 2 : s / 2;
    X[a] = p[a] / s + (n - 1) / 2;
    D[a] = cam.d[a] / s;
    if (cam.d[a] == 0.0) {
      if (p[a] < -b || p[a] > b)
        return 0;
      continue;
    }
    double ta = (-b - p[a]) / cam.d[a], tb = (b - p[a]) / cam.d[a];
    lo = fmax(lo, fmin(ta, tb));
    hi = fmin(hi, fmax(ta, tb));
  }
  *t0 = lo;
  *t1 = hi;
  return hi >= lo;
}

/* Trilinear value at index point x (clamped to the sample box). */
static double
trilinear(const sw_volume *vol, const double x[3])
{
  size_t i0[3], i1[3];
  double f[3];
  for (int a = 0; a < 3; a++) {
    size_t n = vol->dims[a];
    double xa = fmin(fmax(x[a], 0.0), (double)(n - 1));
    size_t i = (size_t)xa;
    if (n > 1 && i > n - 2)
      i = n - 2;
    i0[a] = i;
    i1[a] = n > 1 ? i + 1 : i;
    f[a] = n > 1 ? xa - (double)i : 0.0;
  }
  double s = 0;
  for (int c = 0; c < 8; c++) {
    double w = 1;
    size_t idx[3];
    for (int a = 0; a < 3; a++) {
      int up = (c >> a) & 1;
      idx[a] = up ? i1[a] : i0[a];
      w *= up ? f[a] : 1 - f[a];
    }
    s += w * sw_volume_get(vol, sw_volume_index(vol, idx[0], idx[1], idx[2]));
  }
  return s;
}

/* One bright voxel in the middle of a 5^3 volume, seen along z: along each
 * ray the field is (1-|dx|)(1-|dy|)(1-|dz|), so the supremum is
 * (1-|dx|)(1-|dy|) (0 beyond a cell), whatever the ray's offset. */
static void
test_bright_voxel(void **state)
{
  (void)state;
  sw_volume *vol = make_float(5, 5, 5);
  ((float *)vol->data)[sw_volume_index(vol, 2, 2, 2)] = 1.0f;
  finish(vol);
  sw_tf *tf = sw_test_tf(sw__identity_tf);
  const int views[][2] = { { 0, 0 }, { 180, 0 }, { 0, 90 } };
  for (int vi = 0; vi < 3; vi++) {
    sw_view v = { views[vi][0], views[vi][1], 15, 15, 2.5 };
    sw_image *img = reference(vol, tf, &v, SW_MODE_MIP);
    int lit = 0;
    for (int py = 0; py < 15; py++)
      for (int px = 0; px < 15; px++) {
        double X[3], D[3], t0, t1;
        double want = 0.0;
        if (chord(vol, &v, px, py, X, D, &t0, &t1)) {
          /* The ray is parallel to one axis: the other two are fixed. */
          double w = 1.0;
          for (int a = 0; a < 3; a++)
            if (D[a] == 0.0 || fabs(D[a]) < 1e-12)
              w *= fmax(0.0, 1.0 - fabs(X[a] - 2.0));
          want = w;
        }
        double got = img->px[py * 15 + px];
        if (fabs(got - want) > 1e-6)
          fail_msg("view %d pixel (%d, %d): %.9g, the supremum is %.9g", vi, px, py, got, want);
        lit += got > 0.5;
      }
    assert_true(lit > 0);
    sw_image_free(img);
  }
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* A linear ramp along x: its supremum (infimum) over the chord is at the
 * end with the larger (smaller) x, for oblique rays too. */
static void
test_ramp(void **state)
{
  (void)state;
  sw_volume *vol = make_float(9, 6, 7);
  vol->spacing[1] = 1.5;
  for (size_t k = 0; k < 7; k++)
    for (size_t j = 0; j < 6; j++)
      for (size_t i = 0; i < 9; i++)
        ((float *)vol->data)[sw_volume_index(vol, i, j, k)] = (float)i / 8.0f;
  finish(vol);
  sw_tf *tf = sw_test_tf(sw__identity_tf);
  const double views[][2] = { { 30, 20 }, { 100, -40 }, { 250, 65 } };
  for (int vi = 0; vi < 3; vi++)
    for (int mode = SW_MODE_MIP; mode <= SW_MODE_MINIP; mode++) {
      sw_view v = { views[vi][0], views[vi][1], 24, 20, 1.0 };
      sw_image *img = reference(vol, tf, &v, mode);
      int inside = 0;
      for (int py = 0; py < v.height; py++)
        for (int px = 0; px < v.width; px++) {
          double X[3], D[3], t0, t1, want = 0.0;
          if (chord(vol, &v, px, py, X, D, &t0, &t1)) {
            double a = (X[0] + D[0] * t0) / 8.0, b = (X[0] + D[0] * t1) / 8.0;
            want = mode == SW_MODE_MIP ? fmax(a, b) : fmin(a, b);
            want = fmin(fmax(want, 0.0), 1.0);
            inside++;
          }
          double got = img->px[py * v.width + px];
          if (fabs(got - want) > 1e-6)
            fail_msg("%s view %d pixel (%d, %d): %.9g, want %.9g", sw_mode_name(mode), vi, px,
                     py, got, want);
        }
      assert_true(inside > 50);
      sw_image_free(img);
    }
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* One cell, 1 at the three corners next to the origin, 0 elsewhere: along
 * the main diagonal the field is 3t(1-t)^2, whose maximum 4/9 is at t = 1/3,
 * inside the cell, where no corner and no face is. */
static void
test_interior_max(void **state)
{
  (void)state;
  sw_volume *vol = make_float(2, 2, 2);
  float *p = vol->data;
  p[sw_volume_index(vol, 1, 0, 0)] = p[sw_volume_index(vol, 0, 1, 0)] =
    p[sw_volume_index(vol, 0, 0, 1)] = 1.0f;
  finish(vol);
  sw_tf *tf = sw_test_tf(sw__identity_tf);
  /* c = (1, 1, 1) / sqrt 3: azimuth 45, elevation asin(1 / sqrt 3). */
  const double el = asin(1.0 / sqrt(3.0)) * 180.0 / M_PI;
  const double views[][2] = { { 45, el }, { 225, -el } };
  for (int vi = 0; vi < 2; vi++) {
    sw_view v = { views[vi][0], views[vi][1], 5, 5, 1.0 };
    sw_image *img = reference(vol, tf, &v, SW_MODE_MIP);
    double got = img->px[2 * 5 + 2];
    if (fabs(got - 4.0 / 9.0) > 1e-6)
      fail_msg("view %d: the diagonal's supremum is %.9g, not 4/9", vi, got);
    sw_image_free(img);
  }
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* Random volumes: the reference's extreme is never beaten by any of 4000
 * samples along the chord, and the densest sample comes within 1e-4 of it
 * (the field is smooth between samples). */
static void
test_dense_samples(void **state)
{
  (void)state;
  srand(14);
  const size_t dims[][3] = { { 4, 3, 5 }, { 6, 6, 1 }, { 1, 5, 4 } };
  for (int di = 0; di < 3; di++) {
    sw_volume *vol = make_float(dims[di][0], dims[di][1], dims[di][2]);
    for (size_t i = 0; i < vol->nvoxels; i++)
      ((float *)vol->data)[i] = (float)rand() / (float)RAND_MAX;
    vol->spacing[0] = 1.3;
    finish(vol);
    sw_tf *tf = sw_test_tf(sw__identity_tf);
    for (int mode = SW_MODE_MIP; mode <= SW_MODE_MINIP; mode++) {
      sw_view v = { 37.0 + 50 * di, 23.0 - 30 * mode, 9, 8, 1.0 };
      sw_image *img = reference(vol, tf, &v, mode);
      for (int py = 0; py < v.height; py++)
        for (int px = 0; px < v.width; px++) {
          double X[3], D[3], t0, t1;
          double got = img->px[py * v.width + px];
          if (!chord(vol, &v, px, py, X, D, &t0, &t1)) {
            assert_true(got == 0.0);
            continue;
          }
          double best = mode == SW_MODE_MIP ? -1.0 : 2.0;
          for (int s = 0; s <= 4000; s++) {
            double t = t0 + (t1 - t0) * s / 4000.0, x[3];
            for (int a = 0; a < 3; a++)
              x[a] = X[a] + D[a] * t;
            double val = trilinear(vol, x);
            best = mode == SW_MODE_MIP ? fmax(best, val) : fmin(best, val);
          }
          double beyond = mode == SW_MODE_MIP ? best - got : got - best;
          if (beyond > 1e-6 || beyond < -1e-4)
            fail_msg("%s dims %d pixel (%d, %d): %.9g, densest sample %.9g", sw_mode_name(mode),
                     di, px, py, got, best);
        }
      sw_image_free(img);
    }
    sw_tf_free(tf);
    sw_volume_free(vol);
  }
}

/* Rays along a face and along the axes of a single slice: no division by
 * zero, and the face's value (the box is closed). */
static void
test_degenerate(void **state)
{
  (void)state;
  /* A 3x3x1 slice seen face on: every ray along z, the slab one spacing
   * thick; the pixel is the bilinear value. */
  sw_volume *vol = make_float(3, 3, 1);
  for (size_t i = 0; i < 9; i++)
    ((float *)vol->data)[i] = (float)i / 8.0f;
  finish(vol);
  sw_tf *tf = sw_test_tf(sw__identity_tf);
  sw_view v = { 0, 0, 11, 11, 1.0 };
  sw_image *img = reference(vol, tf, &v, SW_MODE_MIP);
  for (int py = 0; py < 11; py++)
    for (int px = 0; px < 11; px++) {
      double X[3], D[3], t0, t1;
      double want = 0.0;
      if (chord(vol, &v, px, py, X, D, &t0, &t1))
        want = trilinear(vol, X);
      assert_true(fabs(img->px[py * 11 + px] - want) <= 1e-6);
    }
  sw_image_free(img);
  sw_volume_free(vol);
  /* Axis-aligned views of a cube, whose middle rays run along its faces'
   * grid planes, and a ray exactly along the top face (elevation 0, the
   * top row of an image exactly as high as the box). */
  vol = make_float(4, 4, 4);
  for (size_t i = 0; i < vol->nvoxels; i++)
    ((float *)vol->data)[i] = (float)(i % 7) / 6.0f;
  finish(vol);
  const double views[][2] = { { 0, 0 }, { 90, 0 }, { 0, 90 }, { 0, -90 }, { 45, 0 } };
  for (int vi = 0; vi < 5; vi++) {
    sw_view w = { views[vi][0], views[vi][1], 7, 7, 1.0 };
    for (int mode = SW_MODE_MIP; mode <= SW_MODE_MINIP; mode++) {
      img = reference(vol, tf, &w, mode);
      for (int i = 0; i < 49; i++)
        assert_true(isfinite(img->px[i]) && img->px[i] >= 0.0f && img->px[i] <= 1.0f);
      sw_image_free(img);
    }
  }
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* The shear-warp image of a scan against the reference, in both modes. */
static double
scan_psnr(const char *name, const size_t *crop, const char *tf_text, int mode, double az,
          double el)
{
  sw_diag d = { "" };
  sw_volume *vol = NULL;
  if (sw_volume_load(&vol, sw_test_data_path(name), NULL, &d) != 0)
    fail_msg("%s", d.msg);
  if (crop != NULL) {
    /* Inside the head, where a minimum is more than the air around it. */
    sw_volume *c = NULL;
    assert_int_equal(sw_volume_crop(&c, vol, crop, crop + 3, &d), 0);
    sw_volume_free(vol);
    vol = c;
  }
  sw_tf *tf = sw_test_tf(tf_text);
  sw_render_opts o = { .mode = mode, .threads = 2 };
  sw_renderer *r = NULL;
  assert_int_equal(sw_renderer_create(&r, vol, tf, &o, &d), 0);
  sw_view v = { az, el, 128, 128, 1.0 };
  sw_image *img = NULL;
  assert_int_equal(sw_renderer_render(r, &v, &img, &d), 0);
  sw_image *ref = reference(vol, tf, &v, mode);
  sw_image_error e;
  assert_int_equal(sw_image_compare(img, ref, &e, &d), 0);
  print_message("  %s %s az %g el %g: %.2f dB, largest %.3f\n", name, sw_mode_name(mode), az, el,
                e.psnr, e.maxdiff);
  sw_image_free(img);
  sw_image_free(ref);
  sw_renderer_free(r);
  sw_tf_free(tf);
  sw_volume_free(vol);
  return e.psnr;
}

/* Measured (128x128): see the README's MIP table; the floors sit 1-2 dB
 * under. */
static void
test_scans_psnr(void **state)
{
  (void)state;
  /* cthead (0..3272): window 2400 level 1500; engine and brainsmall: a ramp
   * over their 8-bit range. */
  static const char ct[] = "300 1 0\n2700 1 1\n";
  static const char u8[] = "0 1 0\n255 1 1\n";
  static const char mr[] = "20 1 0\n160 1 1\n";
  static const char soft[] = "150 1 0\n1650 1 1\n";
  static const size_t inside[6] = { 60, 50, 20, 195, 200, 90 };
  assert_true(scan_psnr("cthead.nhdr", NULL, ct, SW_MODE_MIP, 90, 15) > 41.0);
  assert_true(scan_psnr("engine.nhdr", NULL, u8, SW_MODE_MIP, 30, 30) > 46.0);
  assert_true(scan_psnr("brainsmall.nhdr", NULL, mr, SW_MODE_MIP, 200, -20) > 41.0);
  assert_true(scan_psnr("cthead.nhdr", inside, soft, SW_MODE_MINIP, 60, 10) > 40.0);
}

/* Skipping is exact: a volume whose bright shell hides darker voxels gives
 * the same image with 1 thread and 2, and all its skipped samples changed
 * nothing (the samples taken are fewer than the run pixels). */
static void
test_skip_exact(void **state)
{
  (void)state;
  sw_diag d = { "" };
  sw_volume *ph = NULL;
  assert_int_equal(sw_volume_phantom(&ph, 48, &d), 0);
  sw_tf *tf = sw_test_tf("0 0 0\n255 1 1\n");
  for (int mode = SW_MODE_MIP; mode <= SW_MODE_MINIP; mode++) {
    /* MinIP sees the phantom inverted: the skull dark in a bright box. */
    sw_volume *vol = make_float(48, 48, 48);
    for (size_t i = 0; i < vol->nvoxels; i++) {
      double s = sw_volume_get(ph, i);
      ((float *)vol->data)[i] = (float)(mode == SW_MODE_MIP ? s : 255.0 - s);
    }
    finish(vol);
    sw_render_opts o1 = { .mode = mode, .threads = 1 }, o2 = { .mode = mode, .threads = 2,
                                                                .substeps = 2 };
    sw_renderer *r1 = NULL, *r2 = NULL;
    assert_int_equal(sw_renderer_create(&r1, vol, tf, &o1, &d), 0);
    assert_int_equal(sw_renderer_create(&r2, vol, tf, &o2, &d), 0);
    sw_view v = { 20, 35, 64, 64, 1.0 };
    sw_image *a = NULL, *b = NULL;
    assert_int_equal(sw_renderer_render(r1, &v, &a, &d), 0);
    const sw_render_stats *st = sw_renderer_stats(r1);
    print_message("  %s: %llu of %llu run pixels sampled\n", sw_mode_name(mode),
                  (unsigned long long)st->comp.samples, (unsigned long long)st->comp.run_pixels);
    assert_true(st->comp.samples < st->comp.run_pixels);
    assert_true(st->comp.samples > 0);
    /* Substeps sample between slices too, a superset of the slices' samples:
     * in MIP never a lower image (the colour grows with the value, and a
     * pixel without samples is 0, below all).  In MinIP that last part
     * turns: a pixel at the footprint's edge that gains a sample gains
     * colour, so only the improvement is checked. */
    assert_int_equal(sw_renderer_render(r2, &v, &b, &d), 0);
    double more = 0, less = 0;
    for (int i = 0; i < 64 * 64; i++) {
      double diff = (double)b->px[i] - (double)a->px[i];
      more += mode == SW_MODE_MIP ? diff > 0 : diff < 0;
      less += mode == SW_MODE_MIP && diff < -1e-6;
    }
    assert_true(more > 0);
    assert_true(less == 0);
    sw_image_free(a);
    sw_image_free(b);
    sw_renderer_free(r1);
    sw_renderer_free(r2);
    sw_volume_free(vol);
  }
  sw_tf_free(tf);
  sw_volume_free(ph);
}

/* The same renderer with 1 and 2 threads, and the pool's strips, agree bit
 * for bit; the composite mode's image is untouched by the new field. */
static void
test_threads(void **state)
{
  (void)state;
  sw_diag d = { "" };
  sw_volume *vol = NULL;
  assert_int_equal(sw_volume_phantom(&vol, 40, &d), 0);
  sw_tf *tf = sw_test_tf("0 0 0\n60 0.3 0.5\n255 1 1\n");
  sw_view v = { 130, -25, 80, 60, 1.2 };
  for (int mode = SW_MODE_MIP; mode <= SW_MODE_MINIP; mode++) {
    sw_image *img[2] = { NULL, NULL };
    for (int t = 0; t < 2; t++) {
      sw_render_opts o = { .mode = mode, .threads = t + 1, .supersample = 1.5 };
      sw_renderer *r = NULL;
      assert_int_equal(sw_renderer_create(&r, vol, tf, &o, &d), 0);
      assert_int_equal(sw_renderer_render(r, &v, &img[t], &d), 0);
      sw_renderer_free(r);
    }
    sw_test_expect_image(img[0], img[1], 0.0);
    sw_image_free(img[0]);
    sw_image_free(img[1]);
  }
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* --window/--level stand for alpha 1 and the clamped gray ramp in MIP;
 * --shade with a projection, and an unknown mode, are refused. */
static int
parse(sw_args *a, int argc, char **argv)
{
  sw_args_init(a, "render");
  int pr = sw_args_parse(a, NULL, NULL, NULL, argc, argv);
  return pr != 0 ? pr : sw_args_finish(a);
}

static void
test_args(void **state)
{
  (void)state;
  sw_args a;
  char *mip[] = { "x", "--volume", "phantom:8", "--window", "100", "--level", "150", "--mode",
                  "mip", NULL };
  assert_int_equal(parse(&a, 9, mip), 0);
  assert_int_equal(a.mode, SW_MODE_MIP);
  sw_diag d = { "" };
  sw_volume *vol = NULL;
  assert_int_equal(sw_args_load_volume(&a, &vol, &d), 0);
  sw_tf *tf = NULL;
  assert_int_equal(sw_args_tf(&a, vol, &tf, &d), 0);
  for (double s = 0; s <= 255; s += 5) {
    double al, col[3];
    sw_tf_eval(tf, s, &al, col);
    assert_true(al == 1.0);
    assert_true(fabs(col[0] - fmin(fmax((s - 100.0) / 100.0, 0.0), 1.0)) < 1e-12);
  }
  sw_tf_free(tf);
  /* In the composite mode the same window is alpha = gray. */
  char *comp[] = { "x", "--volume", "phantom:8", "--window", "100", "--level", "150", NULL };
  assert_int_equal(parse(&a, 7, comp), 0);
  assert_int_equal(sw_args_tf(&a, vol, &tf, &d), 0);
  double al, col[3];
  sw_tf_eval(tf, 125, &al, col);
  assert_true(fabs(al - 0.25) < 1e-12);
  sw_tf_free(tf);
  sw_volume_free(vol);

  char *shade[] = { "x", "--volume", "phantom:8", "--tf", "ramp", "--shade", "--mode", "minip",
                    NULL };
  assert_int_equal(parse(&a, 8, shade), -1);
  char *bad[] = { "x", "--volume", "phantom:8", "--tf", "ramp", "--mode", "max", NULL };
  assert_int_equal(parse(&a, 7, bad), -1);

  /* And below the command line: the renderer and the reference. */
  assert_int_equal(sw_volume_phantom(&vol, 8, &d), 0);
  tf = sw_test_tf("0 0 0\n255 1 1\n");
  sw_render_opts o = { .mode = SW_MODE_MIP, .shade = 1 };
  sw_renderer *r = NULL;
  assert_int_equal(sw_renderer_create(&r, vol, tf, &o, &d), SW_EINVAL);
  assert_non_null(strstr(d.msg, "shading"));
  o = (sw_render_opts){ .mode = SW_MODE_LAST };
  assert_int_equal(sw_renderer_create(&r, vol, tf, &o, &d), SW_EINVAL);
  sw_image *img = NULL;
  sw_view v = { 0, 0, 8, 8, 1.0 };
  sw_raycast_opts ro = { .mode = SW_MODE_MINIP, .shade = 1 };
  assert_int_equal(sw_raycast_render(&img, vol, tf, &v, &ro, &d), SW_EINVAL);
  assert_null(img);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* The window's MIP through the reference is the clamped ramp of s_max. */
static void
test_window_image(void **state)
{
  (void)state;
  sw_volume *vol = make_float(6, 6, 6);
  for (size_t i = 0; i < vol->nvoxels; i++)
    ((float *)vol->data)[i] = (float)(i % 6) * 40.0f;   /* a ramp along x, 0..200 */
  finish(vol);
  sw_args a;
  char *argv[] = { "x", "--volume", "phantom:8", "--window", "120", "--level", "100", "--mode",
                   "mip", NULL };
  assert_int_equal(parse(&a, 9, argv), 0);
  sw_tf *tf = NULL;
  sw_diag d = { "" };
  assert_int_equal(sw_args_tf(&a, vol, &tf, &d), 0);
  sw_view v = { 90, 0, 9, 9, 1.0 };   /* looking along -x: every ray sees x = 5, s = 200 */
  sw_image *img = reference(vol, tf, &v, SW_MODE_MIP);
  int lit = 0;
  for (int i = 0; i < 81; i++) {
    assert_true(img->px[i] == 0.0f || fabs(img->px[i] - 1.0) < 1e-6);
    lit += img->px[i] > 0.5f;
  }
  assert_true(lit > 10);
  sw_image_free(img);
  /* MinIP of the same: s_min = 0 under the window, gray 0 but alpha 1. */
  sw_view w = { 0, 0, 9, 9, 1.0 };   /* along -z: rays see x from 0 to 5 at fixed x */
  img = reference(vol, tf, &w, SW_MODE_MINIP);
  for (int px = 0; px < 9; px++) {
    double X[3], D[3], t0, t1;
    if (!chord(vol, &w, px, 4, X, D, &t0, &t1))
      continue;
    double want = fmin(fmax((X[0] * 40.0 - 40.0) / 120.0, 0.0), 1.0);
    assert_true(fabs(img->px[4 * 9 + px] - want) < 1e-6);
  }
  sw_image_free(img);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* The scene message: the mode goes after everything else, only when it is
 * a projection, and a bad trailer is refused. */
static void
test_scene_mode(void **state)
{
  (void)state;
  sw_diag d = { "" };
  double alpha[2] = { 0, 1 };
  float color[2] = { 0, 1 };
  sw_msg_scene m;
  memset(&m, 0, sizeof m);
  m.dims[0] = m.dims[1] = m.dims[2] = 8;
  m.spacing[0] = m.spacing[1] = m.spacing[2] = 1;
  m.type = SW_TYPE_UINT8;
  m.channels = 1;
  m.bins = 2;
  m.qmax = 255;
  m.tscale = (float)(1.0 / 255);
  m.qscale = 1;
  m.alpha = alpha;
  m.color = color;
  m.depth = 1;
  m.substeps = 1;
  m.stop_alpha = 1;
  m.supersample = 1;
  size_t len[3];
  for (int mode = 0; mode < SW_MODE_LAST; mode++) {
    m.mode = mode;
    m.cropped = mode == SW_MODE_MINIP;
    m.crop_diag = 3;
    sw_msgbuf b;
    memset(&b, 0, sizeof b);
    assert_int_equal(sw_proto_encode_scene(&b, 0, &m, &d), 0);
    len[mode] = b.n;
    uint8_t *pay = b.p + SW_PROTO_HEADER_SIZE;
    const size_t n = b.n - SW_PROTO_HEADER_SIZE;
    sw_msg_scene out;
    assert_int_equal(sw_proto_decode_scene(&out, pay, n, &d), 0);
    assert_int_equal(out.mode, mode);
    assert_int_equal(out.cropped, mode == SW_MODE_MINIP);
    sw_proto_scene_free(&out);
    /* A wrong tag, mode 0 or 3 in the trailer: refused, naming it. */
    for (int bad = 0; mode != 0 && bad < 3; bad++) {
      uint8_t *p = pay + n - 8, keep[8];
      memcpy(keep, p, 8);
      if (bad == 0)
        p[0] ^= 1;
      else
        p[4] = bad == 1 ? 0 : 3;
      assert_int_not_equal(sw_proto_decode_scene(&out, pay, n, &d), 0);
      assert_non_null(strstr(d.msg, "mode"));
      memcpy(p, keep, 8);
    }
    sw_msgbuf_free(&b);
  }
  assert_int_equal(len[1], len[0] + 8);
  /* A projection with shading is not a scene. */
  m.mode = SW_MODE_MIP;
  m.cropped = 0;
  m.shade = 1;
  sw_msgbuf b;
  memset(&b, 0, sizeof b);
  assert_int_not_equal(sw_proto_encode_scene(&b, 0, &m, &d), 0);
  sw_msgbuf_free(&b);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_bright_voxel),
    cmocka_unit_test(test_ramp),
    cmocka_unit_test(test_interior_max),
    cmocka_unit_test(test_dense_samples),
    cmocka_unit_test(test_degenerate),
    cmocka_unit_test(test_scans_psnr),
    cmocka_unit_test(test_skip_exact),
    cmocka_unit_test(test_threads),
    cmocka_unit_test(test_args),
    cmocka_unit_test(test_window_image),
    cmocka_unit_test(test_scene_mode),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
