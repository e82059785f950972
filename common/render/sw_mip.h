/* sw_mip.h: maximum and minimum intensity projection in the shear-warp
 * renderer (SCENE.md, "Projection modes").
 *
 * A MIP (MinIP) frame resamples every slice bilinearly at the intermediate
 * pixels, exactly where the compositing loop samples, and keeps per pixel
 * the largest (smallest) code; the transfer function is applied once, to
 * that code, at the end (alpha(s) * colour(s) with the function's own alpha,
 * no opacity correction), and the existing warp makes the final image.
 * Since the pixel depends only on the extreme code, no cell can be skipped
 * for being transparent: the encoding of a MIP view stores every cell
 * (sw_mip_encoding_build), and the loop skips only what provably cannot
 * change a pixel (a tile of pixels whose smallest current maximum is already
 * at least every code the samples could interpolate).
 *
 * Partial images (cluster methods m1 and m2) carry, beside each pixel's
 * colour, its extreme code (SW_MIP_NONE where no sample fell), and combine
 * by choosing the pixel with the larger (smaller) code: max is exact, so
 * any split of the slices or rows gives the serial image bit for bit.
 */
#ifndef SW_MIP_H
#define SW_MIP_H

#include <stddef.h>

#include "sw_classify.h"
#include "sw_composite.h"
#include "sw_error.h"
#include "sw_volume.h"

/* The projection modes.  Composite (SCENE.md's emission and absorption) is
 * 0, so zeroed options keep every existing image. */
typedef enum sw_mode {
  SW_MODE_COMPOSITE = 0,
  SW_MODE_MIP,
  SW_MODE_MINIP,
  SW_MODE_LAST
} sw_mode;

/* "composite", "mip", "minip" (NULL for another value). */
const char *sw_mode_name(int mode);
/* The mode named s: 0 and *out, or SW_EINVAL with diag naming the choices. */
int sw_mode_parse(const char *s, int *out, sw_diag *diag);

/* A pixel's code where no sample fell (its ray misses the box). */
#define SW_MIP_NONE (-1.0f)

/* The encoding of `axis` with every cell stored (one run per row), at depth
 * 1 or 2, without gradients; cache as for sw_encoding_build_mt.  Free it
 * with sw_encoding_free. */
int sw_mip_encoding_build(sw_encoding **out, const sw_volume *vol, const sw_classifier *c,
                          int axis, int depth, int threads, sw_encode_cache *cache,
                          sw_diag *diag);

/* The table the loop classifies codes with: per bin (alpha, alpha *
 * colour...), the transfer function's own alpha; bins * (1 + channels)
 * floats, in the layout of sw_classifier_tables. */
void sw_mip_table(const sw_classifier *c, float *tab);

/* sw_composite_rows for job->mode MIP or MinIP (job->tab_full is
 * sw_mip_table's): scanlines [v0, v1) into inter (colour), and into alpha,
 * when not NULL, each pixel's extreme code or SW_MIP_NONE.  Honours the
 * job's layer and row ranges.  st->run_pixels counts the pixels of the runs
 * visited, st->samples those resampled (the rest were provably unable to
 * change their pixel). */
void sw_mip_rows(const sw_composite_job *job, int v0, int v1, float *inter, float *alpha,
                 sw_composite_scratch *scratch, sw_composite_stats *st);

/* Combines two partial images of npix pixels (channels colours and a code
 * each, separately): dst gets, pixel by pixel, the one whose code is larger
 * (MIP) or smaller (MinIP), a missing code losing; on a tie the first.  dst
 * may be either input. */
void sw_mip_select(int mode, float *dst_c, float *dst_k, const float *a_c, const float *a_k,
                   const float *b_c, const float *b_k, size_t npix, int channels);

/* The same for a partial image packed as (colours, code) per pixel, chosen
 * against the image (dst_c, dst_k) in place. */
void sw_mip_select_packed(int mode, float *dst_c, float *dst_k, const float *packed,
                          size_t npix, int channels);

#endif
