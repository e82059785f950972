/* image.c: float images (create, free), the writer chosen by extension, and
 * SCENE.md's error metrics (RMSE, PSNR, largest difference on luminance).
 * The file formats live in png.c and pfm.c.
 */
#include "sw_image.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Largest accepted width or height, for created and read images alike. */
#define SW_IMAGE_MAX_SIDE 32768

int
sw_image_create(sw_image **out, int width, int height, int channels,
                sw_diag *diag)
{
  if (out == NULL)
    return sw_diag_set(diag, SW_EINVAL, "sw_image_create: NULL argument");
  *out = NULL;
  if (width < 1 || height < 1)
    return sw_diag_set(diag, SW_EINVAL, "image size %dx%d: sides must be >= 1",
                       width, height);
  if (width > SW_IMAGE_MAX_SIDE || height > SW_IMAGE_MAX_SIDE)
    return sw_diag_set(diag, SW_ETOOBIG,
                       "image size %dx%d: sides are limited to %d", width,
                       height, SW_IMAGE_MAX_SIDE);
  if (channels != 1 && channels != 3)
    return sw_diag_set(diag, SW_EINVAL,
                       "image channels %d: must be 1 (gray) or 3 (RGB)",
                       channels);
  size_t n;
  if (sw_size_mul(&n, (size_t)width, (size_t)height) < 0 ||
      sw_size_mul(&n, n, (size_t)channels) < 0 ||
      sw_size_mul(&n, n, sizeof(float)) < 0)
    return sw_diag_set(diag, SW_ETOOBIG, "image size %dx%dx%d overflows",
                       width, height, channels);
  sw_image *img = malloc(sizeof *img);
  float *px = calloc(1, n);
  if (img == NULL || px == NULL) {
    free(img);
    free(px);
    return sw_diag_set(diag, SW_ENOMEM, "image %dx%dx%d: out of memory",
                       width, height, channels);
  }
  img->width = width;
  img->height = height;
  img->channels = channels;
  img->px = px;
  *out = img;
  return 0;
}

void
sw_image_free(sw_image *img)
{
  if (img == NULL)
    return;
  free(img->px);
  free(img);
}

/* Pixel i of img as one number: its value, or luminance for colour. */
static double
sw__luma(const sw_image *img, size_t i)
{
  if (img->channels == 1)
    return img->px[i];
  const float *p = img->px + 3 * i;
  return 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
}

int
sw_image_compare(const sw_image *a, const sw_image *b, sw_image_error *err,
                 sw_diag *diag)
{
  if (a == NULL || b == NULL || err == NULL)
    return sw_diag_set(diag, SW_EINVAL, "sw_image_compare: NULL argument");
  if (a->width != b->width || a->height != b->height)
    return sw_diag_set(diag, SW_EINVAL,
                       "image sizes differ: %dx%d against %dx%d",
                       a->width, a->height, b->width, b->height);
  if ((a->channels != 1 && a->channels != 3) ||
      (b->channels != 1 && b->channels != 3))
    return sw_diag_set(diag, SW_EINVAL,
                       "image channels %d and %d: must be 1 or 3",
                       a->channels, b->channels);
  size_t n = (size_t)a->width * (size_t)a->height;
  double sum = 0.0, maxd = 0.0;
  for (size_t i = 0; i < n; i++) {
    double d = fabs(sw__luma(a, i) - sw__luma(b, i));
    sum += d * d;
    /* A NaN pixel makes the largest difference NaN: it is not hidden. */
    if (isnan(d) || d > maxd)
      maxd = d;
  }
  err->rmse = sqrt(sum / (double)n);
  err->psnr = err->rmse == 0.0 ? INFINITY : 20.0 * log10(1.0 / err->rmse);
  err->maxdiff = maxd;
  return 0;
}
