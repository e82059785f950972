/* sw_band.h: which pixels of the final image a sheared strip owns, so that
 * a cluster worker can warp its own band of the final image (issue 12).
 *
 * A final pixel's bilinear footprint starts on intermediate row r (the
 * floor of its v, clamped as warp.c clamps it) and reads rows r and r + 1.
 * A strip of scanlines [v0, v1) of an image of H rows holds both rows for
 * every r in [v0, v1 - 2]; the first strip also for r = -1 and the last
 * for r = H - 1 (the other row lies outside, where the scene is empty).
 * Those pixels are the strip's band: its worker warps them with
 * sw_warp_rows_reading, exactly as the serial warp does.  The rows
 * r = v0 - 1 and r = v1 - 1 are seams between two strips, which the
 * coordinator warps from the strips' border rows; pixels whose r is below
 * -1 or above H - 1 read nothing (zeros).  Along a final row r is monotone
 * in x, so a band is one run of pixels per final row.
 *
 * Nothing here allocates; the functions are pure.
 */
#ifndef SW_BAND_H
#define SW_BAND_H

#include "sw_factor.h"

/* The first rows [*lo, *hi] whose pixels the strip [v0, v1) of an image of
 * H scanlines warps itself (empty, *lo > *hi, for a one-row inner strip). */
void sw_band_rows(int v0, int v1, int H, long *lo, long *hi);

/* The run [*a, *b) of pixels of final row py (of a final image `width`
 * pixels wide) whose footprint starts on a row in [lo, hi]: the very pixels
 * sw_warp_rows_reading(f, ..., py, py + 1, lo, hi) writes.  *a == *b when
 * none. */
void sw_band_span(const sw_factor *f, int width, int py, long lo, long hi, int *a, int *b);

#endif
