/* sw_factor.h: the shear-warp factorization of a view (Lacroute & Levoy).
 *
 * The view's rays, taken in the volume's index space, are made parallel to
 * the principal axis k (the axis of the largest index-space ray component) by
 * shearing slice k by k*(sh_i, sh_j).  Each slice then projects onto the
 * intermediate image by a pure translation, so resampling a slice needs one
 * pair of bilinear weights for the whole slice; a 2D affine warp maps the
 * intermediate image onto the final one.
 *
 * The intermediate image may be finer than the voxel grid: scale[a]
 * intermediate pixels per voxel along i and j.  By default the scale makes
 * intermediate pixels square in world units (a 1:1:2 CT seen from the side
 * gets two pixels per voxel along z), times a quality factor.
 *
 * Index space here is the "render grid": an axis with a single sample is
 * treated as two equal samples half a spacing either side of it, which is
 * exactly SCENE.md's slab one spacing thick under trilinear reconstruction.
 */
#ifndef SW_FACTOR_H
#define SW_FACTOR_H

#include <stddef.h>

#include "sw_camera.h"

typedef struct sw_factor {
  int axis;          /* principal axis k: 0 x, 1 y, 2 z */
  int perm[3];       /* world axes of (i, j, k): i runs along intermediate scanlines */
  size_t n[3];       /* render-grid sizes along i, j, k (each >= 2) */
  double sh[2];      /* shear per slice along i and j: d_i/d_k, d_j/d_k in index space */
  double scale[2];   /* intermediate pixels per voxel along i and j (>= 1) */
  double org[2];     /* index i (j) seen by intermediate pixel 0 in slice k = 0 */
  int width, height; /* intermediate image size, with a one-pixel empty margin */
  int k_step;        /* +1: slice 0 is nearest the eye; -1: slice n_k-1 is */
  double delta;      /* world length of the ray between two slices */
  double warp[2][3]; /* (u, v) = warp * (x, y, 1), x and y continuous final-image coordinates */
  double eye[3];     /* c, toward the eye, world space (for shading) */
} sw_factor;

/* The largest intermediate image, in pixels: 16384^2, a 1024^3 volume at
 * supersample 8 (the command line's largest).  Its size follows the volume,
 * the spacing ratio and the supersampling, not the final image, so it is
 * bounded on its own. */
#define SW_FACTOR_MAX_PIXELS ((double)(1 << 28))
#define SW_FACTOR_MAX_SUPERSAMPLE 16.0

/* Factors cam's view of a volume with these dims and spacing (cam from
 * sw_camera_setup, which checked them); supersample (1 by default, at most
 * SW_FACTOR_MAX_SUPERSAMPLE) multiplies the intermediate image's resolution.
 * 0, or SW_ERANGE / SW_ETOOBIG with diag saying why (an intermediate image
 * over SW_FACTOR_MAX_PIXELS); *f is then unusable. */
int sw_factor_view(sw_factor *f, const sw_camera *cam, const size_t dims[3],
                   const double spacing[3], double supersample, sw_diag *diag);

/* Slice k's placement: intermediate pixel (u, v) sees index
 * (u * inv[0] + o[0], v * inv[1] + o[1]) of that slice. */
typedef struct sw_slice_place {
  double o[2];
  double inv[2];
} sw_slice_place;

void sw_factor_slice(const sw_factor *f, size_t k, sw_slice_place *p);

/* Snap tolerance, in voxels: a position within it of a sample is that
 * sample, so axis-aligned and 45-degree views hit voxels exactly and a ray
 * along a face counts as inside (SCENE.md's box is closed). */
#define SW_FACTOR_SNAP 1e-6

#endif
