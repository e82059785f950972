/* warp.c: the 2D affine warp from the intermediate image to the final image.
 *
 * Intermediate pixel (u, v) is exactly the ray of that point; a final pixel's
 * ray falls between four of them and is reconstructed bilinearly.  Outside
 * the intermediate image the scene is empty (its one-pixel margin is empty
 * too, so edges fade to black the way the exact image does).
 *
 * sw_warp_rows_reading warps only the pixels that read given intermediate
 * rows, with the same arithmetic, so that a cluster coordinator can warp
 * each pixel as soon as its rows are in (cengine.c) and still produce the
 * serial renderer's image bit for bit.
 */
#include "sw_composite.h"

#include <math.h>
#include <string.h>

static inline float
sw__fetch(const float *inter, int w, int h, int ch, long x, long y, int c)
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
sw__clamp(double u, int W)
{
  if (!(u >= -2.0))
    return -2.0;
  return u > W + 1.0 ? W + 1.0 : u;
}

static inline long
sw__floor(double u)
{
  long iu = (long)u;   /* floor, for the range of image coordinates */
  return iu - (u < (double)iu);
}

static inline void
sw__warp_pixel(const float *inter, int W, int H, int channels, double u, double v,
               float *dst)
{
  u = sw__clamp(u, W);
  v = sw__clamp(v, H);
  long iu = sw__floor(u), iv = sw__floor(v);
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
    float p00 = sw__fetch(inter, W, H, channels, iu, iv, c);
    float p10 = sw__fetch(inter, W, H, channels, iu + 1, iv, c);
    float p01 = sw__fetch(inter, W, H, channels, iu, iv + 1, c);
    float p11 = sw__fetch(inter, W, H, channels, iu + 1, iv + 1, c);
    float top = p00 + wu * (p10 - p00);
    float bot = p01 + wu * (p11 - p01);
    dst[c] = top + wv * (bot - top);
  }
}

void
sw_warp_rows(const sw_factor *f, const float *inter, int channels,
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
      sw__warp_pixel(inter, W, H, channels, u + f->warp[0][0] * px,
                     v + f->warp[1][0] * px, dst + (size_t)px * (size_t)channels);
    }
  }
}

/* The intermediate row final pixel px of a row reads first (floor of its
 * v, clamped as sw__warp_pixel clamps it), from the row's v at px 0.  In px
 * it is monotonic: non-decreasing when warp[1][0] >= 0, else non-increasing. */
static inline long
sw__row_at(const sw_factor *f, double v, int px)
{
  return sw__floor(sw__clamp(v + f->warp[1][0] * px, f->height));
}

/* The first px in [0, n] at which the row's sw__row_at has passed `lim`
 * (is > lim going up, < lim going down): binary search on its monotony. */
static int
sw__first_past(const sw_factor *f, double v, int n, long lim, int up)
{
  int lo = 0, hi = n;
  while (lo < hi) {
    int mid = lo + (hi - lo) / 2;
    long r = sw__row_at(f, v, mid);
    if (up ? r > lim : r < lim)
      hi = mid;
    else
      lo = mid + 1;
  }
  return lo;
}

void
sw_warp_rows_reading(const sw_factor *f, const float *inter, int channels, sw_image *out,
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
    int a = up ? sw__first_past(f, v, n, lo - 1, 1) : sw__first_past(f, v, n, hi + 1, 0);
    int b = up ? sw__first_past(f, v, n, hi, 1) : sw__first_past(f, v, n, lo, 0);
    if (hi <= -2 || lo >= H) {
      /* Every neighbour outside: sw__warp_pixel gives +0 (its weights are
       * >= 0), which a store of zeros is, bit for bit, and far cheaper. */
      if (b > a)   /* one store for the run: per pixel it was a call each */
        memset(dst + (size_t)a * (size_t)channels, 0,
               (size_t)(b - a) * (size_t)channels * sizeof *dst);
      continue;
    }
    for (int px = a; px < b; px++) {
      double pv = v + f->warp[1][0] * px;
      long r = sw__floor(sw__clamp(pv, H));
      if (r < lo || r > hi)
        continue;
      sw__warp_pixel(inter, W, H, channels, u + f->warp[0][0] * px, pv,
                     dst + (size_t)px * (size_t)channels);
    }
  }
}
