/* sw_clip.h: clip planes and the crop box in millimetres (issue 14).
 *
 * The user gives both in the volume's own millimetres: x = i * sx, y = j * sy,
 * z = k * sz from sample (0, 0, 0), along the index axes, whatever frame the
 * volume is shown in.  A crop box in millimetres becomes the voxel box of
 * exactly the samples inside it (sw_crop_mm_box), which sw_volume_crop then
 * cuts out.  A clip plane (a point and a normal) keeps the closed half-space
 * the normal points into; sw_clip_add_mm turns it into the volume's world
 * frame and keeps it in vol->clip (sw_volume.h), where every renderer, the
 * reference cache and the cluster's SCENE find it.
 *
 * What the renderers do with the planes (README "Clinical scans"): the
 * reference ray caster integrates over the part of each ray inside every kept
 * half-space exactly (sw_clip_segment); the shear-warp renderer keeps a
 * sample iff its sample point lies in every kept half-space, and encodes only
 * the cells a kept sample can reach (sw_clip_cells, sw_clip_row_cells).
 */
#ifndef SW_CLIP_H
#define SW_CLIP_H

#include <stddef.h>

#include "sw_error.h"
#include "sw_volume.h"

/* Adds the plane through `point` with `normal` (volume millimetres, as
 * above) to vol: it keeps the points x with normal . (x - point) >= 0.
 * SW_EINVAL for a non-finite number or a zero normal, SW_ERANGE past
 * SW_CLIP_MAX planes; messages without prefix (the caller names the
 * option). */
int sw_clip_add_mm(sw_volume *vol, const double point[3], const double normal[3],
                   sw_diag *diag);

/* The voxel box lo..hi (inclusive) of the samples whose millimetre position
 * (index * spacing) lies in [mm_lo[a], mm_hi[a]] on every axis a, positions
 * within 1e-9 of a voxel of a bound counting as on it.  SW_ERANGE when a
 * bound lies outside the volume's extent [0, (n - 1) * s] (the message gives
 * it) or the box holds no sample; SW_EINVAL when a bound is not finite or
 * lo > hi.  No prefix in the messages. */
int sw_crop_mm_box(const sw_volume *vol, const double mm_lo[3], const double mm_hi[3],
                   size_t lo[3], size_t hi[3], sw_diag *diag);

/* Cuts the ray segment [*t0, *t1] of p + t d (world, vol's frame) to the
 * kept half-spaces of vol's planes; returns 0 when nothing of it is kept
 * (then *t1 <= *t0), else 1. */
int sw_clip_segment(const sw_volume *vol, const double p[3], const double d[3], double *t0,
                    double *t1);

/* The render-grid box (sw_factor.h: a single-sample axis counts as 2) of
 * the samples and cells that a kept sample can use: on axis a, index
 * lo[a]..hi[a] (inclusive) of slices, rows and cells, with a cell's margin
 * for rounding.  Every cell that meets the kept part of the volume's box
 * is inside.  Returns 0 when nothing of the box is kept (lo, hi unset),
 * else 1; without planes, the whole grid. */
int sw_clip_cells(const sw_volume *vol, size_t lo[3], size_t hi[3]);

/* The planes in the render grid's index along axes perm (an encoding's
 * (i, j, k), sw_classify.h): a point is kept iff c[p][0] i + c[p][1] j +
 * c[p][2] k + c[p][3] >= 0 for every p.  Returns vol->nclip. */
int sw_clip_index_planes(const sw_volume *vol, const int perm[3], double c[SW_CLIP_MAX][4]);

/* Narrows the cells [*lo, *hi] of cell row j in layer k (depth 1: slice
 * k; 2: the slab from k to k + 1) to those that may hold a kept sample,
 * from planes c (sw_clip_index_planes): a cell is left out only when the
 * cell around it, one wider each way (rounding), lies wholly outside some
 * plane.  0 when no cell is left. */
int sw_clip_row_cells(const double c[][4], int nclip, size_t j, size_t k, int depth,
                      size_t *lo, size_t *hi);

#endif
