/* test_band.c: the band geometry (sw_band.h).  On random and extreme warps,
 * odd sizes and random splits into strips: each strip's band is exactly the
 * pixels sw_warp_rows_reading writes for its rows, warped from that strip's
 * rows alone (every other row NaN) it equals the whole image's warp bit for
 * bit, the seams from their two border rows too, and bands, seams and the
 * pixels that read no row cover every final pixel exactly once; one call
 * over many final rows writes what calls row by row do. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "sw_band.h"
#include "sw_composite.h"

static uint64_t g_rng = 0x853c49e6748fea9bull;

static uint32_t
next(void)
{
  g_rng = g_rng * 6364136223846793005ull + 1442695040888963407ull;
  return (uint32_t)(g_rng >> 33);
}

static double
unif(double lo, double hi)
{
  return lo + (hi - lo) * (next() / 2147483648.0);
}

typedef struct {
  sw_factor f;
  int ch, ow, oh;
  float *inter, *masked, *ref, *img;
  int *count;
} band_case;

static void
make_case(band_case *c, int it)
{
  memset(c, 0, sizeof *c);
  c->f.width = 1 + (int)(next() % 60);
  c->f.height = 1 + (int)(next() % 60);
  c->ow = 1 + (int)(next() % 50);
  c->oh = 1 + (int)(next() % 40);
  c->ch = next() % 2 ? 3 : 1;
  sw_factor *f = &c->f;
  if (it % 5 == 4) {
    static const double ex[] = { 0.0, 1e300, -1e300, 1e9, -1e9, 3.5, -2.25, INFINITY, -INFINITY, NAN };
    for (int r = 0; r < 2; r++)
      for (int k = 0; k < 3; k++)
        f->warp[r][k] = next() % 3 ? ex[next() % 10] : unif(-2, 2) * f->width;
  } else {
    double s = unif(0.1, 3.0) * f->width / c->ow, a = unif(-3.2, 3.2);
    f->warp[0][0] = s * cos(a);
    f->warp[0][1] = -s * sin(a);
    f->warp[1][0] = it % 3 == 0 ? 0.0 : s * sin(a);   /* principal views: rows along x */
    f->warp[1][1] = s * cos(a);
    f->warp[0][2] = unif(-0.5, 1.5) * f->width;
    f->warp[1][2] = unif(-0.5, 1.5) * f->height;
  }
  size_t n = (size_t)f->width * (size_t)f->height * (size_t)c->ch;
  size_t m = (size_t)c->ow * (size_t)c->oh * (size_t)c->ch;
  c->inter = malloc(n * sizeof(float));
  c->masked = malloc(n * sizeof(float));
  c->ref = malloc(m * sizeof(float));
  c->img = malloc(m * sizeof(float));
  c->count = calloc((size_t)c->ow * (size_t)c->oh, sizeof(int));
  assert_true(c->inter && c->masked && c->ref && c->img && c->count);
  for (size_t i = 0; i < n; i++)
    c->inter[i] = next() % 4 == 0 ? 0.0f : (float)unif(0, 1);
  sw_image out = { c->ow, c->oh, c->ch, c->ref };
  sw_warp_rows(f, c->inter, c->ch, &out, 0, c->oh);
}

static void
free_case(band_case *c)
{
  free(c->inter);
  free(c->masked);
  free(c->ref);
  free(c->img);
  free(c->count);
}

/* Warps first rows [lo, hi] from intermediate rows [k0, k1) alone (the
 * others NaN) into a NaN-filled image, and checks that it writes exactly
 * the spans, with the whole warp's values, and counts their pixels. */
static void
warp_part(band_case *c, long lo, long hi, int k0, int k1, int it)
{
  const int W = c->f.width, ch = c->ch;
  const size_t row = (size_t)W * (size_t)ch;
  for (int v = 0; v < c->f.height; v++) {
    float *dst = c->masked + (size_t)v * row;
    if (v >= k0 && v < k1)
      memcpy(dst, c->inter + (size_t)v * row, row * sizeof(float));
    else
      for (size_t i = 0; i < row; i++)
        dst[i] = NAN;
  }
  memset(c->img, 0xff, (size_t)c->ow * (size_t)c->oh * (size_t)ch * sizeof(float));
  sw_image out = { c->ow, c->oh, ch, c->img };
  for (int py = 0; py < c->oh; py++) {
    int a, b;
    sw_band_span(&c->f, c->ow, py, lo, hi, &a, &b);
    assert_true(0 <= a && a <= b && b <= c->ow);
    sw_warp_rows_reading(&c->f, c->masked, ch, &out, py, py + 1, lo, hi);
    for (int px = 0; px < c->ow; px++) {
      const size_t i = ((size_t)py * (size_t)c->ow + (size_t)px) * (size_t)ch;
      uint32_t bits;
      memcpy(&bits, &c->img[i], sizeof bits);
      if (px < a || px >= b) {
        if (bits != 0xffffffffu)
          fail_msg("case %d: rows [%ld, %ld]: pixel (%d, %d) written outside the span [%d, %d)",
                   it, lo, hi, px, py, a, b);
        continue;
      }
      if (memcmp(&c->img[i], &c->ref[i], (size_t)ch * sizeof(float)) != 0)
        fail_msg("case %d: rows [%ld, %ld] from [%d, %d): pixel (%d, %d) is %.9g, the warp's %.9g",
                 it, lo, hi, k0, k1, px, py, (double)c->img[i], (double)c->ref[i]);
      c->count[(size_t)py * (size_t)c->ow + (size_t)px]++;
    }
  }
  /* One call over a random range of final rows (the rows it warps found
   * by search, sw__rows_touching) writes those rows as the calls row by row
   * did, and nothing else. */
  const int y0 = (int)(next() % (unsigned)(c->oh + 1));
  const int y1 = y0 + (int)(next() % (unsigned)(c->oh - y0 + 1));
  const size_t m = (size_t)c->ow * (size_t)c->oh * (size_t)ch;
  float *one = malloc(m * sizeof(float));
  assert_non_null(one);
  memset(one, 0xff, m * sizeof(float));
  sw_image whole = { c->ow, c->oh, ch, one };
  sw_warp_rows_reading(&c->f, c->masked, ch, &whole, y0, y1, lo, hi);
  const size_t rowo = (size_t)c->ow * (size_t)ch;
  for (int py = 0; py < c->oh; py++) {
    const float *got = one + (size_t)py * rowo, *want = c->img + (size_t)py * rowo;
    int bad = 0;
    if (py >= y0 && py < y1)
      bad = memcmp(got, want, rowo * sizeof(float)) != 0;
    else
      for (size_t i = 0; i < rowo && !bad; i++) {
        uint32_t bits;
        memcpy(&bits, &got[i], sizeof bits);
        bad = bits != 0xffffffffu;
      }
    if (bad)
      fail_msg("case %d: rows [%ld, %ld], final rows [%d, %d) in one call: row %d differs",
               it, lo, hi, y0, y1, py);
  }
  free(one);
}

static void
test_band_cases(void **state)
{
  (void)state;
  for (int it = 0; it < 400; it++) {
    band_case c;
    make_case(&c, it);
    const int H = c.f.height;
    /* A random split of [0, H) into strips. */
    int cuts[64], n = 0;
    cuts[n++] = 0;
    while (cuts[n - 1] < H && n < 63) {
      int step = 1 + (int)(next() % (unsigned)(next() % 2 ? 3 : H));
      cuts[n] = cuts[n - 1] + step > H ? H : cuts[n - 1] + step;
      n++;
    }
    cuts[n - 1] = H;
    for (int s = 0; s + 1 < n; s++) {
      long lo, hi;
      sw_band_rows(cuts[s], cuts[s + 1], H, &lo, &hi);
      warp_part(&c, lo, hi, cuts[s], cuts[s + 1], it);
      if (s > 0)   /* the seam above it, from the two border rows */
        warp_part(&c, cuts[s] - 1, cuts[s] - 1, cuts[s] - 1, cuts[s] + 1, it);
    }
    warp_part(&c, LONG_MIN, -2, 0, 0, it);   /* reading no row */
    warp_part(&c, H, LONG_MAX, 0, 0, it);
    for (int i = 0; i < c.ow * c.oh; i++)
      if (c.count[i] != 1)
        fail_msg("case %d: pixel %d is in %d parts", it, i, c.count[i]);
    free_case(&c);
  }
}

static void
test_band_rows(void **state)
{
  (void)state;
  long lo, hi;
  sw_band_rows(0, 10, 10, &lo, &hi);   /* the only strip: every row that reads one */
  assert_int_equal(lo, -1);
  assert_int_equal(hi, 9);
  sw_band_rows(3, 7, 10, &lo, &hi);
  assert_int_equal(lo, 3);
  assert_int_equal(hi, 5);
  sw_band_rows(4, 5, 10, &lo, &hi);    /* one inner row: only seams */
  assert_true(lo > hi);
  sw_band_rows(9, 10, 10, &lo, &hi);
  assert_int_equal(lo, 9);
  assert_int_equal(hi, 9);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_band_rows),
    cmocka_unit_test(test_band_cases),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
