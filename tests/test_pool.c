/* test_pool.c: the pool's one-pass frame (sw_pool_render) gives, bit for
 * bit, the intermediate and final images of compositing then warping in
 * separate passes, with any number of threads (more than there are blocks
 * too), for views whose warp reads the intermediate rows in any order,
 * and both give the frame composited and warped without a pool,
 * composited, shaded and MIP, odd image sizes; and its timings add up. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sw_frame.h"
#include "sw_mip.h"
#include "sw_pool.h"
#include "sw_test.h"
#include "sw_tf.h"
#include "sw_volume.h"

typedef struct scene {
  sw_volume *vol;
  sw_tf *tf;
  sw_classifier cls;
  sw_frame_scene sc;
  sw_encoding *enc[3];
} scene;

static void
scene_make(scene *s, size_t n, int shade, int mode, const char *tf_text)
{
  sw_diag d = { "" };
  memset(s, 0, sizeof *s);
  assert_int_equal(sw_volume_phantom(&s->vol, n, &d), 0);
  s->vol->spacing[0] = 1.3;
  s->vol->spacing[2] = 0.8;
  assert_int_equal(sw_tf_parse(&s->tf, tf_text, strlen(tf_text), "t.tf", &d), 0);
  assert_int_equal(sw_classifier_init(&s->cls, s->vol, s->tf, 0, &d), 0);
  s->sc = (sw_frame_scene){
    .dims = { s->vol->dims[0], s->vol->dims[1], s->vol->dims[2] },
    .spacing = { s->vol->spacing[0], s->vol->spacing[1], s->vol->spacing[2] },
    .cls = &s->cls, .depth = 1, .substeps = 1, .shade = shade, .supersample = 1.0,
    .stop_alpha = 0.95, .mode = mode,
  };
  for (int a = 0; a < 3; a++) {
    sw_encode_cache cache = { 0 };
    int err = mode != SW_MODE_COMPOSITE
                  ? sw_mip_encoding_build(&s->enc[a], s->vol, &s->cls, a, 1, 1, &cache, &d)
                  : sw_encoding_build(&s->enc[a], s->vol, &s->cls, a, 1, shade, &d);
    sw_encode_cache_free(&cache);
    assert_int_equal(err, 0);
  }
}

static void
scene_free(scene *s)
{
  for (int a = 0; a < 3; a++)
    sw_encoding_free(s->enc[a]);
  sw_classifier_destroy(&s->cls);
  sw_tf_free(s->tf);
  sw_volume_free(s->vol);
}

/* The frame without a pool: every scanline composited in one call, then
 * every final row warped, in one thread.  The pools' images must be these:
 * a block its threads' runs (sw__take) missed or did twice would show. */
static void
direct_frame(const sw_frame *fr, int ch, float *inter, sw_image *out, sw_composite_stats *st)
{
  const size_t w = (size_t)fr->f.width;
  sw_composite_scratch scr = {
    malloc(SW_COMPOSITE_BLOCK * w * sizeof(float)),
    malloc(SW_COMPOSITE_BLOCK * (w + 1) * sizeof(uint32_t)),
  };
  assert_non_null(scr.alpha);
  assert_non_null(scr.next);
  memset(st, 0, sizeof *st);
  if (fr->job.mode != SW_MODE_COMPOSITE)
    sw_mip_rows(&fr->job, 0, fr->f.height, inter, NULL, &scr, st);
  else
    sw_composite_rows(&fr->job, 0, fr->f.height, inter, NULL, &scr, st);
  sw_warp_rows(&fr->f, inter, ch, out, 0, out->height);
  free(scr.alpha);
  free(scr.next);
}

/* One view through a pool of `threads`, both ways: sw_pool_render, and
 * sw_pool_composite then sw_pool_warp; the two intermediate and final
 * images and counts must agree, and be those of direct_frame. */
static void
expect_same_frame(scene *s, const sw_view *v, int threads)
{
  sw_diag d = { "" };
  sw_frame fr;
  sw_frame_init(&fr);
  assert_int_equal(sw_frame_begin(&fr, &s->sc, v, &d), 0);
  assert_int_equal(sw_frame_prepare(&fr, &s->sc, s->enc[fr.f.axis], &d), 0);
  const int ch = s->cls.channels;
  const size_t n = (size_t)fr.f.width * (size_t)fr.f.height * (size_t)ch;
  sw_pool *one = NULL, *many = NULL;
  assert_int_equal(sw_pool_create(&one, 1, &d), 0);
  assert_int_equal(sw_pool_create(&many, threads, &d), 0);
  sw_image *a = NULL, *b = NULL;
  assert_int_equal(sw_image_create(&a, v->width, v->height, ch, &d), 0);
  assert_int_equal(sw_image_create(&b, v->width, v->height, ch, &d), 0);
  float *ref = malloc(n * sizeof *ref), *direct = malloc(n * sizeof *direct);
  assert_non_null(ref);
  assert_non_null(direct);
  sw_image *c = NULL;
  assert_int_equal(sw_image_create(&c, v->width, v->height, ch, &d), 0);
  sw_composite_stats sc;
  memset(direct, 0x3c, n * sizeof *direct);
  direct_frame(&fr, ch, direct, c, &sc);
  /* Twice, so that the second frame runs on threads already started and
   * on blocks the first one left behind. */
  for (int rep = 0; rep < 2; rep++) {
    sw_composite_stats sa, sb;
    memset(fr.inter, 0xa5, n * sizeof *fr.inter);
    assert_int_equal(sw_pool_composite(one, &fr.job, 0, fr.f.height, fr.inter, NULL, &sa, &d),
                     0);
    memcpy(ref, fr.inter, n * sizeof *ref);
    assert_memory_equal(direct, ref, n * sizeof *ref);
    assert_memory_equal(&sc, &sa, sizeof sa);
    sw_pool_warp(one, &fr.f, fr.inter, ch, a);
    sw_test_expect_image(c, a, 0.0);
    memset(fr.inter, 0x5a, n * sizeof *fr.inter);
    memset(b->px, 0x5a, (size_t)v->width * (size_t)v->height * (size_t)ch * sizeof(float));
    assert_int_equal(sw_pool_render(many, &fr.job, fr.inter, b, &sb, &d), 0);
    assert_memory_equal(ref, fr.inter, n * sizeof *ref);
    sw_test_expect_image(a, b, 0.0);
    assert_memory_equal(&sa, &sb, sizeof sa);
    const sw_pool_timing *tm = sw_pool_last_timing(many);
    assert_true(tm->threads >= 1 && tm->threads <= threads);
    assert_true(tm->wall_ms >= 0 && tm->composite_ms >= 0 && tm->composite_ms <= tm->wall_ms);
    assert_true(tm->late_ms >= 0 && tm->late_ms <= tm->wall_ms);
    assert_true(tm->wait_ms >= 0 && tm->idle_ms >= tm->wait_ms);
    assert_true(tm->idle_ms <= tm->threads * tm->wall_ms + 1e-9);
    double mx, sum;
    sw_pool_cpu(many, 0, &mx, &sum);
    assert_true(mx >= 0 && sum >= mx);
    sw_pool_cpu(many, 1, &mx, &sum);
    assert_true(mx >= 0 && sum >= mx);
  }
  free(ref);
  free(direct);
  sw_image_free(c);
  sw_image_free(a);
  sw_image_free(b);
  sw_pool_free(one);
  sw_pool_free(many);
  sw_frame_destroy(&fr);
}

static const char *const tf_gray = "0 0 0\n40 0 0\n100 0.3 0.6\n255 0.8 1\n";
static const char *const tf_colour = "0 0 0 0 0\n50 0.05 1 0.5 0.2\n150 0.4 0.2 0.9 0.4\n"
                                     "255 0.9 1 1 1\n";

/* Views on each principal axis and between, elevated (the warp's rows then
 * cross the intermediate rows at an angle), zoomed in and out, at sizes
 * from one pixel to more rows than blocks. */
static void
frames(scene *s)
{
  static const struct { double az, el, zoom; int w, h; } views[] = {
    { 0, 0, 1, 64, 64 },     { 90, 0, 1, 33, 47 },   { 30, 20, 1, 101, 57 },
    { 135, 70, 1.5, 48, 96 }, { 200, -45, 0.6, 17, 123 }, { 45, 45, 3, 80, 80 },
    { 300, 10, 1, 1, 1 },    { 10, 85, 1, 7, 300 },  { 250, -80, 0.8, 300, 5 },
  };
  static const int threads[] = { 1, 2, 3, 8 };
  for (size_t i = 0; i < sizeof views / sizeof views[0]; i++)
    for (size_t t = 0; t < sizeof threads / sizeof threads[0]; t++) {
      sw_view v = { views[i].az, views[i].el, views[i].w, views[i].h, views[i].zoom };
      expect_same_frame(s, &v, threads[t]);
    }
}

static void
test_render_gray(void **state)
{
  (void)state;
  scene s;
  scene_make(&s, 40, 0, SW_MODE_COMPOSITE, tf_gray);
  frames(&s);
  scene_free(&s);
}

static void
test_render_colour_shaded(void **state)
{
  (void)state;
  scene s;
  scene_make(&s, 36, 1, SW_MODE_COMPOSITE, tf_colour);
  frames(&s);
  scene_free(&s);
}

static void
test_render_mip(void **state)
{
  (void)state;
  scene s;
  scene_make(&s, 32, 0, SW_MODE_MIP, tf_gray);
  frames(&s);
  scene_free(&s);
}

/* sw_pool_wake before the threads exist, many times over, and long before
 * a pass, changes nothing; a pool freed right after a wake ends. */
static void
test_wake(void **state)
{
  (void)state;
  scene s;
  scene_make(&s, 24, 0, SW_MODE_COMPOSITE, tf_gray);
  sw_diag d = { "" };
  sw_pool *p = NULL;
  assert_int_equal(sw_pool_create(&p, 2, &d), 0);
  sw_pool_wake(p);   /* no threads yet */
  sw_frame fr;
  sw_frame_init(&fr);
  sw_view v = { 30, 20, 40, 40, 1 };
  assert_int_equal(sw_frame_begin(&fr, &s.sc, &v, &d), 0);
  assert_int_equal(sw_frame_prepare(&fr, &s.sc, s.enc[fr.f.axis], &d), 0);
  sw_image *img = NULL;
  assert_int_equal(sw_image_create(&img, 40, 40, 1, &d), 0);
  sw_composite_stats st;
  for (int i = 0; i < 20; i++) {
    for (int k = 0; k < i % 3; k++)
      sw_pool_wake(p);
    if (i % 5 == 4) {
      struct timespec ts = { 0, 2000000 };   /* past the threads' spin */
      nanosleep(&ts, NULL);
    }
    assert_int_equal(sw_pool_render(p, &fr.job, fr.inter, img, &st, &d), 0);
    assert_int_equal(sw_pool_last_timing(p)->threads, 2);
  }
  sw_pool_wake(p);
  sw_pool_free(p);
  sw_image_free(img);
  sw_frame_destroy(&fr);
  scene_free(&s);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_render_gray),
    cmocka_unit_test(test_render_colour_shaded),
    cmocka_unit_test(test_render_mip),
    cmocka_unit_test(test_wake),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
