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

void
sw_warp_rows(const sw_factor *f, const float *inter, int channels,
             sw_image *out, int y0, int y1)
{
  const int W = f->width, H = f->height;
  for (int py = y0; py < y1; py++) {
    float *dst = out->px + (size_t)py * (size_t)out->width * (size_t)channels;
    double y = py + 0.5;
    for (int px = 0; px < out->width; px++) {
      double x = px + 0.5;
      double u = f->warp[0][0] * x + f->warp[0][1] * y + f->warp[0][2];
      double v = f->warp[1][0] * x + f->warp[1][1] * y + f->warp[1][2];
      double fu = floor(u), fv = floor(v);
      long iu = (long)fu, iv = (long)fv;
      float wu = (float)(u - fu), wv = (float)(v - fv);
      for (int c = 0; c < channels; c++) {
        float p00 = sw__fetch(inter, W, H, channels, iu, iv, c);
        float p10 = sw__fetch(inter, W, H, channels, iu + 1, iv, c);
        float p01 = sw__fetch(inter, W, H, channels, iu, iv + 1, c);
        float p11 = sw__fetch(inter, W, H, channels, iu + 1, iv + 1, c);
        float top = p00 + wu * (p10 - p00);
        float bot = p01 + wu * (p11 - p01);
        dst[(size_t)px * (size_t)channels + (size_t)c] = top + wv * (bot - top);
      }
    }
  }
}
