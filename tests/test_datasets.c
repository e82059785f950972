/* test_datasets.c: shear-warp against the reference ray caster on every real
 * scan of the data folder ($SHEARWARP_DATA, default ../shared/data), at
 * several views, with the PSNR floors that the README quotes, and the
 * principal axis's switch on the CT scans (README "Accuracy").  Without the
 * folder these tests are skipped, except under CI=true where that fails. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sw_raycast.h"
#include "sw_renderer.h"
#include "sw_test.h"

typedef struct {
  const char *file;
  const char *tf;
  int shade;
  double floor_db;   /* lowest PSNR accepted over the views below */
} dataset;

static const dataset DATASETS[] = {
  { "cthead.nhdr", "ct-bone", 0, 31.5 },
  { "cthead.nhdr", "ct-skin", 1, 39.5 },
  { "brainsmall.nhdr", "mr", 0, 42.0 },
  { "headsq.nhdr", "ct-skin", 0, 36.5 },
  { "engine.nhdr", "ct-bone", 1, 34.0 },
  { "bonsai.nhdr", "ct-skin", 0, 39.0 },
  { "lobster.nhdr", "ramp", 0, 49.5 },
  { "BostonTeapot.nhdr", "ramp", 0, 53.0 },
  { "neghip.nhdr", "ramp", 0, 40.5 },
  { "fuel.nhdr", "ramp", 0, 44.0 },
  { "hydrogenAtom.nhdr", "ramp", 0, 70.0 },
  { "nucleon.nhdr", "ramp", 0, 60.0 },
  { "marschnerlobb.nhdr", "ramp", 0, 28.0 },
  { "silicium.nhdr", "ramp", 0, 38.5 },
  { "shockwave.nhdr", "ramp", 0, 42.0 },
  { "ironProt.nhdr", "ramp", 0, 35.5 },
};

static const double VIEWS[][2] = { { 30, 20 }, { 135, -30 }, { 250, 60 } };
#define IMG 160

static void
test_dataset(void **state)
{
  const dataset *ds = *state;
  const char *path = sw_test_data_path(ds->file);
  sw_volume *vol = NULL;
  sw_tf *tf = NULL;
  sw_renderer *r = NULL;
  sw_diag d = { "" };
  if (sw_volume_load(&vol, path, NULL, &d) != 0)
    fail_msg("%s", d.msg);
  if (sw_tf_from_spec(&tf, ds->tf, vol->vmin, vol->vmax, &d) != 0)
    fail_msg("%s", d.msg);
  sw_render_opts o = { .shade = ds->shade, .stop_alpha = 0, .tf_bins = 0, .threads = 0 };
  if (sw_renderer_create(&r, vol, tf, &o, &d) != 0)
    fail_msg("%s", d.msg);
  double worst = INFINITY;
  for (size_t i = 0; i < sizeof VIEWS / sizeof VIEWS[0]; i++) {
    sw_view v = { VIEWS[i][0], VIEWS[i][1], IMG, IMG, 1.0 };
    sw_image *a = NULL, *b = NULL;
    sw_raycast_opts ro = { 0, 0, ds->shade, 0, 0 };
    if (sw_renderer_render(r, &v, &a, &d) != 0 || sw_raycast_render(&b, vol, tf, &v, &ro, &d) != 0)
      fail_msg("%s: %s", ds->file, d.msg);
    sw_image_error e;
    assert_int_equal(sw_image_compare(a, b, &e, &d), 0);
    print_message("  %-20s %-8s%s az %4.0f el %4.0f: PSNR %6.2f dB  max %.3f  (%.0f ms)\n",
                  ds->file, ds->tf, ds->shade ? " shaded" : "       ", v.azimuth, v.elevation,
                  e.psnr, e.maxdiff, sw_renderer_stats(r)->total_ms);
    if (e.psnr < worst)
      worst = e.psnr;
    sw_image_free(a);
    sw_image_free(b);
  }
  sw_renderer_free(r);
  sw_tf_free(tf);
  sw_volume_free(vol);
  if (!(worst >= ds->floor_db))
    fail_msg("%s with %s: worst PSNR %.2f dB is below the floor %.1f dB", ds->file, ds->tf,
             worst, ds->floor_db);
}

/* The principal axis's switch on a real scan: the views just either side
 * of it (x against z at elevations whose largest ray component is not y)
 * are factored along different axes, and the jump between their images
 * (the "pop") is held to the rule of issue 13: the switch adds no more
 * error than either view has against its exact image, to within
 * SWITCH_TOL (a factor on the RMSE).  Two renderers whose errors were of
 * one size and unrelated would differ by sqrt(2) times it; the measured
 * worst is 1.17 at 256x256 (README) and 1.11 here, and a factorization off by a
 * fraction of a pixel on one side would differ by several times it. */
typedef struct {
  const char *file;
  struct { const char *tf; int shade; } scene[2];
} switch_case;

static const switch_case SWITCHES[] = {
  { "engine.nhdr", { { "ct-bone", 1 }, { "ct-skin", 0 } } },
  { "bonsai.nhdr", { { "ct-skin", 0 }, { "ct-bone", 1 } } },
  { "cthead.nhdr", { { "ct-skin", 1 }, { "ct-bone", 0 } } },
};
/* At elevation 0 the two sides sample nearly the same points (the pop is
 * 0.04-0.8 of the lesser error at 256x256, README); off it they do not. */
static const double SWITCH_ELEVATIONS[] = { 20 };
#define SWITCH_TOL 1.25
#define SWITCH_EPS 0.001   /* degrees either side of the switch */

static void
test_switch(void **state)
{
  const switch_case *sc = *state;
  const char *path = sw_test_data_path(sc->file);
  sw_volume *vol = NULL;
  sw_diag d = { "" };
  if (sw_volume_load(&vol, path, NULL, &d) != 0)
    fail_msg("%s", d.msg);
  /* |d_x| / sx = |d_z| / sz where tan(azimuth) = sx / sz, at any elevation. */
  const double az = atan2(vol->spacing[0], vol->spacing[2]) * 180.0 / M_PI;
  for (int s = 0; s < 2; s++) {
    sw_tf *tf = NULL;
    sw_renderer *r = NULL;
    if (sw_tf_from_spec(&tf, sc->scene[s].tf, vol->vmin, vol->vmax, &d) != 0)
      fail_msg("%s", d.msg);
    const int shade = sc->scene[s].shade;
    sw_render_opts o = { .shade = shade };
    if (sw_renderer_create(&r, vol, tf, &o, &d) != 0)
      fail_msg("%s", d.msg);
    for (size_t e = 0; e < sizeof SWITCH_ELEVATIONS / sizeof SWITCH_ELEVATIONS[0]; e++) {
      sw_image *sw[2] = { NULL, NULL }, *ref[2] = { NULL, NULL };
      int axis[2];
      for (int side = 0; side < 2; side++) {
        sw_view v = { az + (side ? SWITCH_EPS : -SWITCH_EPS), SWITCH_ELEVATIONS[e], IMG, IMG, 1.0 };
        sw_raycast_opts ro = { .shade = shade };
        if (sw_renderer_render(r, &v, &sw[side], &d) != 0 ||
            sw_raycast_render(&ref[side], vol, tf, &v, &ro, &d) != 0)
          fail_msg("%s: %s", sc->file, d.msg);
        axis[side] = sw_renderer_stats(r)->axis;
      }
      /* z below the switch, x above it: the test is of a switch. */
      assert_int_equal(axis[0], 2);
      assert_int_equal(axis[1], 0);
      sw_image_error pop, ea, eb, er;
      assert_int_equal(sw_image_compare(sw[0], sw[1], &pop, &d), 0);
      assert_int_equal(sw_image_compare(sw[0], ref[0], &ea, &d), 0);
      assert_int_equal(sw_image_compare(sw[1], ref[1], &eb, &d), 0);
      assert_int_equal(sw_image_compare(ref[0], ref[1], &er, &d), 0);
      const double least = ea.rmse < eb.rmse ? ea.rmse : eb.rmse;
      print_message("  %-12s %-8s%s el %3.0f, az %.3f -/+ %.3f: pop %6.2f dB, views %6.2f / "
                    "%6.2f dB, references %6.2f dB; pop %.3f of the lesser error\n",
                    sc->file, sc->scene[s].tf, shade ? " shaded" : "       ",
                    SWITCH_ELEVATIONS[e], az, SWITCH_EPS, pop.psnr, ea.psnr, eb.psnr, er.psnr,
                    pop.rmse / least);
      if (!(pop.rmse <= SWITCH_TOL * least))
        fail_msg("%s %s at elevation %.0f: the switch's pop (RMSE %.5f) exceeds %.2f times "
                 "the lesser of the views' errors (%.5f)", sc->file, sc->scene[s].tf,
                 SWITCH_ELEVATIONS[e], pop.rmse, SWITCH_TOL, least);
      for (int side = 0; side < 2; side++) {
        sw_image_free(sw[side]);
        sw_image_free(ref[side]);
      }
    }
    sw_renderer_free(r);
    sw_tf_free(tf);
  }
  sw_volume_free(vol);
}

int
main(void)
{
  enum { N = sizeof DATASETS / sizeof DATASETS[0], NS = sizeof SWITCHES / sizeof SWITCHES[0] };
  struct CMUnitTest tests[N + NS];
  static char names[NS][64];
  for (size_t i = 0; i < N; i++) {
    tests[i] = (struct CMUnitTest)cmocka_unit_test_prestate(test_dataset, (void *)&DATASETS[i]);
    tests[i].name = DATASETS[i].file;
  }
  for (size_t i = 0; i < NS; i++) {
    tests[N + i] = (struct CMUnitTest)cmocka_unit_test_prestate(test_switch, (void *)&SWITCHES[i]);
    snprintf(names[i], sizeof names[i], "switch %s", SWITCHES[i].file);
    tests[N + i].name = names[i];
  }
  return cmocka_run_group_tests_name("datasets", tests, NULL, NULL);
}
