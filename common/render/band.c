/* band.c: the pixels of the final image a sheared strip owns (sw_band.h).
 *
 * sw_band_span must name exactly the pixels sw_warp_rows_reading writes,
 * so it evaluates the same per-pixel formula in the same operations: the
 * row's v at px 0, v + dv * px clamped to [-2, H + 1], its floor, and the
 * run found by binary search on that (monotone) floor.  tests/test_band.c
 * holds it to warp.c's own choice of pixels on many views.  (warp.c keeps
 * its helpers static; a public sw_warp_run there would let this file call
 * it instead of restating it.)
 */
#include "sw_band.h"

void
sw_band_rows(int v0, int v1, int H, long *lo, long *hi)
{
  *lo = v0 == 0 ? -1 : v0;
  *hi = v1 == H ? (long)H - 1 : (long)v1 - 2;
}

/* warp.c's sw__clamp and sw__floor: the footprint's first row of a v. */
static long
sw__first_row(double v, int H)
{
  if (!(v >= -2.0))
    v = -2.0;
  else if (v > H + 1.0)
    v = H + 1.0;
  long iv = (long)v;
  return iv - (v < (double)iv);
}

void
sw_band_span(const sw_factor *f, int width, int py, long lo, long hi, int *a, int *b)
{
  const int H = f->height;
  *a = *b = 0;
  lo = lo < -3 ? -3 : lo;
  hi = hi > (long)H + 2 ? (long)H + 2 : hi;
  if (lo > hi || width <= 0)
    return;
  const double y = py + 0.5, dv = f->warp[1][0];
  const double v = f->warp[1][0] * 0.5 + f->warp[1][1] * y + f->warp[1][2];
  const int up = !(dv < 0);
  int bound[2];
  for (int k = 0; k < 2; k++) {
    /* k 0: the first px inside the run; k 1: the first px past it. */
    int l = 0, h = width;
    while (l < h) {
      int mid = l + (h - l) / 2;
      long r = sw__first_row(v + dv * mid, H);
      int past = up ? (k == 0 ? r >= lo : r > hi) : (k == 0 ? r <= hi : r < lo);
      if (past)
        h = mid;
      else
        l = mid + 1;
    }
    bound[k] = l;
  }
  *a = bound[0];
  *b = bound[1] > bound[0] ? bound[1] : bound[0];
}
