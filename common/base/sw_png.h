/* sw_png.h: writing an image as PNG (png.c).
 *
 * 8-bit gray or RGB, or 16-bit gray; zlib-compressed, CRCs from zlib's
 * crc32.  Values are clamped to [0, 1] and rounded to nearest.
 */
#ifndef SW_PNG_H
#define SW_PNG_H

#include "sw_image.h"

/* bits is 8 (gray or RGB) or 16 (gray only). */
int sw_png_write(const sw_image *img, const char *path, int bits, sw_diag *diag);

#endif
