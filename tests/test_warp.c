/* test_warp.c: the warp (warp.c: interior runs, SSE2 lanes, zero runs) gives
 * bit for bit what a straightforward copy of the scalar warp it replaced
 * gives, kept here as the reference: random affine factors, odd sizes, 1, 2
 * and 3 channels, extreme views (huge, infinite and NaN coordinates, which
 * the clamp handles), and sw_warp_rows_reading piece by piece against
 * sw_warp_rows. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sw_warp.h"

/* ---- The reference: the scalar warp as it was, one pixel at a time. ---- */

static inline float
ref__fetch(const float *inter, int w, int h, int ch, long x, long y, int c)
{
  if (x < 0 || y < 0 || x >= w || y >= h)
    return 0.0f;
  return inter[((size_t)y * (size_t)w + (size_t)x) * (size_t)ch + (size_t)c];
}

/* One final pixel at intermediate position (u, v); the bounds-checked path
 * serves the image's border, where the four neighbours may lie outside. */
/* Beyond a pixel outside the image every neighbour is empty, so clamping
 * there changes nothing; it keeps a huge or NaN coordinate (an extreme
 * view) from reaching the conversion to long, which it would overflow. */
static inline double
ref__clamp(double u, int W)
{
  if (!(u >= -2.0))
    return -2.0;
  return u > W + 1.0 ? W + 1.0 : u;
}

static inline long
ref__floor(double u)
{
  long iu = (long)u;   /* floor, for the range of image coordinates */
  return iu - (u < (double)iu);
}

static inline void
ref__warp_pixel(const float *inter, int W, int H, int channels, double u, double v,
               float *dst)
{
  u = ref__clamp(u, W);
  v = ref__clamp(v, H);
  long iu = ref__floor(u), iv = ref__floor(v);
  double fu = (double)iu, fv = (double)iv;
  float wu = (float)(u - fu), wv = (float)(v - fv);
  if (iu >= 0 && iv >= 0 && iu + 1 < W && iv + 1 < H) {
    const float *p0 = inter + ((size_t)iv * (size_t)W + (size_t)iu) * (size_t)channels;
    const float *p1 = p0 + (size_t)W * (size_t)channels;
    for (int c = 0; c < channels; c++) {
      float top = p0[c] + wu * (p0[channels + c] - p0[c]);
      float bot = p1[c] + wu * (p1[channels + c] - p1[c]);
      dst[c] = top + wv * (bot - top);
    }
    return;
  }
  for (int c = 0; c < channels; c++) {
    float p00 = ref__fetch(inter, W, H, channels, iu, iv, c);
    float p10 = ref__fetch(inter, W, H, channels, iu + 1, iv, c);
    float p01 = ref__fetch(inter, W, H, channels, iu, iv + 1, c);
    float p11 = ref__fetch(inter, W, H, channels, iu + 1, iv + 1, c);
    float top = p00 + wu * (p10 - p00);
    float bot = p01 + wu * (p11 - p01);
    dst[c] = top + wv * (bot - top);
  }
}

static void
ref_warp_rows(const sw_factor *f, const float *inter, int channels,
             sw_image *out, int y0, int y1)
{
  const int W = f->width, H = f->height;
  for (int py = y0; py < y1; py++) {
    float *dst = out->px + (size_t)py * (size_t)out->width * (size_t)channels;
    double y = py + 0.5;
    /* Affine: u and v advance by a constant per pixel along the row. */
    double u = f->warp[0][0] * 0.5 + f->warp[0][1] * y + f->warp[0][2];
    double v = f->warp[1][0] * 0.5 + f->warp[1][1] * y + f->warp[1][2];
    for (int px = 0; px < out->width; px++) {
      ref__warp_pixel(inter, W, H, channels, u + f->warp[0][0] * px,
                     v + f->warp[1][0] * px, dst + (size_t)px * (size_t)channels);
    }
  }
}

/* The intermediate row final pixel px of a row reads first (floor of its
 * v, clamped as ref__warp_pixel clamps it), from the row's v at px 0.  In px
 * it is monotonic: non-decreasing when warp[1][0] >= 0, else non-increasing. */
static inline long
ref__row_at(const sw_factor *f, double v, int px)
{
  return ref__floor(ref__clamp(v + f->warp[1][0] * px, f->height));
}

/* The first px in [0, n] at which the row's ref__row_at has passed `lim`
 * (is > lim going up, < lim going down): binary search on its monotony. */
static int
ref__first_past(const sw_factor *f, double v, int n, long lim, int up)
{
  int lo = 0, hi = n;
  while (lo < hi) {
    int mid = lo + (hi - lo) / 2;
    long r = ref__row_at(f, v, mid);
    if (up ? r > lim : r < lim)
      hi = mid;
    else
      lo = mid + 1;
  }
  return lo;
}

static void
ref_warp_rows_reading(const sw_factor *f, const float *inter, int channels, sw_image *out,
                     int y0, int y1, long lo, long hi)
{
  const int W = f->width, H = f->height, n = out->width;
  /* Rows run over [-2, H + 1] after clamping: bound the range so that
   * lo - 1 and hi + 1 below cannot overflow. */
  lo = lo < -3 ? -3 : lo;
  hi = hi > (long)H + 2 ? (long)H + 2 : hi;
  if (lo > hi)
    return;
  const int up = !(f->warp[1][0] < 0);
  for (int py = y0; py < y1; py++) {
    float *dst = out->px + (size_t)py * (size_t)out->width * (size_t)channels;
    double y = py + 0.5;
    double u = f->warp[0][0] * 0.5 + f->warp[0][1] * y + f->warp[0][2];
    double v = f->warp[1][0] * 0.5 + f->warp[1][1] * y + f->warp[1][2];
    /* The pixels reading rows [lo, hi] are one run of px: bound it by
     * search, then check each pixel on the very value it is warped with. */
    int a = up ? ref__first_past(f, v, n, lo - 1, 1) : ref__first_past(f, v, n, hi + 1, 0);
    int b = up ? ref__first_past(f, v, n, hi, 1) : ref__first_past(f, v, n, lo, 0);
    if (hi <= -2 || lo >= H) {
      /* Every neighbour outside: ref__warp_pixel gives +0 (its weights are
       * >= 0), which a store of zeros is, bit for bit, and far cheaper. */
      if (b > a)   /* one store for the run: per pixel it was a call each */
        memset(dst + (size_t)a * (size_t)channels, 0,
               (size_t)(b - a) * (size_t)channels * sizeof *dst);
      continue;
    }
    for (int px = a; px < b; px++) {
      double pv = v + f->warp[1][0] * px;
      long r = ref__floor(ref__clamp(pv, H));
      if (r < lo || r > hi)
        continue;
      ref__warp_pixel(inter, W, H, channels, u + f->warp[0][0] * px, pv,
                     dst + (size_t)px * (size_t)channels);
    }
  }
}

/* ---- The cases. ---- */

static uint64_t rng_state;

static uint64_t
rng(void)
{
  rng_state ^= rng_state << 13;
  rng_state ^= rng_state >> 7;
  rng_state ^= rng_state << 17;
  return rng_state;
}

static double
uniform(double lo, double hi)
{
  return lo + (hi - lo) * (double)(rng() >> 11) / 9007199254740992.0;
}

static int
irange(int lo, int hi)   /* [lo, hi] */
{
  return lo + (int)(rng() % (uint64_t)(hi - lo + 1));
}

typedef struct warp_case {
  sw_factor f;
  float *inter;
  int channels;
  sw_image img;       /* sw_warp_rows' image, or the pieces' */
  sw_image ref;       /* the reference's */
} warp_case;

/* An intermediate image of random values, a few of them zero (the empty
 * pixels of a real one), and two outputs prefilled alike so that pixels a
 * warp does not write are compared too. */
static void
case_make(warp_case *c, int W, int H, int ow, int oh, int channels)
{
  memset(c, 0, sizeof *c);
  c->f.width = W;
  c->f.height = H;
  c->channels = channels;
  size_t n = (size_t)W * (size_t)H * (size_t)channels;
  c->inter = malloc(n * sizeof *c->inter);
  assert_non_null(c->inter);
  for (size_t i = 0; i < n; i++)
    c->inter[i] = rng() % 5 == 0 ? 0.0f : (float)uniform(-0.25, 1.5);
  size_t m = (size_t)ow * (size_t)oh * (size_t)channels;
  sw_image *im[2] = { &c->img, &c->ref };
  for (int k = 0; k < 2; k++) {
    im[k]->width = ow;
    im[k]->height = oh;
    im[k]->channels = channels;
    im[k]->px = malloc((m ? m : 1) * sizeof(float));
    assert_non_null(im[k]->px);
    memset(im[k]->px, 0x5a, m * sizeof(float));
  }
}

static void
case_free(warp_case *c)
{
  free(c->inter);
  free(c->img.px);
  free(c->ref.px);
}

static void
expect_same(const warp_case *c, const char *what, int iter)
{
  size_t m = (size_t)c->img.width * (size_t)c->img.height * (size_t)c->channels;
  if (memcmp(c->img.px, c->ref.px, m * sizeof(float)) == 0)
    return;
  for (size_t i = 0; i < m; i++) {
    if (memcmp(&c->img.px[i], &c->ref.px[i], sizeof(float)) != 0)
      fail_msg("%s, case %d: %dx%d (ch %d) from %dx%d, warp %.17g %.17g %.17g / %.17g %.17g "
               "%.17g: float %zu is %.9g, the reference's %.9g",
               what, iter, c->img.width, c->img.height, c->channels, c->f.width,
               c->f.height, c->f.warp[0][0], c->f.warp[0][1], c->f.warp[0][2],
               c->f.warp[1][0], c->f.warp[1][1], c->f.warp[1][2], i, (double)c->img.px[i],
               (double)c->ref.px[i]);
  }
}

/* A view's warp: roughly (out -> intermediate) with random scale, rotation,
 * shear and placement, so the image lands partly inside, partly out. */
static void
random_warp(sw_factor *f, int ow)
{
  double s = uniform(0.1, 3.0) * (double)f->width / ow;
  double a = uniform(-3.2, 3.2), sh = uniform(-0.5, 0.5);
  f->warp[0][0] = s * cos(a);
  f->warp[0][1] = s * (-sin(a) + sh);
  f->warp[1][0] = s * sin(a);
  f->warp[1][1] = s * cos(a);
  f->warp[0][2] = uniform(-0.5, 1.5) * f->width;
  f->warp[1][2] = uniform(-0.5, 1.5) * f->height;
  switch (rng() % 6) {   /* axis-aligned rows, as the principal-axis views give */
  case 0: f->warp[1][0] = 0.0; break;
  case 1: f->warp[0][0] = 0.0; break;
  case 2: f->warp[0][0] = 1.0; f->warp[1][0] = 0.0; f->warp[0][1] = 0.0; f->warp[1][1] = 1.0; break;
  default: break;
  }
}

static const double extremes[] = { 0.0, -0.0, 1e300, -1e300, 1e-300, 1e9, -1e9, 3.5, -2.25,
                                    0.5, INFINITY, -INFINITY, NAN };

static void
extreme_warp(sw_factor *f)
{
  size_t ne = sizeof extremes / sizeof extremes[0];
  for (int r = 0; r < 2; r++)
    for (int k = 0; k < 3; k++)
      f->warp[r][k] = rng() % 3 == 0 ? uniform(-2.0, 2.0) * f->width : extremes[rng() % ne];
}

static void
random_case(warp_case *c, int extreme)
{
  static const int chans[] = { 1, 3, 1, 3, 2 };
  int W = irange(1, 5) == 1 ? irange(1, 3) : irange(2, 71);
  int H = irange(1, 5) == 1 ? irange(1, 3) : irange(2, 67);
  case_make(c, W, H, irange(1, 53), irange(1, 41), chans[rng() % 5]);
  if (extreme)
    extreme_warp(&c->f);
  else
    random_warp(&c->f, c->img.width);
}

static void
warp_rows_cases(int extreme, int cases)
{
  rng_state = extreme ? 0x9e3779b97f4a7c15ull : 0x2545f4914f6cdd1dull;
  for (int it = 0; it < cases; it++) {
    warp_case c;
    random_case(&c, extreme);
    int oh = c.img.height;
    int y0 = rng() % 4 == 0 ? irange(0, oh) : 0;
    int y1 = y0 == 0 ? oh : irange(y0, oh);
    sw_warp_rows(&c.f, c.inter, c.channels, &c.img, y0, y1);
    ref_warp_rows(&c.f, c.inter, c.channels, &c.ref, y0, y1);
    expect_same(&c, extreme ? "sw_warp_rows, extreme" : "sw_warp_rows", it);
    case_free(&c);
  }
}

static void
test_rows_random(void **state)
{
  (void)state;
  warp_rows_cases(0, 3000);
}

static void
test_rows_extreme(void **state)
{
  (void)state;
  warp_rows_cases(1, 3000);
}

/* Large enough for the vector lanes to run long rows, both ways along x. */
static void
test_rows_large(void **state)
{
  (void)state;
  rng_state = 0x853c49e6748fea9bull;
  for (int it = 0; it < 40; it++) {
    warp_case c;
    case_make(&c, irange(100, 400), irange(100, 300), irange(200, 520), irange(3, 9),
              it % 2 ? 3 : 1);
    random_warp(&c.f, c.img.width);
    sw_warp_rows(&c.f, c.inter, c.channels, &c.img, 0, c.img.height);
    ref_warp_rows(&c.f, c.inter, c.channels, &c.ref, 0, c.img.height);
    expect_same(&c, "sw_warp_rows, large", it);
    case_free(&c);
  }
}

/* sw_warp_rows_reading on one range of rows: the reference's pixels, and no
 * others written. */
static void
test_reading_one_range(void **state)
{
  (void)state;
  rng_state = 0xda942042e4dd58b5ull;
  for (int it = 0; it < 3000; it++) {
    warp_case c;
    random_case(&c, it % 4 == 3);
    long lo = irange(-6, c.f.height + 4), hi = irange(-6, c.f.height + 4);
    if (rng() % 8 == 0)
      lo = rng() % 2 ? -(1L << 40) : (1L << 40);
    sw_warp_rows_reading(&c.f, c.inter, c.channels, &c.img, 0, c.img.height, lo, hi);
    ref_warp_rows_reading(&c.f, c.inter, c.channels, &c.ref, 0, c.img.height, lo, hi);
    expect_same(&c, "sw_warp_rows_reading", it);
    case_free(&c);
  }
}

/* The intermediate rows in random pieces, in random order, as a cluster's
 * rows arrive: together they give sw_warp_rows' image bit for bit. */
static void
test_reading_pieces(void **state)
{
  (void)state;
  rng_state = 0x94d049bb133111ebull;
  for (int it = 0; it < 1500; it++) {
    warp_case c;
    random_case(&c, it % 4 == 3);
    sw_warp_rows(&c.f, c.inter, c.channels, &c.ref, 0, c.img.height);
    long cuts[16];
    int n = 0;
    long at = -3, end = (long)c.f.height + 2;
    while (at <= end && n < 15) {
      cuts[n++] = at;
      at += irange(1, 9);
    }
    cuts[n] = end + 1;   /* pieces [cuts[i], cuts[i + 1] - 1]; the last takes the rest */
    int order[16];
    for (int i = 0; i < n; i++)
      order[i] = i;
    for (int i = n - 1; i > 0; i--) {
      int j = irange(0, i), t = order[i];
      order[i] = order[j];
      order[j] = t;
    }
    for (int i = 0; i < n; i++)
      sw_warp_rows_reading(&c.f, c.inter, c.channels, &c.img, 0, c.img.height,
                           cuts[order[i]], cuts[order[i] + 1] - 1);
    expect_same(&c, "sw_warp_rows_reading in pieces", it);
    case_free(&c);
  }
}

/* sw_warp_rows_needed: the warp of those final rows reads no other
 * intermediate row.  Every other row is poisoned with NaN, which any read
 * of it (a zero weight included) would carry into the image; and a range
 * that is not empty lies in the image. */
static void
test_rows_needed(void **state)
{
  (void)state;
  rng_state = 0x1b873593cc9e2d51ull;
  int tight = 0;
  for (int it = 0; it < 3000; it++) {
    warp_case c;
    random_case(&c, it % 4 == 3);
    int oh = c.img.height, y0 = irange(0, oh), y1 = irange(y0, oh);
    long lo, hi;
    sw_warp_rows_needed(&c.f, c.img.width, y0, y1, &lo, &hi);
    if (lo <= hi) {
      assert_true(lo >= 0 && hi < c.f.height);
      tight += hi - lo + 1 < c.f.height;
    }
    ref_warp_rows(&c.f, c.inter, c.channels, &c.ref, y0, y1);
    const size_t row = (size_t)c.f.width * (size_t)c.channels;
    for (long r = 0; r < c.f.height; r++)
      if (r < lo || r > hi)
        for (size_t i = 0; i < row; i++)
          c.inter[(size_t)r * row + i] = NAN;
    sw_warp_rows(&c.f, c.inter, c.channels, &c.img, y0, y1);
    expect_same(&c, "sw_warp_rows_needed", it);
    case_free(&c);
  }
  assert_true(tight > 100);   /* the ranges are not the whole image */
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_rows_random),
    cmocka_unit_test(test_rows_extreme),
    cmocka_unit_test(test_rows_large),
    cmocka_unit_test(test_reading_one_range),
    cmocka_unit_test(test_reading_pieces),
    cmocka_unit_test(test_rows_needed),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
