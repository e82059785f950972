/* test_raycast.c: the reference ray caster against closed forms.
 *
 * A constant box has an exact image, 1 - (1 - alpha)^L with L the chord of
 * the pixel's ray through the world box, which this file computes on its own
 * by slab intersection.  Smooth volumes check convergence in the step; the
 * rest checks channels, threads, shading, skipping and the argument checks.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "sw_test.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "sw_raycast.h"

static sw_volume *
make_volume(size_t nx, size_t ny, size_t nz, sw_scalar_type type,
            double sx, double sy, double sz)
{
  sw_volume *vol = NULL;
  sw_diag diag = {{0}};
  assert_int_equal(sw_volume_create(&vol, nx, ny, nz, type, &diag), 0);
  vol->spacing[0] = sx;
  vol->spacing[1] = sy;
  vol->spacing[2] = sz;
  return vol;
}

static void
set_voxel(sw_volume *vol, size_t idx, double v)
{
  if (vol->type == SW_TYPE_UINT8)
    ((uint8_t *)vol->data)[idx] = (uint8_t)v;
  else
    ((float *)vol->data)[idx] = (float)v;
}

static sw_volume *
make_constant(size_t nx, size_t ny, size_t nz, double sx, double sy, double sz,
              double value)
{
  sw_volume *vol = make_volume(nx, ny, nz, SW_TYPE_UINT8, sx, sy, sz);
  for (size_t i = 0; i < vol->nvoxels; i++)
    set_voxel(vol, i, value);
  vol->vmin = vol->vmax = value;
  return vol;
}

/* exp(-r^2 / (2 sigma^2)) around the centre, float32. */
static sw_volume *
make_blob(size_t n, double sigma)
{
  sw_volume *vol = make_volume(n, n, n, SW_TYPE_FLOAT32, 1, 1, 1);
  double h = (double)(n - 1) / 2.0;
  for (size_t k = 0; k < n; k++)
    for (size_t j = 0; j < n; j++)
      for (size_t i = 0; i < n; i++) {
        double x = (double)i - h, y = (double)j - h, z = (double)k - h;
        double r2 = x * x + y * y + z * z;
        set_voxel(vol, sw_volume_index(vol, i, j, k), exp(-r2 / (2 * sigma * sigma)));
      }
  vol->vmin = 0;
  vol->vmax = 1;
  return vol;
}

static sw_tf *
make_tf(const char *text)
{
  sw_tf *tf = NULL;
  sw_diag diag = {{0}};
  int err = sw_tf_parse(&tf, text, strlen(text), "test.tf", &diag);
  if (err != 0)
    fail_msg("sw_tf_parse: %s", diag.msg);
  return tf;
}

static sw_image *
render(const sw_volume *vol, const sw_tf *tf, double az, double el, int w,
       int h, double zoom, const sw_raycast_opts *opts)
{
  sw_view view = {az, el, w, h, zoom};
  sw_image *img = NULL;
  sw_diag diag = {{0}};
  int err = sw_raycast_render(&img, vol, tf, &view, opts, &diag);
  if (err != 0)
    fail_msg("sw_raycast_render: %s", diag.msg);
  assert_non_null(img);
  assert_int_equal(img->width, w);
  assert_int_equal(img->height, h);
  assert_int_equal(img->channels, tf->channels);
  return img;
}

/* Length of pixel (px, py)'s ray inside the world box, by slab intersection
 * in world space: half-extent (n - 1) s / 2, or s / 2 for a single sample. */
static double
chord_length(const sw_volume *vol, const sw_camera *cam, int px, int py)
{
  double p[3];
  sw_camera_ray_origin(cam, px + 0.5, py + 0.5, p);
  double tmin = -INFINITY, tmax = INFINITY;
  for (int a = 0; a < 3; a++) {
    double m = vol->dims[a] > 1 ? (double)(vol->dims[a] - 1) : 1.0;
    double b = m * vol->spacing[a] / 2.0;
    double d = cam->d[a];
    if (d == 0.0) {
      if (fabs(p[a]) > b)
        return 0.0;
      continue;
    }
    double t1 = (-b - p[a]) / d, t2 = (b - p[a]) / d;
    tmin = fmax(tmin, fmin(t1, t2));
    tmax = fmin(tmax, fmax(t1, t2));
  }
  return tmax > tmin ? tmax - tmin : 0.0;
}

/* Every pixel of a constant box equals gray * (1 - (1 - alpha)^L).  Returns
 * the number of pixels whose ray meets the box. */
static int
check_constant_box(const sw_volume *vol, double alpha, double gray, double az,
                   double el, int w, int h, double zoom, double tol)
{
  char text[128];
  snprintf(text, sizeof text, "0 %.17g %.17g\n", alpha, gray);
  sw_tf *tf = make_tf(text);
  sw_raycast_opts opts = {0};
  opts.stop_alpha = 1.0;   /* no early termination: compare with the closed form */
  sw_image *img = render(vol, tf, az, el, w, h, zoom, &opts);
  sw_view view = {az, el, w, h, zoom};
  sw_camera cam;
  assert_int_equal(sw_camera_setup(&cam, &view, vol->dims, vol->spacing, NULL), 0);
  int hits = 0;
  double worst = 0.0;
  for (int py = 0; py < h; py++)
    for (int px = 0; px < w; px++) {
      double len = chord_length(vol, &cam, px, py);
      double want = len > 0.0 ? gray * (1.0 - pow(1.0 - alpha, len)) : 0.0;
      double got = img->px[(size_t)py * (size_t)w + (size_t)px];
      if (len > 0.0)
        hits++;
      double err = fabs(got - want);
      if (err > worst)
        worst = err;
      if (err > tol)
        fail_msg("box %zux%zux%zu spacing (%g, %g, %g) view (%g, %g) zoom %g: "
                 "pixel (%d, %d) L=%.9g got %.9g want %.9g",
                 vol->dims[0], vol->dims[1], vol->dims[2], vol->spacing[0],
                 vol->spacing[1], vol->spacing[2], az, el, zoom, px, py, len,
                 got, want);
    }
  sw_image_free(img);
  sw_tf_free(tf);
  return hits;
}

static const double k_views[][2] = {
  {0, 0}, {30, 20}, {45, 0}, {90, 0}, {-45, 35}, {135, -60}, {0, 90}, {0, -90},
};
static const double k_spacings[][3] = {{1, 1, 1}, {1, 1, 4}, {0.5, 2, 1}};

static void
test_constant_box(void **state)
{
  (void)state;
  static const size_t shapes[][3] = {{9, 7, 5}, {1, 1, 1}, {1, 6, 6}, {6, 6, 1}};
  for (size_t s = 0; s < sizeof shapes / sizeof shapes[0]; s++)
    for (size_t sp = 0; sp < sizeof k_spacings / sizeof k_spacings[0]; sp++) {
      sw_volume *vol = make_constant(shapes[s][0], shapes[s][1], shapes[s][2],
                                     k_spacings[sp][0], k_spacings[sp][1],
                                     k_spacings[sp][2], 100);
      for (size_t v = 0; v < sizeof k_views / sizeof k_views[0]; v++) {
        int hits = check_constant_box(vol, 0.05, 1.0, k_views[v][0], k_views[v][1],
                                      24, 20, 1.0, 1e-6);
        assert_true(hits > 0);
      }
      sw_volume_free(vol);
    }
}

/* The default early termination stops within 1e-6 of the exact value. */
static void
test_constant_box_early_stop(void **state)
{
  (void)state;
  sw_volume *vol = make_constant(17, 13, 9, 1, 1, 1, 7);
  sw_tf *tf = make_tf("0 0.3 0.8\n");
  sw_image *img = render(vol, tf, 30, 20, 32, 32, 1.0, NULL);
  sw_view view = {30, 20, 32, 32, 1.0};
  sw_camera cam;
  assert_int_equal(sw_camera_setup(&cam, &view, vol->dims, vol->spacing, NULL), 0);
  for (int py = 0; py < 32; py++)
    for (int px = 0; px < 32; px++) {
      double len = chord_length(vol, &cam, px, py);
      double want = 0.8 * (1.0 - pow(0.7, len));
      assert_true(fabs(img->px[py * 32 + px] - want) < 2e-6);
    }
  sw_image_free(img);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* Rays exactly along the box's edges are inside (the box is closed).  With a
 * 3x3x2 box (diagonal 3) at zoom 0.75 the 2x2 pixel centres land exactly on
 * x, y = +-1, the box's side faces; each ray crosses z in [-0.5, 0.5]. */
static void
test_closed_box_edges(void **state)
{
  (void)state;
  sw_volume *vol = make_constant(3, 3, 2, 1, 1, 1, 50);
  sw_view view = {0, 0, 2, 2, 0.75};
  sw_camera cam;
  assert_int_equal(sw_camera_setup(&cam, &view, vol->dims, vol->spacing, NULL), 0);
  for (int py = 0; py < 2; py++)
    for (int px = 0; px < 2; px++) {
      double p[3];
      sw_camera_ray_origin(&cam, px + 0.5, py + 0.5, p);
      assert_true(fabs(p[0]) == 1.0 && fabs(p[1]) == 1.0);
    }
  check_constant_box(vol, 0.25, 1.0, 0, 0, 2, 2, 0.75, 1e-6);
  sw_tf *tf = make_tf("0 0.25 1\n");
  sw_image *img = render(vol, tf, 0, 0, 2, 2, 0.75, NULL);
  for (int i = 0; i < 4; i++)
    assert_true(fabs(img->px[i] - 0.25) < 1e-7);
  sw_image_free(img);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

static void
test_image_sizes_and_zoom(void **state)
{
  (void)state;
  sw_volume *vol = make_constant(10, 8, 6, 1, 1, 1, 100);
  /* One pixel: the ray through the centre. */
  assert_int_equal(check_constant_box(vol, 0.1, 1.0, 30, 20, 1, 1, 1.0, 1e-6), 1);
  /* A wide strip. */
  assert_true(check_constant_box(vol, 0.1, 1.0, -45, 35, 4096, 16, 1.0, 1e-6) > 0);
  /* Far away: the box is a few pixels in the middle. */
  int hits = check_constant_box(vol, 0.1, 1.0, 30, 20, 64, 64, 0.1, 1e-6);
  assert_true(hits > 0 && hits < 64 * 64 / 10);
  /* Close up: every ray meets the box. */
  assert_int_equal(check_constant_box(vol, 0.1, 1.0, 30, 20, 32, 32, 8.0, 1e-6),
                   32 * 32);
  sw_volume_free(vol);
}

static void
test_transparent_and_opaque(void **state)
{
  (void)state;
  sw_volume *vol = make_constant(9, 7, 5, 1, 1, 4, 100);
  sw_tf *clear = make_tf("0 0 1\n");
  sw_image *img = render(vol, clear, 30, 20, 24, 24, 1.0, NULL);
  for (size_t i = 0; i < 24 * 24; i++)
    assert_true(img->px[i] == 0.0f);
  sw_image_free(img);
  sw_tf_free(clear);

  sw_tf *opaque = make_tf("0 1 0.6\n");
  img = render(vol, opaque, 30, 20, 24, 24, 1.0, NULL);
  sw_view view = {30, 20, 24, 24, 1.0};
  sw_camera cam;
  assert_int_equal(sw_camera_setup(&cam, &view, vol->dims, vol->spacing, NULL), 0);
  int hits = 0;
  for (int py = 0; py < 24; py++)
    for (int px = 0; px < 24; px++) {
      double len = chord_length(vol, &cam, px, py);
      float want = len > 0.0 ? 0.6f : 0.0f;
      hits += len > 0.0;
      assert_true(img->px[py * 24 + px] == want);
    }
  assert_true(hits > 0);
  sw_image_free(img);
  sw_tf_free(opaque);
  sw_volume_free(vol);
}

static double
psnr(const sw_image *a, const sw_image *b)
{
  sw_image_error e;
  sw_diag diag = {{0}};
  int err = sw_image_compare(a, b, &e, &diag);
  if (err != 0)
    fail_msg("sw_image_compare: %s", diag.msg);
  return e.psnr;
}

/* Halving the step converges (the midpoint rule's error falls). */
static void
test_convergence(void **state)
{
  (void)state;
  sw_volume *vol = make_blob(24, 5.0);
  sw_tf *tf = make_tf("0 0 0\n0.3 0.1 0.5\n1 0.6 1\n");
  for (int shade = 0; shade < 2; shade++) {
    sw_image *img[3];
    double h = 0.5;
    for (int i = 0; i < 3; i++) {
      sw_raycast_opts opts = {0};
      opts.step = h;
      opts.shade = shade;
      img[i] = render(vol, tf, 30, 20, 48, 48, 1.0, &opts);
      h /= 2;
    }
    double p1 = psnr(img[0], img[1]), p2 = psnr(img[1], img[2]);
    print_message("convergence%s: step 1/2 vs 1/4: %.1f dB, 1/4 vs 1/8: %.1f dB\n",
                  shade ? " (shaded)" : "", p1, p2);
    assert_true(p1 > 60.0);
    assert_true(p2 > p1);
    for (int i = 0; i < 3; i++)
      sw_image_free(img[i]);
  }
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* An RGB function with r = g = b gives the gray function's image in every
 * channel, bit for bit. */
static void
test_gray_rgb(void **state)
{
  (void)state;
  sw_volume *vol = make_blob(20, 4.0);
  sw_tf *gray = make_tf("0 0 0.2\n0.4 0.3 0.9\n1 0.8 0.5\n");
  sw_tf *rgb = make_tf("0 0 0.2 0.2 0.2\n0.4 0.3 0.9 0.9 0.9\n1 0.8 0.5 0.5 0.5\n");
  for (int shade = 0; shade < 2; shade++) {
    sw_raycast_opts opts = {0};
    opts.step = 0.25;
    opts.shade = shade;
    sw_image *g = render(vol, gray, -45, 35, 32, 24, 1.0, &opts);
    sw_image *c = render(vol, rgb, -45, 35, 32, 24, 1.0, &opts);
    float peak = 0;
    for (size_t i = 0; i < 32 * 24; i++) {
      for (int k = 0; k < 3; k++)
        assert_true(c->px[3 * i + (size_t)k] == g->px[i]);
      peak = fmaxf(peak, g->px[i]);
    }
    assert_true(peak > 0.1f);
    sw_image_free(g);
    sw_image_free(c);
  }
  sw_tf_free(gray);
  sw_tf_free(rgb);
  sw_volume_free(vol);
}

static void
test_threads(void **state)
{
  (void)state;
  sw_volume *vol = make_blob(20, 4.0);
  sw_tf *tf = make_tf("0 0 0 0 0\n0.3 0.2 1 0.5 0\n1 0.7 0.2 0.6 1\n");
  sw_raycast_opts opts = {0};
  opts.step = 0.25;
  opts.shade = 1;
  opts.threads = 1;
  sw_image *one = render(vol, tf, 135, -60, 40, 37, 1.0, &opts);
  for (int t = 2; t <= 5; t += 3) {
    opts.threads = t;
    sw_image *many = render(vol, tf, 135, -60, 40, 37, 1.0, &opts);
    assert_memory_equal(one->px, many->px, sizeof(float) * 40 * 37 * 3);
    sw_image_free(many);
  }
  opts.threads = 0;
  sw_image *all = render(vol, tf, 135, -60, 40, 37, 1.0, &opts);
  assert_memory_equal(one->px, all->px, sizeof(float) * 40 * 37 * 3);
  sw_image_free(all);
  sw_image_free(one);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

/* A radial field max(0, 1 - r/12) on 33^3 with a near-opaque surface at
 * r ~ 12.  The centre ray runs along a grid line, where the gradient is
 * exactly along the ray: factor 1.  Near the rim the normal is oblique. */
static void
test_shading_sphere(void **state)
{
  (void)state;
  const size_t n = 33;
  sw_volume *vol = make_volume(n, n, n, SW_TYPE_FLOAT32, 1, 1, 1);
  for (size_t k = 0; k < n; k++)
    for (size_t j = 0; j < n; j++)
      for (size_t i = 0; i < n; i++) {
        double x = (double)i - 16, y = (double)j - 16, z = (double)k - 16;
        double r = sqrt(x * x + y * y + z * z);
        set_voxel(vol, sw_volume_index(vol, i, j, k), fmax(0.0, 1.0 - r / 12.0));
      }
  sw_tf *tf = make_tf("0 0 1\n0.02 1 1\n");
  sw_raycast_opts opts = {0};
  opts.step = 0.125;
  sw_image *flat = render(vol, tf, 0, 0, 33, 33, 1.0, &opts);
  opts.shade = 1;
  sw_image *lit = render(vol, tf, 0, 0, 33, 33, 1.0, &opts);
  size_t centre = 16 * 33 + 16;
  assert_true(flat->px[centre] > 0.99f);
  assert_true(fabsf(lit->px[centre] / flat->px[centre] - 1.0f) < 1e-6f);
  /* Row 10 is ~10.1 units above the centre: |n . c| ~ 0.54, factor ~ 0.68. */
  size_t rim = 10 * 33 + 16;
  assert_true(flat->px[rim] > 0.9f);
  double ratio = lit->px[rim] / flat->px[rim];
  assert_true(ratio > 0.55 && ratio < 0.8);
  for (size_t i = 0; i < n * n; i++)
    assert_true(lit->px[i] <= flat->px[i] * (1.0f + 1e-6f));
  sw_image_free(flat);
  sw_image_free(lit);

  /* A constant volume has no gradient anywhere: shading changes nothing. */
  sw_volume *cst = make_constant(9, 7, 5, 0.5, 2, 1, 30);
  sw_tf *ctf = make_tf("0 0.2 0.7\n");
  opts.shade = 0;
  flat = render(cst, ctf, 30, 20, 24, 24, 1.0, &opts);
  opts.shade = 1;
  lit = render(cst, ctf, 30, 20, 24, 24, 1.0, &opts);
  assert_memory_equal(flat->px, lit->px, sizeof(float) * 24 * 24);
  sw_image_free(flat);
  sw_image_free(lit);
  sw_tf_free(ctf);
  sw_tf_free(tf);
  sw_volume_free(cst);
  sw_volume_free(vol);
}

/* Empty-space skipping changes no sample.  With `skip` the background
 * (value 0) bricks are transparent and jumped over; `noskip` agrees with it
 * at every value >= 0 but has a non-zero alpha just below 0, so no brick is
 * empty and every sample is taken.  The images must be identical. */
static void
test_skipping_exact(void **state)
{
  (void)state;
  const size_t nx = 40, ny = 33, nz = 27;
  sw_volume *vol = make_volume(nx, ny, nz, SW_TYPE_UINT8, 1, 1.5, 1);
  for (size_t k = 0; k < nz; k++)
    for (size_t j = 0; j < ny; j++)
      for (size_t i = 0; i < nx; i++) {
        double x = (double)i - 25, y = (double)j - 12, z = (double)k - 14;
        double r = sqrt(x * x + y * y + z * z);
        /* The block starts one sample past brick faces (8, 16, 24), so a
         * ray leaving an empty brick meets opacity within half a cell. */
        int block = i >= 9 && i <= 14 && j >= 9 && j <= 20 && k >= 17 && k <= 22;
        double v = r < 7 || block ? 200 : (i == 3 && j == 30 && k == 2 ? 180 : 0);
        set_voxel(vol, sw_volume_index(vol, i, j, k), v);
      }
  sw_tf *skip = make_tf("0 0 0.3\n10 0 0.3\n200 0.4 1\n");
  sw_tf *noskip = make_tf("-1 0.5 0.3\n0 0 0.3\n10 0 0.3\n200 0.4 1\n");
  static const double views[][2] = {{0, 0}, {30, 20}, {-45, 35}, {135, -60}, {90, 0}};
  for (size_t v = 0; v < sizeof views / sizeof views[0]; v++) {
    sw_raycast_opts opts = {0};
    opts.shade = (int)(v & 1);
    opts.step = 0.3;
    sw_image *a = render(vol, skip, views[v][0], views[v][1], 48, 40, 1.0, &opts);
    sw_image *b = render(vol, noskip, views[v][0], views[v][1], 48, 40, 1.0, &opts);
    assert_memory_equal(a->px, b->px, sizeof(float) * 48 * 40);
    float peak = 0;
    for (size_t i = 0; i < 48 * 40; i++)
      peak = fmaxf(peak, a->px[i]);
    assert_true(peak > 0.5f);
    sw_image_free(a);
    sw_image_free(b);
  }
  sw_tf_free(skip);
  sw_tf_free(noskip);
  sw_volume_free(vol);
}

static void
test_bad_arguments(void **state)
{
  (void)state;
  sw_volume *vol = make_constant(4, 4, 4, 1, 1, 1, 10);
  sw_tf *tf = make_tf("0 0.5 1\n");
  sw_view view = {0, 0, 8, 8, 1.0};
  sw_image *img = NULL;
  sw_diag diag = {{0}};
  sw_raycast_opts opts = {0};

  assert_int_equal(sw_raycast_render(NULL, vol, tf, &view, NULL, &diag), SW_EINVAL);
  assert_int_equal(sw_raycast_render(&img, NULL, tf, &view, NULL, &diag), SW_EINVAL);
  assert_non_null(strstr(diag.msg, "volume"));
  assert_int_equal(sw_raycast_render(&img, vol, NULL, &view, NULL, &diag), SW_EINVAL);
  assert_int_equal(sw_raycast_render(&img, vol, tf, NULL, NULL, &diag), SW_EINVAL);
  assert_null(img);

  tf->channels = 2;
  diag.msg[0] = '\0';
  assert_int_equal(sw_raycast_render(&img, vol, tf, &view, NULL, &diag), SW_EINVAL);
  assert_non_null(strstr(diag.msg, "channels"));
  tf->channels = 1;

  sw_view bad = view;
  bad.width = 0;
  assert_int_equal(sw_raycast_render(&img, vol, tf, &bad, NULL, &diag), SW_EINVAL);
  assert_non_null(strstr(diag.msg, "view"));
  bad = view;
  bad.zoom = -1;
  assert_int_equal(sw_raycast_render(&img, vol, tf, &bad, NULL, &diag), SW_EINVAL);
  bad = view;
  bad.elevation = 91;
  assert_int_equal(sw_raycast_render(&img, vol, tf, &bad, NULL, &diag), SW_ERANGE);

  opts.step = -1;
  assert_int_equal(sw_raycast_render(&img, vol, tf, &view, &opts, &diag), SW_EINVAL);
  assert_non_null(strstr(diag.msg, "step"));
  opts.step = NAN;
  assert_int_equal(sw_raycast_render(&img, vol, tf, &view, &opts, &diag), SW_EINVAL);
  opts.step = 1e-12;
  assert_int_equal(sw_raycast_render(&img, vol, tf, &view, &opts, &diag), SW_ERANGE);
  opts.step = 0;
  opts.stop_alpha = 1.5;
  assert_int_equal(sw_raycast_render(&img, vol, tf, &view, &opts, &diag), SW_EINVAL);
  assert_non_null(strstr(diag.msg, "stop_alpha"));
  opts.stop_alpha = 0;
  opts.threads = -1;
  assert_int_equal(sw_raycast_render(&img, vol, tf, &view, &opts, &diag), SW_EINVAL);
  opts.threads = 0;

  vol->spacing[1] = 0;
  assert_int_equal(sw_raycast_render(&img, vol, tf, &view, &opts, &diag), SW_EINVAL);
  assert_non_null(strstr(diag.msg, "spacing"));
  vol->spacing[1] = 1;
  assert_null(img);

  /* A NaN sample has no meaning in the scene. */
  sw_volume *fv = make_volume(3, 3, 3, SW_TYPE_FLOAT32, 1, 1, 1);
  ((float *)fv->data)[13] = NAN;
  assert_int_equal(sw_raycast_render(&img, fv, tf, &view, &opts, &diag), SW_ERANGE);
  assert_null(img);
  sw_volume_free(fv);

  /* And the good call still works. */
  assert_int_equal(sw_raycast_render(&img, vol, tf, &view, &opts, &diag), 0);
  assert_non_null(img);
  sw_image_free(img);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_constant_box),
    cmocka_unit_test(test_constant_box_early_stop),
    cmocka_unit_test(test_closed_box_edges),
    cmocka_unit_test(test_image_sizes_and_zoom),
    cmocka_unit_test(test_transparent_and_opaque),
    cmocka_unit_test(test_convergence),
    cmocka_unit_test(test_gray_rgb),
    cmocka_unit_test(test_threads),
    cmocka_unit_test(test_shading_sphere),
    cmocka_unit_test(test_skipping_exact),
    cmocka_unit_test(test_bad_arguments),
  };
  return cmocka_run_group_tests_name("raycast", tests, NULL, NULL);
}
