/* test_simd.c: every compositing kernel this CPU can run (portable, AVX2,
 * AVX-512) gives the portable kernel's image bit for bit, and the same
 * counts, over the variants the loop has: gray and colour, shaded or not,
 * one intermediate pixel per voxel or more (anisotropic spacing,
 * supersampling), slabs (substeps), early termination on and off. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sw_composite.h"
#include "sw_renderer.h"
#include "sw_test.h"

/* Renders view with the kernel isa; the image and the frame's counts. */
static sw_image *
render_isa(sw_renderer *r, sw_composite_isa isa, const sw_view *v, sw_composite_stats *st)
{
  assert_int_equal(sw_composite_isa_set(isa), 0);
  sw_image *img = NULL;
  sw_diag d = { "" };
  if (sw_renderer_render(r, v, &img, &d) != 0)
    fail_msg("render: %s", d.msg);
  *st = sw_renderer_stats(r)->comp;
  return img;
}

/* Every available kernel against the portable one on these views, with one
 * renderer (the kernel is the only thing that changes); returns the number
 * of comparisons made. */
static int
check_kernels(const sw_volume *vol, const sw_tf *tf, const sw_render_opts *o, const char *what)
{
  static const double views[][2] = { { 0, 0 }, { 30, 20 }, { 44.999, 0 }, { 45.001, 0 },
                                     { 100, -35 }, { 200, 60 }, { 300, 10 } };
  sw_renderer *r = NULL;
  sw_diag d = { "" };
  if (sw_renderer_create(&r, vol, tf, o, &d) != 0)
    fail_msg("renderer: %s", d.msg);
  int n = 0;
  for (size_t i = 0; i < sizeof views / sizeof views[0]; i++) {
    /* 75 wide: scanlines whose bitmaps end mid-word, lanes across words. */
    sw_view v = { views[i][0], views[i][1], 75, 61, 1.0 };
    sw_composite_stats ps;
    sw_image *ref = render_isa(r, SW_COMPOSITE_PORTABLE, &v, &ps);
    assert_true(ps.samples > 0);
    for (int isa = 1; isa < SW_COMPOSITE_ISA_LAST; isa++) {
      if (!sw_composite_isa_available(isa))
        continue;
      sw_composite_stats vs;
      sw_image *img = render_isa(r, isa, &v, &vs);
      size_t npx = (size_t)ref->width * (size_t)ref->height * (size_t)ref->channels;
      if (memcmp(img->px, ref->px, npx * sizeof *img->px) != 0) {
        size_t k = 0;
        while (k < npx && memcmp(&img->px[k], &ref->px[k], sizeof *img->px) == 0)
          k++;
        fail_msg("%s, view %g/%g: %s differs from portable at value %zu (%.9g, not %.9g)", what,
                 v.azimuth, v.elevation, sw_composite_isa_name(isa), k, (double)img->px[k],
                 (double)ref->px[k]);
      }
      if (vs.samples != ps.samples || vs.composited != ps.composited ||
          vs.opaque_rays != ps.opaque_rays || vs.run_pixels != ps.run_pixels)
        fail_msg("%s, view %g/%g: %s counts differ from portable", what, v.azimuth, v.elevation,
                 sw_composite_isa_name(isa));
      sw_image_free(img);
      n++;
    }
    sw_image_free(ref);
  }
  sw_renderer_free(r);
  sw_composite_isa_set(SW_COMPOSITE_PORTABLE);
  return n;
}

static int
kernels(void)
{
  int n = 0;
  for (int isa = 1; isa < SW_COMPOSITE_ISA_LAST; isa++)
    n += sw_composite_isa_available(isa);
  return n;
}

/* SHEARWARP_SIMD is read when the first frame picks a kernel. */
static void
test_env_forces_portable(void **state)
{
  (void)state;
  setenv("SHEARWARP_SIMD", "portable", 1);
  assert_int_equal(sw_composite_isa_get(), SW_COMPOSITE_PORTABLE);
  unsetenv("SHEARWARP_SIMD");
  assert_true(sw_composite_isa_available(SW_COMPOSITE_PORTABLE));
  assert_int_equal(sw_composite_isa_set(SW_COMPOSITE_ISA_LAST), SW_EUNSUPPORTED);
  assert_string_equal(sw_composite_isa_name(SW_COMPOSITE_AVX2), "avx2");
  for (int isa = 0; isa < SW_COMPOSITE_ISA_LAST; isa++)
    printf("kernel %s: %s\n", sw_composite_isa_name(isa),
           sw_composite_isa_available(isa) ? "available" : "not on this CPU or build");
}

static void
test_phantom_variants(void **state)
{
  (void)state;
  if (kernels() == 0)
    skip();
  sw_volume *vol = NULL;
  sw_diag d = { "" };
  if (sw_volume_phantom(&vol, 48, &d) != 0)
    fail_msg("phantom: %s", d.msg);
  sw_tf *gray = sw_test_tf("0 0 0\n40 0 0\n60 0.3 0.6\n120 0.05 0.9\n255 0.9 1\n");
  sw_tf *rgb = sw_test_tf("0 0 0 0 0\n60 0 0.2 0.1 0\n120 0.2 1 0.6 0.4\n255 0.9 1 1 1\n");
  static const double spacings[][3] = { { 1, 1, 1 }, { 1, 1, 2 }, { 2.5, 1, 1 } };
  int n = 0;
  for (size_t s = 0; s < 3; s++) {
    memcpy(vol->spacing, spacings[s], sizeof vol->spacing);
    for (int shade = 0; shade <= 1; shade++) {
      sw_render_opts o = { .shade = shade, .threads = 1 };
      n += check_kernels(vol, gray, &o, "phantom gray");
      n += check_kernels(vol, rgb, &o, "phantom rgb");
      o.stop_alpha = 1.0;
      n += check_kernels(vol, gray, &o, "phantom gray, no termination");
      o.stop_alpha = 0.0;
      o.supersample = 1.5;
      n += check_kernels(vol, rgb, &o, "phantom rgb, supersample 1.5");
    }
  }
  sw_render_opts o = { .shade = 1, .threads = 1, .substeps = 2 };
  n += check_kernels(vol, rgb, &o, "phantom rgb, substeps 2");
  assert_true(n > 0);
  sw_tf_free(gray);
  sw_tf_free(rgb);
  sw_volume_free(vol);
}

/* Real CT, shaded, with the presets: the scenes the benchmarks time. */
static void
test_scans(void **state)
{
  (void)state;
  if (kernels() == 0)
    skip();
  static const struct {
    const char *file, *tf;
    int shade;
  } scans[] = { { "cthead.nhdr", "ct-skin", 1 }, { "cthead.nhdr", "ct-bone", 0 },
                { "engine.nhdr", "ct-bone", 1 } };
  for (size_t i = 0; i < sizeof scans / sizeof scans[0]; i++) {
    const char *path = sw_test_data_path(scans[i].file);
    sw_volume *vol = NULL;
    sw_tf *tf = NULL;
    sw_diag d = { "" };
    if (sw_volume_load(&vol, path, NULL, &d) != 0 ||
        sw_tf_from_spec(&tf, scans[i].tf, vol->vmin, vol->vmax, &d) != 0)
      fail_msg("%s", d.msg);
    sw_render_opts o = { .shade = scans[i].shade, .threads = 1 };
    assert_true(check_kernels(vol, tf, &o, scans[i].file) > 0);
    sw_tf_free(tf);
    sw_volume_free(vol);
  }
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_env_forces_portable),
    cmocka_unit_test(test_phantom_variants),
    cmocka_unit_test(test_scans),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
