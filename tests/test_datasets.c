/* test_datasets.c: shear-warp against the reference ray caster on every real
 * scan of the data folder ($SHEARWARP_DATA, default ../shared/data), at
 * several views, with the PSNR floors that the README quotes.  Without the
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

int
main(void)
{
  enum { N = sizeof DATASETS / sizeof DATASETS[0] };
  struct CMUnitTest tests[N];
  for (size_t i = 0; i < N; i++) {
    tests[i] = (struct CMUnitTest)cmocka_unit_test_prestate(test_dataset, (void *)&DATASETS[i]);
    tests[i].name = DATASETS[i].file;
  }
  return cmocka_run_group_tests_name("datasets", tests, NULL, NULL);
}
