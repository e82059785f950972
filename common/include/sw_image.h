/* sw_image.h: float images, their files, and SCENE.md's error metrics.
 *
 * An image is W x H pixels of 1 (gray) or 3 (r, g, b) float channels in
 * [0, 1], row 0 at the top, channels interleaved.  Owned by the caller.
 * Writers: PNG (8-bit gray or RGB, 16-bit gray; zlib-compressed, CRCs from
 * zlib's crc32) and PFM (little-endian, rows bottom to top as PFM defines).
 */
#ifndef SW_IMAGE_H
#define SW_IMAGE_H

#include <stddef.h>

#include "sw_error.h"

typedef struct sw_image {
  int width, height, channels;
  float *px;   /* width*height*channels */
} sw_image;

int sw_image_create(sw_image **out, int width, int height, int channels,
                    sw_diag *diag);
void sw_image_free(sw_image *img);   /* accepts NULL */

/* bits is 8 (gray or RGB) or 16 (gray only).  Values are clamped to [0, 1]
 * and rounded to nearest. */
int sw_image_write_png(const sw_image *img, const char *path, int bits,
                       sw_diag *diag);
int sw_image_write_pfm(const sw_image *img, const char *path, sw_diag *diag);
int sw_image_read_pfm(sw_image **out, const char *path, sw_diag *diag);
/* Picks the writer from the extension (.png or .pfm, any case).  bits is
 * the PNG depth, 8 or 16; a colour image is written with 8 whatever it says
 * (16 bits are for gray only), and a PFM ignores it. */
int sw_image_write(const sw_image *img, const char *path, int bits, sw_diag *diag);

typedef struct sw_image_error {
  double rmse;      /* over all pixels, luminance for colour */
  double psnr;      /* 20 log10(1 / rmse) dB; INFINITY when identical */
  double maxdiff;   /* largest absolute difference */
} sw_image_error;

/* Compares a against b (same size; channel counts may differ, colour is
 * reduced to luminance 0.2126 r + 0.7152 g + 0.0722 b). */
int sw_image_compare(const sw_image *a, const sw_image *b,
                     sw_image_error *err, sw_diag *diag);

#endif
