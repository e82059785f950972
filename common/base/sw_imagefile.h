/* sw_imagefile.h: an image to the file its name asks for (imagefile.c). */
#ifndef SW_IMAGEFILE_H
#define SW_IMAGEFILE_H

#include "sw_image.h"
#include "sw_pfm.h"
#include "sw_png.h"

/* Picks the writer from the extension (.png or .pfm, any case).  bits is
 * the PNG depth, 8 or 16; a colour image is written with 8 whatever it says
 * (16 bits are for gray only), and a PFM ignores it. */
int sw_imagefile_write(const sw_image *img, const char *path, int bits, sw_diag *diag);

#endif
