/* test_clip.c: clip planes and the crop box in millimetres (issue 14.3).
 *
 * A crop in millimetres is the voxel crop it converts to, bit for bit; a
 * plane that keeps everything leaves both renderers' images bit for bit as
 * they were, one that keeps nothing gives black; a plane through the middle
 * of the phantom leaves the rays that do not cross it as they were (shear-
 * warp bit for bit) and blacks out the rest, and the two renderers agree on
 * it; planes follow a crop; bad --clip and --crop input gives clear errors;
 * and the SCENE message carries the planes and refuses bad ones. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "args.h"
#include "sw_clip.h"
#include "sw_frame.h"
#include "sw_mip.h"
#include "sw_proto.h"
#include "sw_raycast.h"
#include "sw_renderer.h"
#include "sw_test.h"

/* ---- helpers --------------------------------------------------------------- */

/* The phantom at n^3 with unequal spacing, so millimetres are not voxels. */
static sw_volume *
phantom(size_t n)
{
  sw_volume *v = NULL;
  sw_diag d = { "" };
  assert_int_equal(sw_volume_phantom(&v, n, &d), 0);
  v->spacing[0] = 1.5;
  v->spacing[1] = 0.7;
  v->spacing[2] = 1.2;
  return v;
}

static sw_tf *
tf_ramp(void)
{
  sw_tf *tf = NULL;
  sw_diag d = { "" };
  const char *t = "0 0 0\n40 0 0\n100 0.3 0.6\n255 0.8 1\n";
  assert_int_equal(sw_tf_parse(&tf, t, strlen(t), "t.tf", &d), 0);
  return tf;
}

typedef struct {
  int reference, shade, substeps;
  double supersample, ref_step;
  int mode;   /* sw_mip.h's sw_mode: 0 composites */
} how;

static sw_image *
render(const sw_volume *v, const sw_tf *tf, double az, double el, int size, how h)
{
  sw_view view = { az, el, size, size, 1.0 };
  sw_image *img = NULL;
  sw_diag d = { "" };
  if (h.reference) {
    sw_raycast_opts ro = { h.ref_step > 0 ? h.ref_step : 0.2, 0.0, h.shade, 2, h.mode };
    if (sw_raycast_render(&img, v, tf, &view, &ro, &d) != 0)
      fail_msg("reference: %s", d.msg);
    return img;
  }
  sw_renderer *r = NULL;
  sw_render_opts o = { .stop_alpha = 1.0, .shade = h.shade, .substeps = h.substeps,
                       .supersample = h.supersample, .threads = 2, .mode = h.mode };
  if (sw_renderer_create(&r, v, tf, &o, &d) != 0 || sw_renderer_render(r, &view, &img, &d) != 0)
    fail_msg("shear-warp: %s", d.msg);
  sw_renderer_free(r);
  return img;
}

static size_t
npx(const sw_image *a)
{
  return (size_t)a->width * (size_t)a->height * (size_t)a->channels;
}

static void
assert_same_image(const sw_image *a, const sw_image *b)
{
  assert_int_equal(a->width, b->width);
  assert_int_equal(a->height, b->height);
  assert_int_equal(a->channels, b->channels);
  assert_memory_equal(a->px, b->px, npx(a) * sizeof(float));
}

static double
psnr(const sw_image *a, const sw_image *b)
{
  sw_image_error e;
  sw_diag d = { "" };
  assert_int_equal(sw_image_compare(a, b, &e, &d), 0);
  return e.psnr;
}

static void
add_plane(sw_volume *v, double px, double py, double pz, double nx, double ny, double nz)
{
  const double p[3] = { px, py, pz }, n[3] = { nx, ny, nz };
  sw_diag d = { "" };
  if (sw_clip_add_mm(v, p, n, &d) != 0)
    fail_msg("plane: %s", d.msg);
}

static sw_volume *
copy_volume(const sw_volume *v)
{
  sw_volume *c = NULL;
  sw_diag d = { "" };
  const size_t lo[3] = { 0, 0, 0 }, hi[3] = { v->dims[0] - 1, v->dims[1] - 1, v->dims[2] - 1 };
  assert_int_equal(sw_volume_crop(&c, v, lo, hi, &d), 0);
  c->cropped = 0;   /* the whole box: a plain copy */
  return c;
}

/* Runs argv through the render option parser and loads its volume;
 * returns the parse's or the load's status and leaves stderr's text (the
 * parser's message) or the load's message in msg. */
static int
args_load(int argc, const char **argv, sw_volume **out, char *msg, size_t len)
{
  sw_args a;
  sw_args_init(&a, "render");
  const char *path = sw_test_tmp_path(".err");
  fflush(stderr);
  int saved = dup(2), fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0600);
  assert_true(saved >= 0 && fd >= 0);
  dup2(fd, 2);
  close(fd);
  int rc = sw_args_parse(&a, NULL, NULL, NULL, argc, (char **)argv);
  fflush(stderr);
  dup2(saved, 2);
  close(saved);
  FILE *f = fopen(path, "r");
  size_t got = f != NULL ? fread(msg, 1, len - 1, f) : 0;
  msg[got] = '\0';
  if (f != NULL)
    fclose(f);
  remove(path);
  *out = NULL;
  if (rc != 0)
    return rc;
  sw_diag d = { "" };
  rc = sw_args_load_volume(&a, out, &d);
  if (rc != 0)
    snprintf(msg, len, "%s", d.msg);
  return rc;
}

static void
expect_args_error(const char *opt, const char *val, const char *needle)
{
  const char *argv[] = { "render", "--volume", "phantom:16", (char *)opt, (char *)val };
  sw_volume *v = NULL;
  char msg[512];
  int rc = args_load(5, argv, &v, msg, sizeof msg);
  if (rc == 0)
    fail_msg("%s %s was accepted", opt, val);
  assert_null(v);
  if (strstr(msg, needle) == NULL)
    fail_msg("%s %s: message '%s' lacks '%s'", opt, val, msg, needle);
}

/* ---- the crop box in millimetres -------------------------------------------- */

static void
test_crop_mm(void **state)
{
  (void)state;
  sw_volume *v = phantom(24);
  sw_diag d = { "" };
  size_t lo[3], hi[3];
  /* 3.1 mm at 1.5 is past sample 2: sample 3 (4.5 mm) is the first inside;
   * 2.1 mm at 0.7 is sample 3 exactly (rounding); 16.1 mm at 1.5 keeps 10. */
  const double mlo[3] = { 3.1, 2.1, 0.0 }, mhi[3] = { 16.1, 14.0, 27.6 };
  assert_int_equal(sw_crop_mm_box(v, mlo, mhi, lo, hi, &d), 0);
  assert_true(lo[0] == 3 && hi[0] == 10 && lo[1] == 3 && hi[1] == 20 && lo[2] == 0 && hi[2] == 23);
  /* Outside, empty, inverted, not finite. */
  const double big[3] = { 16.1, 14, 27.61 }, gap[3] = { 3.1, 2.1, 0.2 }, gap_hi[3] = { 4.4, 14, 1.1 };
  assert_int_equal(sw_crop_mm_box(v, mlo, big, lo, hi, &d), SW_ERANGE);
  assert_non_null(strstr(d.msg, "outside the volume's 0mm:27.6mm"));
  assert_int_equal(sw_crop_mm_box(v, gap, gap_hi, lo, hi, &d), SW_ERANGE);
  assert_non_null(strstr(d.msg, "x range 3.1mm:4.4mm holds no sample"));
  const double neg[3] = { -0.5, 0, 0 };
  assert_int_equal(sw_crop_mm_box(v, neg, mhi, lo, hi, &d), SW_ERANGE);
  const double nan3[3] = { NAN, 0, 0 };
  assert_int_equal(sw_crop_mm_box(v, nan3, mhi, lo, hi, &d), SW_EINVAL);
  assert_int_equal(sw_crop_mm_box(v, mhi, mlo, lo, hi, &d), SW_EINVAL);
  sw_volume_free(v);

  /* Through the command line: the mm crop is the voxel crop it converts to,
   * voxels and images bit for bit (phantom:32 has 1 mm spacing, so mm are
   * voxels here only after the rounding rule: 4.2mm keeps sample 5 on). */
  const char *mm[] = { "render", "--volume", "phantom:32", "--crop", "4.2mm:20mm,0mm:31mm,7mm:25.9mm" };
  const char *vx[] = { "render", "--volume", "phantom:32", "--crop", "5:20,0:31,7:25" };
  sw_volume *a = NULL, *b = NULL;
  char msg[512];
  assert_int_equal(args_load(5, mm, &a, msg, sizeof msg), 0);
  assert_int_equal(args_load(5, vx, &b, msg, sizeof msg), 0);
  for (int ax = 0; ax < 3; ax++)
    assert_int_equal(a->dims[ax], b->dims[ax]);
  assert_memory_equal(a->data, b->data, a->nvoxels);
  assert_memory_equal(a->crop_centre, b->crop_centre, sizeof a->crop_centre);
  sw_tf *tf = tf_ramp();
  for (int ref = 0; ref < 2; ref++) {
    how h = { .reference = ref, .shade = 1 };
    sw_image *ia = render(a, tf, 40, 25, 40, h), *ib = render(b, tf, 40, 25, 40, h);
    assert_same_image(ia, ib);
    sw_image_free(ia);
    sw_image_free(ib);
  }
  sw_tf_free(tf);
  sw_volume_free(a);
  sw_volume_free(b);
}

/* ---- planes that keep everything or nothing --------------------------------- */

static void
test_keep_all_or_nothing(void **state)
{
  (void)state;
  sw_volume *v = phantom(24);
  sw_volume *all = copy_volume(v), *none = copy_volume(v);
  /* The box spans 0..34.5 x 0..16.1 x 0..27.6 mm: a tilted plane past the
   * corner (0, 0, 0) facing in keeps it all; the same facing out nothing. */
  add_plane(all, -1, -1, -1, 1, 0.5, 0.25);
  add_plane(all, 0, 0, 40, 0, 0, -1);
  add_plane(none, -1, -1, -1, -1, -0.5, -0.25);
  sw_tf *tf = tf_ramp();
  static const double views[][2] = { { 0, 0 }, { 35, 20 }, { 120, -60 } };
  for (int vi = 0; vi < 3; vi++)
    for (int c = 0; c < 4; c++) {
      how h = { .reference = c == 3, .shade = c & 1, .substeps = c == 2 ? 3 : 1,
                .supersample = c == 1 ? 1.5 : 1 };
      sw_image *a = render(v, tf, views[vi][0], views[vi][1], 36, h);
      sw_image *b = render(all, tf, views[vi][0], views[vi][1], 36, h);
      sw_image *e = render(none, tf, views[vi][0], views[vi][1], 36, h);
      assert_same_image(a, b);
      double sum = 0;
      for (size_t i = 0; i < npx(a); i++)
        sum += a->px[i];
      assert_true(sum > 10.0);   /* the unclipped view shows something */
      for (size_t i = 0; i < npx(e); i++)
        if (e->px[i] != 0.0f)
          fail_msg("view %d, case %d: pixel %zu is %g behind a plane that keeps nothing", vi, c,
                   i, (double)e->px[i]);
      sw_image_free(a);
      sw_image_free(b);
      sw_image_free(e);
    }
  /* Nothing kept: nothing encoded. */
  size_t lo[3], hi[3];
  assert_int_equal(sw_clip_cells(none, lo, hi), 0);
  assert_int_equal(sw_clip_cells(all, lo, hi), 1);
  assert_true(lo[0] == 0 && hi[0] == 23 && lo[1] == 0 && hi[1] == 23 && lo[2] == 0 && hi[2] == 23);
  sw_tf_free(tf);
  sw_volume_free(v);
  sw_volume_free(all);
  sw_volume_free(none);
}

/* ---- a plane through the middle --------------------------------------------- */

static void
test_half(void **state)
{
  (void)state;
  sw_volume *v = phantom(32);
  sw_volume *half = copy_volume(v);
  /* x >= 15.5 * 1.5 mm (the middle sample), seen along z: every ray lies
   * wholly on one side of the plane. */
  add_plane(half, 15.5 * 1.5, 0, 0, 1, 0, 0);
  size_t lo[3], hi[3];
  assert_int_equal(sw_clip_cells(half, lo, hi), 1);
  assert_true(lo[0] >= 13 && lo[0] <= 15 && hi[0] == 31 && lo[1] == 0 && hi[2] == 31);
  sw_tf *tf = tf_ramp();
  const int S = 64;
  for (int ref = 0; ref < 2; ref++) {
    how h = { .reference = ref, .shade = 1 };
    sw_image *a = render(v, tf, 0, 0, S, h), *b = render(half, tf, 0, 0, S, h);
    /* The plane's image column: world x = 0 at the image's centre. */
    int kept = 0;
    for (int y = 0; y < S; y++)
      for (int x = 0; x < S; x++) {
        size_t i = (size_t)y * S + (size_t)x;
        if (x >= S / 2 + 2) {
          if (ref ? fabsf(a->px[i] - b->px[i]) > 1e-6f : a->px[i] != b->px[i])
            fail_msg("%s: kept pixel (%d, %d) is %g, unclipped %g", ref ? "reference" : "shear-warp",
                     x, y, (double)b->px[i], (double)a->px[i]);
          kept += a->px[i] > 0.01f;
        } else if (x <= S / 2 - 2 && b->px[i] != 0.0f) {
          fail_msg("%s: clipped pixel (%d, %d) is %g", ref ? "reference" : "shear-warp", x, y,
                   (double)b->px[i]);
        }
      }
    assert_true(kept > 100);
    sw_image_free(a);
    sw_image_free(b);
  }

  /* An oblique plane through the centre, seen obliquely: the two renderers
   * agree as well clipped as unclipped, and closer as shear-warp samples
   * finer. */
  sw_volume *cut = copy_volume(v);
  add_plane(cut, 23.25, 10.85, 18.6, 0.6, -0.3, 0.75);
  how ref = { .reference = 1, .ref_step = 0.1 };
  sw_image *r0 = render(v, tf, 30, 20, S, ref), *r1 = render(cut, tf, 30, 20, S, ref);
  how coarse = { 0 }, fine = { .substeps = 4, .supersample = 2 };
  sw_image *s0 = render(v, tf, 30, 20, S, coarse), *s1 = render(cut, tf, 30, 20, S, coarse);
  sw_image *s2 = render(cut, tf, 30, 20, S, fine);
  double p_plain = psnr(s0, r0), p_clip = psnr(s1, r1), p_fine = psnr(s2, r1);
  print_message("  shear-warp vs reference: unclipped %.2f dB, clipped %.2f dB, "
                "clipped finer %.2f dB; the cut removes %.2f dB of image\n",
                p_plain, p_clip, p_fine, psnr(r0, r1));
  assert_true(p_clip > 30.0);
  assert_true(p_clip > p_plain - 2.0);
  assert_true(p_fine > p_clip + 6.0);
  assert_true(psnr(r0, r1) < 25.0);   /* the cut is visible */
  sw_image_free(r0);
  sw_image_free(r1);
  sw_image_free(s0);
  sw_image_free(s1);
  sw_image_free(s2);
  sw_volume_free(cut);
  sw_tf_free(tf);
  sw_volume_free(v);
  sw_volume_free(half);
}

/* MIP and MinIP keep the same samples as the compositing loop: a plane that
 * keeps everything changes no pixel, one that keeps nothing leaves black,
 * a plane through the middle can only lower a MIP of a rising transfer
 * function (fewer values under each maximum) in both renderers, and the two
 * renderers agree on the clipped projection as on the whole one. */
static void
test_mip_clipped(void **state)
{
  (void)state;
  sw_volume *v = phantom(32);
  sw_volume *all = copy_volume(v), *none = copy_volume(v), *cut = copy_volume(v);
  add_plane(all, -1, -1, -1, 1, 0.5, 0.25);
  add_plane(none, -1, -1, -1, -1, -0.5, -0.25);
  add_plane(cut, 23.25, 10.85, 18.6, 0.6, -0.3, 0.75);
  sw_tf *tf = tf_ramp();   /* alpha and colour rise with the value */
  const int S = 48;
  for (int mode = SW_MODE_MIP; mode <= SW_MODE_MINIP; mode++) {
    double p[2] = { 0, 0 };
    for (int ref = 0; ref < 2; ref++) {
      how h = { .reference = ref, .mode = mode, .ref_step = 0.1 };
      sw_image *a = render(v, tf, 30, 20, S, h), *b = render(all, tf, 30, 20, S, h);
      sw_image *e = render(none, tf, 30, 20, S, h), *c = render(cut, tf, 30, 20, S, h);
      assert_same_image(a, b);
      double sum = 0;
      for (size_t i = 0; i < npx(a); i++) {
        sum += a->px[i];
        if (e->px[i] != 0.0f)
          fail_msg("mode %d %s: pixel %zu is %g behind a plane that keeps nothing", mode,
                   ref ? "reference" : "shear-warp", i, (double)e->px[i]);
        /* MIP: a subset's maximum is no larger; MinIP: its minimum no smaller,
         * except where the cut leaves a ray nothing (then 0). */
        if (mode == SW_MODE_MIP && c->px[i] > a->px[i] + 1e-6f)
          fail_msg("MIP %s: clipped pixel %zu is %g above the whole one's %g",
                   ref ? "reference" : "shear-warp", i, (double)c->px[i], (double)a->px[i]);
        if (mode == SW_MODE_MINIP && c->px[i] != 0.0f && c->px[i] + 1e-6f < a->px[i])
          fail_msg("MinIP %s: clipped pixel %zu is %g below the whole one's %g",
                   ref ? "reference" : "shear-warp", i, (double)c->px[i], (double)a->px[i]);
      }
      if (mode == SW_MODE_MIP)
        assert_true(sum > 10.0);
      sw_image_free(a);
      sw_image_free(b);
      sw_image_free(e);
      p[ref] = 0;
      if (ref == 0) {
        sw_image *r = render(cut, tf, 30, 20, S, (how){ .reference = 1, .mode = mode,
                                                        .ref_step = 0.1 });
        p[0] = psnr(c, r);
        sw_image_free(r);
      }
      sw_image_free(c);
    }
    print_message("  %s clipped: shear-warp vs reference %.2f dB\n",
                  mode == SW_MODE_MIP ? "MIP" : "MinIP", p[0]);
    assert_true(p[0] > 28.0);
  }
  sw_tf_free(tf);
  sw_volume_free(v);
  sw_volume_free(all);
  sw_volume_free(none);
  sw_volume_free(cut);
}

/* Every compositing kernel clips alike: the clamp is in the walk they
 * share, so their images are the portable one's bit for bit. */
static void
test_kernels(void **state)
{
  (void)state;
  sw_volume *v = phantom(24);
  add_plane(v, 17, 8, 14, 0.6, -0.3, 0.75);
  add_plane(v, 5, 5, 5, 0.1, 1, 0);
  sw_tf *tf = tf_ramp();
  sw_composite_isa was = sw_composite_isa_get();
  assert_int_equal(sw_composite_isa_set(SW_COMPOSITE_PORTABLE), 0);
  for (int c = 0; c < 2; c++) {
    how h = { .shade = c, .substeps = c ? 2 : 1 };
    assert_int_equal(sw_composite_isa_set(SW_COMPOSITE_PORTABLE), 0);
    sw_image *a = render(v, tf, 35, 25, 48, h);
    for (int isa = SW_COMPOSITE_AVX2; isa < SW_COMPOSITE_ISA_LAST; isa++) {
      if (!sw_composite_isa_available((sw_composite_isa)isa))
        continue;
      assert_int_equal(sw_composite_isa_set((sw_composite_isa)isa), 0);
      sw_image *b = render(v, tf, 35, 25, 48, h);
      assert_same_image(a, b);
      sw_image_free(b);
    }
    sw_image_free(a);
  }
  assert_int_equal(sw_composite_isa_set(was), 0);
  sw_tf_free(tf);
  sw_volume_free(v);
}

/* The same frame composited from an encoding of every cell (the volume
 * without its planes) with the clipped job: what the renderer's skipped
 * cells would have given. */
static sw_image *
render_unskipped(const sw_volume *v, const sw_tf *tf, const sw_view *view, how h)
{
  sw_diag d = { "" };
  sw_renderer *r = NULL;
  sw_render_opts o = { .stop_alpha = 1.0, .shade = h.shade, .substeps = h.substeps };
  assert_int_equal(sw_renderer_create(&r, v, tf, &o, &d), 0);
  const int depth = sw_renderer_depth(r);
  sw_frame_scene sc = {
    .dims = { v->dims[0], v->dims[1], v->dims[2] },
    .spacing = { v->spacing[0], v->spacing[1], v->spacing[2] },
    .cls = sw_renderer_classifier(r), .depth = depth, .substeps = h.substeps ? h.substeps : 1,
    .shade = h.shade, .supersample = 1.0, .stop_alpha = 1.0, .nclip = v->nclip,
  };
  memcpy(sc.clip, v->clip, sizeof sc.clip);
  sw_volume *plain = copy_volume(v);
  plain->nclip = 0;
  sw_frame fr;
  sw_frame_init(&fr);
  sw_encoding *enc = NULL;
  assert_int_equal(sw_frame_begin(&fr, &sc, view, &d), 0);
  assert_int_equal(sw_encoding_build(&enc, plain, sc.cls, fr.f.axis, depth, h.shade, &d), 0);
  assert_int_equal(sw_frame_prepare(&fr, &sc, enc, &d), 0);
  const size_t W = (size_t)fr.f.width;
  sw_composite_scratch scr = { malloc(SW_COMPOSITE_BLOCK * W * sizeof(float)),
                               malloc(SW_COMPOSITE_BLOCK * (W + 1) * sizeof(uint32_t)) };
  assert_true(scr.alpha != NULL && scr.next != NULL);
  sw_composite_stats st = { 0 };
  sw_composite_rows(&fr.job, 0, fr.f.height, fr.inter, NULL, &scr, &st);
  sw_image *img = NULL;
  assert_int_equal(sw_image_create(&img, view->width, view->height, sc.cls->channels, &d), 0);
  sw_warp_rows(&fr.f, fr.inter, sc.cls->channels, img, 0, view->height);
  free(scr.alpha);
  free(scr.next);
  sw_encoding_free(enc);
  sw_frame_destroy(&fr);
  sw_volume_free(plain);
  sw_renderer_free(r);
  return img;
}

/* Skipping the cells no kept sample reaches changes no pixel; and it skips
 * some. */
static void
test_skipped_cells(void **state)
{
  (void)state;
  sw_volume *v = phantom(24);
  add_plane(v, 20, 8, 14, 0.9, -0.3, 0.3);
  add_plane(v, 5, 12, 5, 0.1, -1, 0.2);
  sw_tf *tf = tf_ramp();
  static const double views[][2] = { { 0, 0 }, { 35, 25 }, { 100, -50 }, { 10, 80 } };
  for (int vi = 0; vi < 4; vi++)
    for (int c = 0; c < 2; c++) {
      how h = { .shade = c, .substeps = c ? 2 : 1 };
      sw_view view = { views[vi][0], views[vi][1], 40, 40, 1.0 };
      sw_image *a = render(v, tf, views[vi][0], views[vi][1], 40, h);
      sw_image *b = render_unskipped(v, tf, &view, h);
      assert_same_image(a, b);
      sw_image_free(a);
      sw_image_free(b);
    }
  sw_diag d = { "" };
  sw_renderer *r = NULL;
  sw_render_opts o = { .threads = 1 };
  sw_volume *plain = copy_volume(v);
  plain->nclip = 0;
  assert_int_equal(sw_renderer_create(&r, v, tf, &o, &d), 0);
  const sw_encoding *e = NULL;
  sw_encoding *full = NULL;
  assert_int_equal(sw_renderer_encoding(r, 0, &e, &d), 0);
  assert_int_equal(sw_encoding_build(&full, plain, sw_renderer_classifier(r), 0, 1, 0, &d), 0);
  print_message("  axis x: %zu of %zu cells encoded\n", e->active_cells, full->active_cells);
  assert_true(e->active_cells < full->active_cells * 3 / 4);
  sw_encoding_free(full);
  sw_renderer_free(r);
  sw_volume_free(plain);
  sw_tf_free(tf);
  sw_volume_free(v);
}

/* Planes follow a crop into its frame: a crop that holds all that a plane
 * keeps shows the same reference image. */
static void
test_clip_then_crop(void **state)
{
  (void)state;
  sw_volume *v = phantom(24);
  add_plane(v, 12 * 1.5, 0, 0, 1, 0.2, 0);
  /* It keeps x >= 18 - 0.2 y mm, so x from 14.8 mm (voxel 9.9) on. */
  const size_t lo[3] = { 8, 0, 0 }, hi[3] = { 23, 23, 23 };
  sw_volume *c = NULL;
  sw_diag d = { "" };
  assert_int_equal(sw_volume_crop(&c, v, lo, hi, &d), 0);
  assert_int_equal(c->nclip, 1);
  sw_tf *tf = tf_ramp();
  how ref = { .reference = 1 };
  sw_image *a = render(v, tf, 20, 30, 40, ref), *b = render(c, tf, 20, 30, 40, ref);
  sw_test_expect_image(a, b, 1e-5);
  sw_image_free(a);
  sw_image_free(b);
  sw_tf_free(tf);
  sw_volume_free(c);
  sw_volume_free(v);
}

/* ---- bad input -------------------------------------------------------------- */

static void
test_bad_input(void **state)
{
  (void)state;
  expect_args_error("--clip", "1,2,3,0,0,0", "--clip: the normal must not be zero");
  expect_args_error("--clip", "1,2,3,0,0", "--clip: expected PX,PY,PZ,NX,NY,NZ");
  expect_args_error("--clip", "1,2,3,0,0,1,4", "--clip: expected PX,PY,PZ,NX,NY,NZ");
  expect_args_error("--clip", "1,inf,3,0,0,1", "--clip: expected PX,PY,PZ,NX,NY,NZ");
  expect_args_error("--clip", "1,2,x,0,0,1", "--clip: expected PX,PY,PZ,NX,NY,NZ");
  expect_args_error("--crop", "1mm:2,0:3,0:3", "--crop: give every bound in voxels or every bound in mm");
  expect_args_error("--crop", "1.5:3,0:3,0:3", "--crop: expected x0:x1,y0:y1,z0:z1");
  expect_args_error("--crop", "3mm:1mm,0mm:3mm,0mm:3mm", "--crop: x range 3mm:1mm is empty");
  expect_args_error("--crop", "0mm:15mm,0mm:3mm,0mm:16mm", "--crop: z range 0mm:16mm is outside the volume's 0mm:15mm");
  expect_args_error("--crop", "0mm:15mm,2.2mm:2.8mm,0mm:1mm", "--crop: y range 2.2mm:2.8mm holds no sample");
  expect_args_error("--crop", "0:15,0:3,0:16", "crop: z range 0:16 is outside 0:15");

  /* Seven planes are one too many. */
  const char *argv[17] = { "render", "--volume", "phantom:16" };
  for (int i = 0; i < 7; i++) {
    argv[3 + 2 * i] = "--clip";
    argv[4 + 2 * i] = "8,8,8,1,0,0";
  }
  sw_volume *v = NULL;
  char msg[512];
  assert_int_equal(args_load(15, argv, &v, msg, sizeof msg), 0);
  assert_int_equal(v->nclip, 6);
  sw_volume_free(v);
  assert_true(args_load(17, argv, &v, msg, sizeof msg) != 0);
  assert_non_null(strstr(msg, "--clip: at most 6 planes"));

  v = phantom(8);
  const double p[3] = { 0, 0, 0 }, zero[3] = { 0, 0, 0 }, bad[3] = { NAN, 0, 1 };
  sw_diag d = { "" };
  assert_int_equal(sw_clip_add_mm(v, p, zero, &d), SW_EINVAL);
  assert_int_equal(sw_clip_add_mm(v, p, bad, &d), SW_EINVAL);
  assert_int_equal(sw_clip_add_mm(v, bad, p, &d), SW_EINVAL);
  assert_int_equal(v->nclip, 0);
  sw_volume_free(v);
}

/* ---- the SCENE message ------------------------------------------------------ */

static sw_msg_scene
small_scene(double *alpha, float *color)
{
  sw_msg_scene m;
  memset(&m, 0, sizeof m);
  m.dims[0] = m.dims[1] = m.dims[2] = 8;
  m.spacing[0] = m.spacing[1] = m.spacing[2] = 1.0;
  m.type = SW_TYPE_UINT8;
  m.channels = 1;
  m.bins = 2;
  m.qmax = 1;
  m.tscale = 1.0f;
  m.qscale = 1.0;
  m.alpha = alpha;
  m.color = color;
  m.depth = 1;
  m.substeps = 1;
  m.stop_alpha = 1.0;
  m.supersample = 1.0;
  return m;
}

static int
scene_roundtrip(const sw_msg_scene *m, sw_msg_scene *out, sw_diag *d)
{
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  int err = sw_proto_encode_scene(&b, 0, m, d);
  if (err == 0)
    err = sw_proto_decode_scene(out, b.p + SW_PROTO_HEADER_SIZE, b.n - SW_PROTO_HEADER_SIZE, d);
  sw_msgbuf_free(&b);
  return err;
}

static void
test_scene_message(void **state)
{
  (void)state;
  double alpha[2] = { 0, 1 };
  float color[2] = { 0, 1 };
  sw_diag d = { "" };
  /* Every combination of rotation, crop and 0..6 planes comes back. */
  for (int rot = 0; rot < 2; rot++)
    for (int crop = 0; crop < 2; crop++)
      for (int n = 0; n <= SW_CLIP_MAX; n++) {
        sw_msg_scene m = small_scene(alpha, color), out;
        m.rotated = rot;
        for (int i = 0; i < 9; i++)
          m.rot[i / 3][i % 3] = i % 4 == 0;
        m.cropped = crop;
        m.crop_centre[0] = 1.25;
        m.crop_diag = 30;
        m.nclip = n;
        for (int i = 0; i < n; i++)
          for (int c = 0; c < 4; c++)
            m.clip[i][c] = 0.5 + i - c * 0.125;
        if (scene_roundtrip(&m, &out, &d) != 0)
          fail_msg("rot %d crop %d, %d planes: %s", rot, crop, n, d.msg);
        assert_int_equal(out.rotated, rot);
        assert_int_equal(out.cropped, crop);
        assert_int_equal(out.nclip, n);
        assert_memory_equal(out.clip, m.clip, sizeof m.clip);
        if (crop)
          assert_true(out.crop_centre[0] == 1.25 && out.crop_diag == 30);
        sw_proto_scene_free(&out);
      }
  /* Bad planes are refused at both ends. */
  sw_msg_scene m = small_scene(alpha, color), out;
  m.nclip = 7;
  assert_int_equal(scene_roundtrip(&m, &out, &d), SW_ERANGE);
  m.nclip = 1;
  m.clip[0][3] = NAN;
  assert_int_equal(scene_roundtrip(&m, &out, &d), SW_ERANGE);
  m.clip[0][3] = 0;
  assert_int_equal(scene_roundtrip(&m, &out, &d), SW_ERANGE);   /* a zero normal */
  assert_non_null(strstr(d.msg, "clip plane 0"));
  /* On the wire: a count of 0 or 7 at the end, and a plane made not finite. */
  m.clip[0][0] = 1;
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  assert_int_equal(sw_proto_encode_scene(&b, 0, &m, &d), 0);
  uint8_t *body = b.p + SW_PROTO_HEADER_SIZE;
  size_t n = b.n - SW_PROTO_HEADER_SIZE;
  const uint8_t counts[] = { 0, 7, 2 };
  for (int i = 0; i < 3; i++) {
    body[n - 4] = counts[i];
    assert_true(sw_proto_decode_scene(&out, body, n, &d) != 0);
  }
  body[n - 4] = 1;
  uint64_t inf = 0x7ff0000000000000ull;
  for (int k = 0; k < 8; k++)
    body[n - 4 - 32 + k] = (uint8_t)(inf >> (8 * k));
  assert_int_equal(sw_proto_decode_scene(&out, body, n, &d), SW_ERANGE);
  sw_msgbuf_free(&b);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_crop_mm),
    cmocka_unit_test(test_keep_all_or_nothing),
    cmocka_unit_test(test_half),
    cmocka_unit_test(test_mip_clipped),
    cmocka_unit_test(test_kernels),
    cmocka_unit_test(test_skipped_cells),
    cmocka_unit_test(test_clip_then_crop),
    cmocka_unit_test(test_bad_input),
    cmocka_unit_test(test_scene_message),
  };
  return cmocka_run_group_tests_name("clip planes and mm crops", tests, NULL, NULL);
}
