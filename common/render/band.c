/* band.c: the pixels of the final image a sheared strip owns (sw_band.h).
 *
 * sw_band_span must name exactly the pixels sw_warp_rows_reading writes,
 * so it asks warp.c for them (sw_warp_run) rather than restating the
 * per-pixel formula; tests/test_band.c holds the bands to the warp's own
 * pixels and values on many views.
 */
#include "sw_band.h"
#include "sw_warp.h"

void
sw_band_rows(int v0, int v1, int H, long *lo, long *hi)
{
  *lo = v0 == 0 ? -1 : v0;
  *hi = v1 == H ? (long)H - 1 : (long)v1 - 2;
}

void
sw_band_span(const sw_factor *f, int width, int py, long lo, long hi, int *a, int *b)
{
  sw_warp_run(f, width, py, lo, hi, a, b);
}
