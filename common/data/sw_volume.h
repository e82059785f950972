/* sw_volume.h: a scalar volume in memory and the readers that fill one.
 *
 * Layout follows SCENE.md: sample (i, j, k) is at i + nx*(j + ny*k), stored in
 * the file's own scalar type (never widened), with world spacing per axis.
 * A volume is owned by whoever created it and released with sw_volume_free.
 *
 * Readers: NRRD (.nrrd attached, .nhdr detached; raw and gzip encodings),
 * MetaImage (.mhd + ElementDataFile, .mha; optional zlib CompressedData),
 * NIfTI-1/2 (sw_nifti.h), DICOM series (sw_dicom.h),
 * headerless raw files described by sw_volume_opts, and the built-in
 * procedural scene "phantom:N" (3D Shepp-Logan head at N^3).
 */
#ifndef SW_VOLUME_H
#define SW_VOLUME_H

#include <stddef.h>
#include <stdint.h>

#include "sw_error.h"

typedef enum {
  SW_TYPE_UNKNOWN = 0,
  SW_TYPE_UINT8,
  SW_TYPE_INT16,
  SW_TYPE_UINT16,
  SW_TYPE_FLOAT32,
  SW_TYPE_LAST
} sw_scalar_type;

/* The most clip planes a scene may have (sw_clip.h). */
#define SW_CLIP_MAX 6

typedef struct sw_volume {
  size_t dims[3];       /* nx, ny, nz, each >= 1 */
  double spacing[3];    /* sx, sy, sz, each > 0 and finite */
  sw_scalar_type type;
  size_t nvoxels;       /* nx*ny*nz, checked for overflow */
  void *data;           /* nvoxels samples of `type`, host byte order */
  double vmin, vmax;    /* smallest and largest sample, set by the readers */
  /* The patient frame (SCENE.md "Patient frame", sw_orient.h): set when the
   * file says how the volume lies, or the user declares it.  0 keeps the
   * index frame and SCENE.md's camera exactly. */
  int oriented;
  double dir[3][3];     /* dir[n]: unit direction of index axis n, LPS */
  double origin[3];     /* LPS millimetres of sample (0, 0, 0) */
  /* --up (sw_orient_set_up): the direction shown up, azimuth turning about
   * it; LPS when oriented, else the index frame's world axes. */
  int has_up;
  double up[3];
  /* A crop (sw_volume_crop): the box's centre in the whole volume's world
   * (index-frame axes) and the whole volume's diagonal, so that the camera
   * frames the whole scene with the rest cut away.  0: not cropped. */
  int cropped;
  double crop_centre[3];
  double crop_diag;
  /* Clip planes (sw_clip.h): the scene keeps only the points p (world
   * position in this volume's own index frame, SCENE.md "Volume") with
   * clip[i][0..2] . p + clip[i][3] >= 0 for every i < nclip (unit normals).
   * 0: no planes. */
  int nclip;
  double clip[SW_CLIP_MAX][4];
} sw_volume;

/* The spacings a scene may have.  Alpha is per world unit, so a spacing is
 * a voxel's size in the transfer function's units: a millionth to a million
 * keeps every derived quantity (box diagonal, slice step, shading gradients
 * in single precision) far from overflow and underflow.  The ratio of the
 * largest to the smallest spacing is bounded because the shear-warp
 * intermediate image has square pixels at the smallest spacing: each side
 * grows with the ratio, the work per frame with its square, while the final
 * image gains nothing.  100 is 45 times the most anisotropic shared scan
 * (headsq, 3.2 : 1.5) and beyond clinical CT and MR (0.5 mm pixels, 10 mm
 * slices is 20). */
#define SW_SPACING_MIN 1e-6
#define SW_SPACING_MAX 1e6
#define SW_SPACING_MAX_RATIO 100.0

/* Checks three spacings: each a normal number (no NaN, infinity, zero,
 * negative or subnormal value) in [SW_SPACING_MIN, SW_SPACING_MAX], and
 * largest / smallest <= SW_SPACING_MAX_RATIO.  SW_ERANGE with diag saying
 * what is wrong, without a prefix (callers name the file, line and field). */
int sw_spacing_check(const double spacing[3], sw_diag *diag);

/* Default cap on nx*ny*nz for the readers; raise it with opts.max_voxels. */
#define SW_VOLUME_DEFAULT_MAX_VOXELS ((uint64_t)1 << 30)

typedef struct sw_volume_opts {
  uint64_t max_voxels;       /* 0 means SW_VOLUME_DEFAULT_MAX_VOXELS */
  /* Headerless raw input (used when raw_dims[0] != 0): */
  size_t raw_dims[3];
  sw_scalar_type raw_type;
  double raw_spacing[3];     /* 0 means 1 */
  int raw_big_endian;        /* 0 little, 1 big */
} sw_volume_opts;

/* Bytes per sample of a type (0 for an invalid type). */
size_t sw_scalar_size(sw_scalar_type t);
/* "uint8", "int16", "uint16", "float32"; "unknown" otherwise. */
const char *sw_scalar_name(sw_scalar_type t);
/* Parses the names above (and NRRD/MetaImage synonyms are the parsers' job). */
sw_scalar_type sw_scalar_from_name(const char *name);

/* Allocates a zero-filled volume.  Checks the voxel-count product for overflow. */
int sw_volume_create(sw_volume **out, size_t nx, size_t ny, size_t nz,
                     sw_scalar_type type, sw_diag *diag);
void sw_volume_free(sw_volume *vol);   /* accepts NULL */

/* The sub-volume of the samples lo[a]..hi[a] (inclusive, lo <= hi < dims)
 * of vol, in a new volume that keeps vol's frame and spacing and is placed
 * where those samples lie in vol (cropped, crop_centre, crop_diag), so every
 * renderer shows vol with everything outside the box cut away.  Cropping a
 * cropped volume keeps the first placement; vol's clip planes are kept,
 * moved into the crop's frame. */
int sw_volume_crop(sw_volume **out, const sw_volume *vol, const size_t lo[3],
                   const size_t hi[3], sw_diag *diag);

/* Sample at linear index idx as a double. */
double sw_volume_get(const sw_volume *vol, size_t idx);
/* Sample (i, j, k), no bounds checks. */
static inline size_t
sw_volume_index(const sw_volume *vol, size_t i, size_t j, size_t k)
{
  return i + vol->dims[0] * (j + vol->dims[1] * k);
}

/* Recomputes vmin/vmax.  For float32 volumes a NaN or infinite sample is an
 * error (SW_ERANGE naming the voxel): the scene has no meaning for it. */
int sw_volume_update_range(sw_volume *vol, sw_diag *diag);
/* The same, naming the file (or what the volume is) in its message. */
int sw_volume_update_range_as(sw_volume *vol, const char *name, sw_diag *diag);

/* Loads `spec`: "phantom:N", or a path whose extension picks the reader
 * (.nrrd/.nhdr, .mhd/.mha, .nii/.nii.gz), a folder (a DICOM series), one
 * .dcm file or several paths separated by commas (a DICOM series), or any
 * path read as raw when opts->raw_dims[0] is set.  opts may be NULL. */
int sw_volume_load(sw_volume **out, const char *spec,
                   const sw_volume_opts *opts, sw_diag *diag);

/* The individual readers, also used by the fuzz targets. */
int sw_volume_read_nrrd(sw_volume **out, const char *path,
                        const sw_volume_opts *opts, sw_diag *diag);
int sw_volume_read_metaimage(sw_volume **out, const char *path,
                             const sw_volume_opts *opts, sw_diag *diag);
int sw_volume_read_raw(sw_volume **out, const char *path,
                       const sw_volume_opts *opts, sw_diag *diag);
/* 3D Shepp-Logan head phantom (the Kak-Slaney ellipsoids, values scaled to
 * uint8 0..255 so the presets apply), n^3 samples, unit spacing. */
int sw_volume_phantom(sw_volume **out, size_t n, sw_diag *diag);

#endif
