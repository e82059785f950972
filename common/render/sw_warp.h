/* sw_warp.h: what of the 2D warp (warp.c) serves scheduling it.
 *
 * The warp itself, sw_warp_rows and sw_warp_rows_reading, is declared with
 * the compositing in sw_composite.h.  This adds what a pool needs to warp
 * final rows while the intermediate image is still being composited: the
 * intermediate rows a range of final rows reads; and what a cluster worker
 * needs to warp its own band: the pixels of a final row that read a range
 * of rows.
 */
#ifndef SW_WARP_H
#define SW_WARP_H

#include "sw_composite.h"

/* Intermediate rows [*lo, *hi] hold every row that sw_warp_rows reads for
 * final rows [y0, y1) of an image width pixels wide (within [0,
 * f->height - 1]; *lo > *hi when they read none).  Exact for the clamped
 * coordinates the warp uses, NaN and infinite ones included. */
void sw_warp_rows_needed(const sw_factor *f, int width, int y0, int y1, long *lo, long *hi);

/* The run [*a, *b) of pixels of final row py (of a final image width
 * pixels wide) whose bilinear footprint starts on an intermediate row in
 * [lo, hi]: exactly the pixels sw_warp_rows_reading writes on that row
 * (*a == *b when none).  Along a row that first row is monotonic in px, so
 * they are one run; the cluster's bands (sw_band.h) are such runs. */
void sw_warp_run(const sw_factor *f, int width, int py, long lo, long hi, int *a, int *b);

#endif
