/* test_volpack.c: VolPack and SCENE.md's camera line up (built and run only
 * by `make bench-volpack`).
 *
 * A small bright Gaussian blob off the centre of an anisotropic volume is
 * rendered by VolPack (coordinator/volpack.c) and by the reference ray
 * caster at several views; the intensity-weighted centroids of the two
 * images must agree to well under half a pixel.  VolPack's PSNR against the
 * reference on the phantom (and on cthead when the data is present) is
 * printed with its preprocessing and frame times, with only a sanity floor.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sw_image.h"
#include "sw_imagefile.h"
#include "sw_raycast.h"
#include "sw_renderer.h"
#include "sw_test.h"
#include "sw_tf.h"
#include "sw_volpack.h"
#include "sw_volume.h"
#include "sw_now.h"

static const double sw__views[][2] = {
  {0, 0}, {30, 20}, {120, -40}, {250, 70}, {90, 0}, {0, 90}, {200, 10},
};
#define SW__NVIEWS (sizeof(sw__views) / sizeof(sw__views[0]))

static void
check_ok(int rc, const sw_diag *d)
{
  if (rc != 0)
    fail_msg("error %s: %s", sw_err_name(rc), d->msg);
}

static sw_tf *
parse_tf(const char *text)
{
  sw_tf *tf = NULL;
  sw_diag d;
  check_ok(sw_tf_parse(&tf, text, strlen(text), "test.tf", &d), &d);
  return tf;
}

/* Intensity-weighted centroid in pixel-centre coordinates (x + 0.5). */
static void
centroid(const sw_image *img, double *cx, double *cy)
{
  double sw = 0, sx = 0, sy = 0;
  for (int y = 0; y < img->height; y++)
    for (int x = 0; x < img->width; x++) {
      double v = img->px[((size_t)y * img->width + x) * img->channels];
      sw += v;
      sx += v * (x + 0.5);
      sy += v * (y + 0.5);
    }
  assert_true(sw > 0);
  *cx = sx / sw;
  *cy = sy / sw;
}

/* A Gaussian of sigma 1.5 voxels (about 3 voxels wide) at an off-centre,
 * off-grid position of a 48 x 40 x 32 float volume. */
static sw_volume *
make_blob(const double spacing[3])
{
  sw_volume *vol = NULL;
  sw_diag d;
  check_ok(sw_volume_create(&vol, 48, 40, 32, SW_TYPE_FLOAT32, &d), &d);
  memcpy(vol->spacing, spacing, sizeof(vol->spacing));
  const double c[3] = {13.3, 26.6, 10.8}, sigma = 1.5;
  float *p = vol->data;
  for (size_t k = 0; k < 32; k++)
    for (size_t j = 0; j < 40; j++)
      for (size_t i = 0; i < 48; i++) {
        double dx = i - c[0], dy = j - c[1], dz = k - c[2];
        p[sw_volume_index(vol, i, j, k)] =
            (float)exp(-(dx * dx + dy * dy + dz * dz) / (2 * sigma * sigma));
      }
  check_ok(sw_volume_update_range(vol, &d), &d);
  return vol;
}

static void
blob_alignment(const double spacing[3], int shade, double zoom)
{
  sw_diag d;
  sw_volume *vol = make_blob(spacing);
  /* Emission grows with the value; faint enough that the whole blob shows. */
  sw_tf *tf = parse_tf("0 0 1\n1 0.6 1\n");
  sw_vp *vp = NULL;
  check_ok(sw_vp_create(&vp, vol, tf, shade, &d), &d);
  double worst = 0;
  for (size_t v = 0; v < SW__NVIEWS; v++) {
    sw_view view = {sw__views[v][0], sw__views[v][1], 160, 128, zoom};
    sw_image *a = NULL, *b = NULL;
    check_ok(sw_vp_render(vp, &view, &a, &d), &d);
    sw_raycast_opts ro = {0};
    ro.shade = shade;
    check_ok(sw_raycast_render(&b, vol, tf, &view, &ro, &d), &d);
    double ax, ay, bx, by;
    centroid(a, &ax, &ay);
    centroid(b, &bx, &by);
    double off = hypot(ax - bx, ay - by);
    printf("  blob spacing %g,%g,%g%s zoom %g view (%g, %g): centroid "
           "volpack (%.3f, %.3f) reference (%.3f, %.3f) offset (%+.3f, %+.3f) "
           "px\n",
           spacing[0], spacing[1], spacing[2], shade ? " shaded" : "", zoom,
           view.azimuth, view.elevation, ax, ay, bx, by, ax - bx, ay - by);
    if (off > worst)
      worst = off;
    assert_true(fabs(ax - bx) < 0.25);
    assert_true(fabs(ay - by) < 0.25);
    sw_image_free(a);
    sw_image_free(b);
  }
  printf("  largest centroid offset %.3f px\n", worst);
  sw_vp_free(vp);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

static void
test_blob_unit_spacing(void **state)
{
  (void)state;
  const double s[3] = {1, 1, 1};
  blob_alignment(s, 0, 1);
}

static void
test_blob_anisotropic(void **state)
{
  (void)state;
  const double s[3] = {0.9, 1.3, 2.0};
  blob_alignment(s, 0, 1);
  blob_alignment(s, 1, 1.5);
}

/* PSNR of VolPack against the reference over a few views; prints times. */
static double
compare_views(const char *label, const sw_volume *vol, const sw_tf *tf,
              int shade, int size, const double (*views)[2], size_t nviews)
{
  sw_diag d;
  sw_vp *vp = NULL;
  double tc = sw_now_ms();
  check_ok(sw_vp_create(&vp, vol, tf, shade, &d), &d);
  tc = sw_now_ms() - tc;
  double worst = INFINITY, sum_ms = 0;
  for (size_t v = 0; v < nviews; v++) {
    sw_view view = {views[v][0], views[v][1], size, size, 1};
    sw_image *a = NULL, *b = NULL;
    /* A warm-up render on the first view, so the frame time excludes
     * VolPack's one-time buffer allocation. */
    if (v == 0) {
      check_ok(sw_vp_render(vp, &view, &a, &d), &d);
      sw_image_free(a);
      a = NULL;
    }
    double t0 = sw_now_ms();
    check_ok(sw_vp_render(vp, &view, &a, &d), &d);
    double ms = sw_now_ms() - t0;
    sum_ms += ms;
    sw_raycast_opts ro = {0};
    ro.shade = shade;
    check_ok(sw_raycast_render(&b, vol, tf, &view, &ro, &d), &d);
    sw_image_error err;
    check_ok(sw_image_compare(a, b, &err, &d), &d);
    /* SW_VP_DUMP=DIR keeps both images for a look. */
    const char *dump = getenv("SW_VP_DUMP");
    if (dump) {
      char path[512];
      snprintf(path, sizeof(path), "%s/%s%s_%g_%g_volpack.png", dump, label,
               shade ? "_shaded" : "", view.azimuth, view.elevation);
      for (char *c = path + strlen(dump) + 1; *c; c++)
        if (*c == ' ' || *c == '/' || *c == ':')
          *c = '_';
      check_ok(sw_png_write(a, path, 8, &d), &d);
      memcpy(strstr(path, "_volpack.png"), "_ref.png", sizeof("_ref.png"));
      check_ok(sw_png_write(b, path, 8, &d), &d);
    }
    printf("  %s%s view (%g, %g): PSNR %.2f dB, max diff %.3f, %.1f ms\n",
           label, shade ? " shaded" : "", view.azimuth, view.elevation,
           err.psnr, err.maxdiff, ms);
    if (err.psnr < worst)
      worst = err.psnr;
    sw_image_free(a);
    sw_image_free(b);
  }
  printf("  %s%s: preprocessing (vpClassifyVolume) %.1f ms of %.1f ms in "
         "sw_vp_create, encoding %zu bytes, mean frame %.1f ms, worst PSNR "
         "%.2f dB\n",
         label, shade ? " shaded" : "", sw_vp_preprocess_ms(vp), tc,
         sw_vp_encoding_bytes(vp), sum_ms / nviews, worst);
  sw_vp_free(vp);
  return worst;
}

static const double sw__orbit[][2] = {
  {0, 0}, {30, 20}, {75, -15}, {120, -40}, {200, 10}, {250, 70},
};

static void
test_phantom_psnr(void **state)
{
  (void)state;
  sw_diag d;
  sw_volume *vol = NULL;
  check_ok(sw_volume_load(&vol, "phantom:64", NULL, &d), &d);
  sw_tf *tf = NULL;
  check_ok(sw_tf_load(&tf, "docs/phantom.tf", &d), &d);
  size_t n = sizeof(sw__orbit) / sizeof(sw__orbit[0]);
  assert_true(compare_views("phantom:64 docs/phantom.tf", vol, tf, 0, 256,
                            sw__orbit, n) > 20);
  assert_true(compare_views("phantom:64 docs/phantom.tf", vol, tf, 1, 256,
                            sw__orbit, n) > 20);
  sw_tf_free(tf);
  check_ok(sw_tf_preset(&tf, "ct-bone", vol->vmin, vol->vmax, &d), &d);
  assert_true(compare_views("phantom:64 ct-bone", vol, tf, 0, 256, sw__orbit,
                            n) > 20);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

static void
test_cthead_psnr(void **state)
{
  (void)state;
  const char *path = sw_test_data_path("cthead.nhdr");
  sw_diag d;
  sw_volume *vol = NULL;
  check_ok(sw_volume_load(&vol, path, NULL, &d), &d);
  sw_tf *tf = NULL;
  check_ok(sw_tf_from_spec(&tf, "ct-bone", vol->vmin, vol->vmax, &d), &d);
  size_t n = sizeof(sw__orbit) / sizeof(sw__orbit[0]);
  assert_true(compare_views("cthead ct-bone", vol, tf, 0, 256, sw__orbit, n) >
              20);
  assert_true(compare_views("cthead ct-bone", vol, tf, 1, 256, sw__orbit, n) >
              20);
  sw_tf_free(tf);
  sw_volume_free(vol);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_blob_unit_spacing),
    cmocka_unit_test(test_blob_anisotropic),
    cmocka_unit_test(test_phantom_psnr),
    cmocka_unit_test(test_cthead_psnr),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
