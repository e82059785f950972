/* warp.c: the 2D affine warp from the intermediate image to the final image.
 *
 * Intermediate pixel (u, v) is exactly the ray of that point; a final pixel's
 * ray falls between four of them and is reconstructed bilinearly.  Outside
 * the intermediate image the scene is empty (its one-pixel margin is empty
 * too, so edges fade to black the way the exact image does).
 */
#include "sw_composite.h"

#include <math.h>

static inline float
sw__fetch(const float *inter, int w, int h, int ch, long x, long y, int c)
{
  if (x < 0 || y < 0 || x >= w || y >= h)
    return 0.0f;
  return inter[((size_t)y * (size_t)w + (size_t)x) * (size_t)ch + (size_t)c];
}

/* One final pixel at intermediate position (u, v); the bounds-checked path
 * serves the image's border, where the four neighbours may lie outside. */
static inline void
sw__warp_pixel(const float *inter, int W, int H, int channels, double u, double v,
               float *dst)
{
  /* Beyond a pixel outside the image every neighbour is empty, so clamping
   * there changes nothing; it keeps a huge or NaN coordinate (an extreme
   * view) from reaching the conversion to long, which it would overflow. */
  if (!(u >= -2.0))
    u = -2.0;
  else if (u > W + 1.0)
    u = W + 1.0;
  if (!(v >= -2.0))
    v = -2.0;
  else if (v > H + 1.0)
    v = H + 1.0;
  long iu = (long)u, iv = (long)v;   /* floor, for the range of image coordinates */
  iu -= u < (double)iu;
  iv -= v < (double)iv;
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
