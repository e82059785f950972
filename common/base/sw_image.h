/* sw_image.h: float images and SCENE.md's error metrics.
 *
 * An image is W x H pixels of 1 (gray) or 3 (r, g, b) float channels in
 * [0, 1], row 0 at the top, channels interleaved.  Owned by the caller.
 * Its files: sw_png.h, sw_pfm.h, and sw_imagefile.h (by the file's name).
 */
#ifndef SW_IMAGE_H
#define SW_IMAGE_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "sw_error.h"

typedef struct sw_image {
  int width, height, channels;
  float *px;   /* width*height*channels */
} sw_image;

int sw_image_create(sw_image **out, int width, int height, int channels,
                    sw_diag *diag);
void sw_image_free(sw_image *img);   /* accepts NULL */

typedef struct sw_image_error {
  double rmse;      /* over all pixels, luminance for colour */
  double psnr;      /* 20 log10(1 / rmse) dB; INFINITY when identical */
  double maxdiff;   /* largest absolute difference */
} sw_image_error;

/* Compares a against b (same size; channel counts may differ, colour is
 * reduced to luminance 0.2126 r + 0.7152 g + 0.0722 b). */
int sw_image_compare(const sw_image *a, const sw_image *b,
                     sw_image_error *err, sw_diag *diag);

/* Whether the ch floats at p are all +0 by their bits (-0 is not: a strip
 * or band that leaves such pixels out must give them back bit for bit). */
static inline int
sw_pixel_zero(const float *p, int ch)
{
  uint32_t any = 0;
  for (int c = 0; c < ch; c++) {
    uint32_t u;
    memcpy(&u, p + c, sizeof u);
    any |= u;
  }
  return any == 0;
}

#endif
