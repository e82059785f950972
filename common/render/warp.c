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
 *
 * Speed without changing a bit: along a final row u and v are monotonic in
 * px, so the pixels whose four neighbours are all inside form one run, found
 * by search on the very per-pixel formula.  That run is warped four pixels
 * at a time with SSE2 (each lane does the scalar's operations in its order;
 * x86-64 has no FMA to contract them into), the few border pixels either
 * side one at a time with bounds checks, and the pixels that touch nothing
 * are stored as zeros (what the formula gives them: every weight is >= 0).
 */
#include "sw_warp.h"

#include <limits.h>
#include <math.h>
#include <string.h>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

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

/* The floor of a clamped coordinate of final pixel px, as sw__warp_pixel
 * takes it: c + d * px clamped to [-2, lim + 1].  For any c and d (NaN and
 * infinities included) it is monotonic in px: non-decreasing unless d < 0. */
static inline long
sw__cell(double c, double d, int lim, int px)
{
  return sw__floor(sw__clamp(c + d * px, lim));
}

/* The run [*s, *e) of px in [a, b) whose cell is in [klo, khi], by binary
 * search on its monotony (a run, possibly empty, since the cell is monotonic). */
static void
sw__run(double c, double d, int lim, int a, int b, long klo, long khi, int *s, int *e)
{
  const int up = !(d < 0);
  int bound[2];
  for (int k = 0; k < 2; k++) {
    /* k 0: the first px inside the run; k 1: the first px past it. */
    int lo = a, hi = b;
    while (lo < hi) {
      int mid = lo + (hi - lo) / 2;
      long r = sw__cell(c, d, lim, mid);
      int past = up ? (k == 0 ? r >= klo : r > khi) : (k == 0 ? r <= khi : r < klo);
      if (past)
        hi = mid;
      else
        lo = mid + 1;
    }
    bound[k] = lo;
  }
  *s = bound[0];
  *e = bound[1] > bound[0] ? bound[1] : bound[0];
}

/* Pixels [a, b) of one final row one at a time (u, v: the row's at px 0). */
static void
sw__warp_each(const float *inter, int W, int H, int ch, double u, double du, double v,
              double dv, int a, int b, float *dst)
{
  for (int px = a; px < b; px++)
    sw__warp_pixel(inter, W, H, ch, u + du * px, v + dv * px, dst + (size_t)px * (size_t)ch);
}

#if defined(__SSE2__)
/* Four pixels' u (or v) from px, px + 1, ...: the cell (its floor: u >= 0
 * here, so truncation is the floor) and the weight, (float)(u - cell). */
static inline __m128
sw__cells4(__m128d c, __m128d d, int px, __m128i *cell)
{
  __m128d u0 = _mm_add_pd(c, _mm_mul_pd(d, _mm_set_pd(px + 1, px)));
  __m128d u1 = _mm_add_pd(c, _mm_mul_pd(d, _mm_set_pd(px + 3, px + 2)));
  __m128i i0 = _mm_cvttpd_epi32(u0), i1 = _mm_cvttpd_epi32(u1);
  __m128 w0 = _mm_cvtpd_ps(_mm_sub_pd(u0, _mm_cvtepi32_pd(i0)));
  __m128 w1 = _mm_cvtpd_ps(_mm_sub_pd(u1, _mm_cvtepi32_pd(i1)));
  *cell = _mm_unpacklo_epi64(i0, i1);
  return _mm_movelh_ps(w0, w1);
}

/* Two adjacent floats at a, two at b: (a0, a1, b0, b1). */
static inline __m128
sw__pair2(const float *a, const float *b)
{
  double da, db;   /* memcpy: the floats are 4-byte aligned, not 8 */
  memcpy(&da, a, sizeof da);
  memcpy(&db, b, sizeof db);
  return _mm_castpd_ps(_mm_set_pd(db, da));
}

static inline __m128
sw__lerp4(__m128 a, __m128 b, __m128 w)
{
  return _mm_add_ps(a, _mm_mul_ps(w, _mm_sub_ps(b, a)));
}
#endif

/* Pixels [a, b) of one final row, every one with its four neighbours inside
 * the intermediate image (no clamp, no bounds checks). */
static void
sw__warp_inside(const float *inter, int W, int H, int ch, double u, double du, double v,
                double dv, int a, int b, float *dst)
{
  int px = a;
#if defined(__SSE2__)
  if (ch == 1 || ch == 3) {
    const __m128d cu = _mm_set1_pd(u), cdu = _mm_set1_pd(du);
    const __m128d cv = _mm_set1_pd(v), cdv = _mm_set1_pd(dv);
    const size_t row = (size_t)W * (size_t)ch;
    const size_t total = row * (size_t)H;
    for (; px + 4 <= b; px += 4) {
      __m128i iu, iv;
      __m128 wu = sw__cells4(cu, cdu, px, &iu);
      __m128 wv = sw__cells4(cv, cdv, px, &iv);
      int cu4[4], cv4[4];
      _mm_storeu_si128((__m128i *)cu4, iu);
      _mm_storeu_si128((__m128i *)cv4, iv);
      const float *p[4];
      for (int l = 0; l < 4; l++)
        p[l] = inter + ((size_t)cv4[l] * (size_t)W + (size_t)cu4[l]) * (size_t)ch;
      float *o = dst + (size_t)px * (size_t)ch;
      if (ch == 1) {
        /* A pixel's two neighbours along u are adjacent: one 8-byte load
         * per row and pixel, then split into the four lanes. */
        __m128 t0 = sw__pair2(p[0], p[1]), t1 = sw__pair2(p[2], p[3]);
        __m128 b0 = sw__pair2(p[0] + row, p[1] + row), b1 = sw__pair2(p[2] + row, p[3] + row);
        __m128 p00 = _mm_shuffle_ps(t0, t1, _MM_SHUFFLE(2, 0, 2, 0));
        __m128 p10 = _mm_shuffle_ps(t0, t1, _MM_SHUFFLE(3, 1, 3, 1));
        __m128 p01 = _mm_shuffle_ps(b0, b1, _MM_SHUFFLE(2, 0, 2, 0));
        __m128 p11 = _mm_shuffle_ps(b0, b1, _MM_SHUFFLE(3, 1, 3, 1));
        __m128 top = sw__lerp4(p00, p10, wu), bot = sw__lerp4(p01, p11, wu);
        _mm_storeu_ps(o, sw__lerp4(top, bot, wv));
        continue;
      }
      /* Three channels: a pixel per vector, its lanes r, g, b and one
       * spare.  A four-float load at p10 (p11) reads one float past the
       * pixel, and the store one past the pixel written: both only while
       * that float is still inside (the image; the run, whose next pixel's
       * store then overwrites it). */
      float wu4[4], wv4[4];
      _mm_storeu_ps(wu4, wu);
      _mm_storeu_ps(wv4, wv);
      for (int l = 0; l < 4; l++) {
        const float *q = p[l];
        if ((size_t)(q - inter) + row + 7 > total) {
          sw__warp_pixel(inter, W, H, 3, u + du * (px + l), v + dv * (px + l), o + 3 * l);
          continue;
        }
        __m128 w = _mm_set1_ps(wu4[l]);
        __m128 top = sw__lerp4(_mm_loadu_ps(q), _mm_loadu_ps(q + 3), w);
        __m128 bot = sw__lerp4(_mm_loadu_ps(q + row), _mm_loadu_ps(q + row + 3), w);
        __m128 res = sw__lerp4(top, bot, _mm_set1_ps(wv4[l]));
        if (px + l + 1 < b) {
          _mm_storeu_ps(o + 3 * l, res);
        } else {
          float r4[4];
          _mm_storeu_ps(r4, res);
          memcpy(o + 3 * l, r4, 3 * sizeof *r4);
        }
      }
    }
  }
#endif
  /* The rest (and builds without SSE2): the formula itself, which takes its
   * interior branch for every one of these pixels. */
  sw__warp_each(inter, W, H, ch, u, du, v, dv, px, b, dst);
}

/* Pixels [a, b) of one final row (u, v: the row's at px 0). */
static void
sw__warp_span(const sw_factor *f, const float *inter, int ch, double u, double v, int a,
              int b, float *dst)
{
  const int W = f->width, H = f->height;
  const double du = f->warp[0][0], dv = f->warp[1][0];
  /* Touching: some neighbour inside (cells -1 .. size - 1); inside: all
   * four (cells 0 .. size - 2).  Each is a run, the second within the first. */
  int tu0, tu1, tv0, tv1, iu0, iu1, iv0, iv1;
  sw__run(u, du, W, a, b, -1, (long)W - 1, &tu0, &tu1);
  sw__run(v, dv, H, a, b, -1, (long)H - 1, &tv0, &tv1);
  int t0 = tu0 > tv0 ? tu0 : tv0, t1 = tu1 < tv1 ? tu1 : tv1;
  if (t1 <= t0) {
    memset(dst + (size_t)a * (size_t)ch, 0, (size_t)(b - a) * (size_t)ch * sizeof *dst);
    return;
  }
  sw__run(u, du, W, t0, t1, 0, (long)W - 2, &iu0, &iu1);
  sw__run(v, dv, H, t0, t1, 0, (long)H - 2, &iv0, &iv1);
  int i0 = iu0 > iv0 ? iu0 : iv0, i1 = iu1 < iv1 ? iu1 : iv1;
  if (i1 <= i0)
    i0 = i1 = t1;   /* no inside run: the whole touching run is border */
  memset(dst + (size_t)a * (size_t)ch, 0, (size_t)(t0 - a) * (size_t)ch * sizeof *dst);
  sw__warp_each(inter, W, H, ch, u, du, v, dv, t0, i0, dst);
  sw__warp_inside(inter, W, H, ch, u, du, v, dv, i0, i1, dst);
  sw__warp_each(inter, W, H, ch, u, du, v, dv, i1, t1, dst);
  memset(dst + (size_t)t1 * (size_t)ch, 0, (size_t)(b - t1) * (size_t)ch * sizeof *dst);
}

/* Final row py's u and v at px 0. */
static inline void
sw__row_start(const sw_factor *f, int py, double *u, double *v)
{
  double y = py + 0.5;
  /* Affine: u and v advance by a constant per pixel along the row. */
  *u = f->warp[0][0] * 0.5 + f->warp[0][1] * y + f->warp[0][2];
  *v = f->warp[1][0] * 0.5 + f->warp[1][1] * y + f->warp[1][2];
}

/* Whether final row py's first rows reach [lo, hi]: k 0, the largest is
 * >= lo; k 1, the smallest is <= hi.  Along the row the first row is
 * monotonic in px, so its two end pixels hold both. */
static int
sw__row_reaches(const sw_factor *f, int width, int py, long lo, long hi, int k)
{
  double u, v;
  sw__row_start(f, py, &u, &v);
  long a = sw__cell(v, f->warp[1][0], f->height, 0);
  long b = sw__cell(v, f->warp[1][0], f->height, width - 1);
  return k == 0 ? (a > b ? a : b) >= lo : (a < b ? a : b) <= hi;
}

/* The first py in [y0, y1) at which sw__row_reaches(k) is want (y1: none),
 * for a k whose answer changes at most once along py, to want. */
static int
sw__row_first(const sw_factor *f, int width, int y0, int y1, long lo, long hi, int k, int want)
{
  while (y0 < y1) {
    int mid = y0 + (y1 - y0) / 2;
    if (sw__row_reaches(f, width, mid, lo, hi, k) == want)
      y1 = mid;
    else
      y0 = mid + 1;
  }
  return y0;
}

/* The final rows [*ya, *yb) of [y0, y1) outside which no pixel's first row
 * is in [lo, hi], in four binary searches rather than a search per row (a
 * coordinator warping a strip's rows as it comes did 1024 of those a call
 * at 1024x1024).  For a fixed px the first row is monotonic in py (the
 * rounded affine v, its clamp and floor all are), in the direction of
 * warp[1][1], and so are a row's largest and smallest (its end pixels'):
 * the rows that reach [lo, hi] from both sides are one interval.  It may
 * hold rows with no such pixel (the first rows along a row can skip
 * values); those warp nothing, as before. */
static void
sw__rows_touching(const sw_factor *f, int width, int y0, int y1, long lo, long hi, int *ya,
                  int *yb)
{
  *ya = *yb = y0;
  if (width <= 0 || y1 <= y0 || lo > hi)
    return;
  int s, e;
  if (!(f->warp[1][1] < 0)) {   /* non-decreasing in py */
    s = sw__row_first(f, width, y0, y1, lo, hi, 0, 1);
    e = sw__row_first(f, width, y0, y1, lo, hi, 1, 0);
  } else {
    e = sw__row_first(f, width, y0, y1, lo, hi, 0, 0);
    s = sw__row_first(f, width, y0, y1, lo, hi, 1, 1);
  }
  *ya = s;
  *yb = e > s ? e : s;
}

void
sw_warp_rows(const sw_factor *f, const float *inter, int channels,
             sw_image *out, int y0, int y1)
{
  for (int py = y0; py < y1; py++) {
    float *dst = out->px + (size_t)py * (size_t)out->width * (size_t)channels;
    double u, v;
    sw__row_start(f, py, &u, &v);
    sw__warp_span(f, inter, channels, u, v, 0, out->width, dst);
  }
}

void
sw_warp_run(const sw_factor *f, int width, int py, long lo, long hi, int *a, int *b)
{
  const int H = f->height;
  *a = *b = 0;
  /* Rows run over [-2, H + 1] after clamping: bound the range so that
   * sw__run's comparisons see the same set. */
  lo = lo < -3 ? -3 : lo;
  hi = hi > (long)H + 2 ? (long)H + 2 : hi;
  if (lo > hi || width <= 0)
    return;
  double u, v;
  sw__row_start(f, py, &u, &v);
  /* Their first row is monotonic in px, so they are one run. */
  sw__run(v, f->warp[1][0], H, 0, width, lo, hi, a, b);
}

void
sw_warp_rows_reading(const sw_factor *f, const float *inter, int channels, sw_image *out,
                     int y0, int y1, long lo, long hi)
{
  sw__rows_touching(f, out->width, y0, y1, lo, hi, &y0, &y1);
  for (int py = y0; py < y1; py++) {
    float *dst = out->px + (size_t)py * (size_t)out->width * (size_t)channels;
    /* Each pixel of the run gets sw_warp_rows' value from the same code. */
    int a, b;
    sw_warp_run(f, out->width, py, lo, hi, &a, &b);
    if (b > a) {
      double u, v;
      sw__row_start(f, py, &u, &v);
      sw__warp_span(f, inter, channels, u, v, a, b, dst);
    }
  }
}

void
sw_warp_rows_needed(const sw_factor *f, int width, int y0, int y1, long *lo, long *hi)
{
  const int H = f->height;
  *lo = LONG_MAX;
  *hi = LONG_MIN;
  if (width <= 0)
    return;
  for (int py = y0; py < y1; py++) {
    double u, v;
    sw__row_start(f, py, &u, &v);
    /* A pixel reads rows cell and cell + 1 of its clamped v, which is
     * monotonic along the row: the row's ends bound them all. */
    long a = sw__cell(v, f->warp[1][0], H, 0), b = sw__cell(v, f->warp[1][0], H, width - 1);
    long first = a < b ? a : b, last = (a < b ? b : a) + 1;
    first = first < 0 ? 0 : first;
    last = last > H - 1 ? H - 1 : last;
    if (first > last)
      continue;   /* the whole row lies above or below the image */
    *lo = first < *lo ? first : *lo;
    *hi = last > *hi ? last : *hi;
  }
}
