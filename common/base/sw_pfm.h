/* sw_pfm.h: images as PFM (pfm.c): little-endian floats, rows bottom to
 * top as PFM defines; reading checks every size and value. */
#ifndef SW_PFM_H
#define SW_PFM_H

#include "sw_image.h"

int sw_pfm_write(const sw_image *img, const char *path, sw_diag *diag);
/* *out is created (owned by the caller) or NULL on failure. */
int sw_pfm_read(sw_image **out, const char *path, sw_diag *diag);

#endif
