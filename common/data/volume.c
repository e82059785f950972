/* volume.c: the volume object and its scalar types (sw_volume.h): create,
 * free, sample, value range, the spacing bound.  The readers are above it
 * (reader.c and the formats), the loader by file name above them (load.c). */
#include "sw_volume.h"

#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

size_t
sw_scalar_size(sw_scalar_type t)
{
  switch (t) {
  case SW_TYPE_UINT8: return 1;
  case SW_TYPE_INT16: return 2;
  case SW_TYPE_UINT16: return 2;
  case SW_TYPE_FLOAT32: return 4;
  default: return 0;
  }
}

const char *
sw_scalar_name(sw_scalar_type t)
{
  switch (t) {
  case SW_TYPE_UINT8: return "uint8";
  case SW_TYPE_INT16: return "int16";
  case SW_TYPE_UINT16: return "uint16";
  case SW_TYPE_FLOAT32: return "float32";
  default: return "unknown";
  }
}

sw_scalar_type
sw_scalar_from_name(const char *name)
{
  if (name == NULL)
    return SW_TYPE_UNKNOWN;
  for (int t = SW_TYPE_UNKNOWN + 1; t < SW_TYPE_LAST; t++)
    if (strcasecmp(name, sw_scalar_name((sw_scalar_type)t)) == 0)
      return (sw_scalar_type)t;
  return SW_TYPE_UNKNOWN;
}

int
sw_volume_create(sw_volume **out, size_t nx, size_t ny, size_t nz,
                 sw_scalar_type type, sw_diag *diag)
{
  size_t n, bytes;
  *out = NULL;
  if (sw_scalar_size(type) == 0)
    return sw_diag_set(diag, SW_EINVAL, "volume: invalid scalar type %d",
                       (int)type);
  if (nx == 0 || ny == 0 || nz == 0)
    return sw_diag_set(diag, SW_EINVAL,
                       "volume: dimensions %zux%zux%zu must all be >= 1",
                       nx, ny, nz);
  if (sw_size_mul(&n, nx, ny) != 0 || sw_size_mul(&n, n, nz) != 0 ||
      sw_size_mul(&bytes, n, sw_scalar_size(type)) != 0)
    return sw_diag_set(diag, SW_ETOOBIG,
                       "volume: %zux%zux%zu samples overflow the address space",
                       nx, ny, nz);
  sw_volume *v = calloc(1, sizeof *v);
  if (v == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "volume: out of memory");
  v->data = calloc(n, sw_scalar_size(type));
  if (v->data == NULL) {
    free(v);
    return sw_diag_set(diag, SW_ENOMEM,
                       "volume: out of memory for %zu bytes of samples", bytes);
  }
  v->dims[0] = nx;
  v->dims[1] = ny;
  v->dims[2] = nz;
  v->spacing[0] = v->spacing[1] = v->spacing[2] = 1.0;
  v->type = type;
  v->nvoxels = n;
  v->vmin = v->vmax = 0.0;
  *out = v;
  return 0;
}

void
sw_volume_free(sw_volume *vol)
{
  if (vol == NULL)
    return;
  free(vol->data);
  free(vol);
}

int
sw_volume_crop(sw_volume **out, const sw_volume *vol, const size_t lo[3], const size_t hi[3],
               sw_diag *diag)
{
  *out = NULL;
  for (int a = 0; a < 3; a++)
    if (lo[a] > hi[a] || hi[a] >= vol->dims[a])
      return sw_diag_set(diag, SW_ERANGE, "crop: %c range %zu:%zu is outside 0:%zu or empty",
                         "xyz"[a], lo[a], hi[a], vol->dims[a] - 1);
  sw_volume *v = NULL;
  int err = sw_volume_create(&v, hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1,
                             vol->type, diag);
  if (err != 0)
    return err;
  size_t es = sw_scalar_size(vol->type), row = v->dims[0] * es;
  for (size_t k = 0; k < v->dims[2]; k++)
    for (size_t j = 0; j < v->dims[1]; j++)
      memcpy((char *)v->data + sw_volume_index(v, 0, j, k) * es,
             (const char *)vol->data + sw_volume_index(vol, lo[0], lo[1] + j, lo[2] + k) * es, row);
  memcpy(v->spacing, vol->spacing, sizeof v->spacing);
  v->oriented = vol->oriented;
  memcpy(v->dir, vol->dir, sizeof v->dir);
  memcpy(v->origin, vol->origin, sizeof v->origin);
  v->has_up = vol->has_up;
  memcpy(v->up, vol->up, sizeof v->up);
  v->cropped = 1;
  double d2 = 0.0;
  for (int a = 0; a < 3; a++) {
    /* Relative to the whole volume's centre (a crop of a crop adds up). */
    double base = vol->cropped ? vol->crop_centre[a] : 0.0;
    v->crop_centre[a] = base + ((double)(lo[a] + hi[a]) - (double)(vol->dims[a] - 1)) / 2.0 *
                               vol->spacing[a];
    double m = vol->dims[a] > 1 ? (double)(vol->dims[a] - 1) : 1.0;
    d2 += (m * vol->spacing[a]) * (m * vol->spacing[a]);
  }
  v->crop_diag = vol->cropped ? vol->crop_diag : sqrt(d2);
  /* The planes, in the crop's frame: its centre lies at off in vol's. */
  v->nclip = vol->nclip;
  for (int i = 0; i < vol->nclip; i++) {
    double dd = vol->clip[i][3];
    for (int a = 0; a < 3; a++) {
      double off = ((double)(lo[a] + hi[a]) - (double)(vol->dims[a] - 1)) / 2.0 * vol->spacing[a];
      v->clip[i][a] = vol->clip[i][a];
      dd += vol->clip[i][a] * off;
    }
    v->clip[i][3] = dd;
  }
  if ((err = sw_volume_update_range_as(v, "crop", diag)) != 0) {
    sw_volume_free(v);
    return err;
  }
  *out = v;
  return 0;
}

double
sw_volume_get(const sw_volume *vol, size_t idx)
{
  switch (vol->type) {
  case SW_TYPE_UINT8: return ((const uint8_t *)vol->data)[idx];
  case SW_TYPE_INT16: return ((const int16_t *)vol->data)[idx];
  case SW_TYPE_UINT16: return ((const uint16_t *)vol->data)[idx];
  case SW_TYPE_FLOAT32: return ((const float *)vol->data)[idx];
  default: return 0.0;
  }
}

/* Min and max of n samples of an integer type, in one pass. */
#define SW__RANGE_INT(ctype)                                                  \
  do {                                                                        \
    const ctype *p = vol->data;                                               \
    ctype lo = p[0], hi = p[0];                                               \
    for (size_t i = 1; i < vol->nvoxels; i++) {                               \
      if (p[i] < lo) lo = p[i];                                               \
      if (p[i] > hi) hi = p[i];                                               \
    }                                                                         \
    vol->vmin = lo;                                                           \
    vol->vmax = hi;                                                           \
  } while (0)

int
sw_volume_update_range_as(sw_volume *vol, const char *path, sw_diag *d)
{
  if (vol == NULL || vol->data == NULL || vol->nvoxels == 0)
    return sw_diag_set(d, SW_EINVAL, "%s: empty volume", path);
  switch (vol->type) {
  case SW_TYPE_UINT8: SW__RANGE_INT(uint8_t); break;
  case SW_TYPE_INT16: SW__RANGE_INT(int16_t); break;
  case SW_TYPE_UINT16: SW__RANGE_INT(uint16_t); break;
  case SW_TYPE_FLOAT32: {
    const float *p = vol->data;
    float lo = INFINITY, hi = -INFINITY;
    for (size_t i = 0; i < vol->nvoxels; i++) {
      if (!isfinite(p[i])) {
        size_t nx = vol->dims[0], ny = vol->dims[1];
        return sw_diag_set(d, SW_ERANGE,
                           "%s: voxel (%zu, %zu, %zu) is %s; float volumes "
                           "must hold finite values only", path, i % nx,
                           (i / nx) % ny, i / nx / ny,
                           isnan(p[i]) ? "NaN" : "infinite");
      }
      if (p[i] < lo) lo = p[i];
      if (p[i] > hi) hi = p[i];
    }
    vol->vmin = lo;
    vol->vmax = hi;
    break;
  }
  default:
    return sw_diag_set(d, SW_EINVAL, "%s: invalid scalar type %d", path,
                       (int)vol->type);
  }
  return 0;
}

int
sw_volume_update_range(sw_volume *vol, sw_diag *diag)
{
  return sw_volume_update_range_as(vol, "volume", diag);
}

int
sw_spacing_check(const double spacing[3], sw_diag *diag)
{
  for (int a = 0; a < 3; a++) {
    double s = spacing[a];
    /* isnormal: NaN, infinities, zero and subnormals are not spacings. */
    if (!isnormal(s) || s < 0.0)
      return sw_diag_set(diag, SW_ERANGE, "spacing %g of axis %c must be a positive, finite, "
                         "normal number", s, "xyz"[a]);
    if (s < SW_SPACING_MIN || s > SW_SPACING_MAX)
      return sw_diag_set(diag, SW_ERANGE, "spacing %g of axis %c is outside [%g, %g]", s,
                         "xyz"[a], SW_SPACING_MIN, SW_SPACING_MAX);
  }
  double lo = fmin(spacing[0], fmin(spacing[1], spacing[2]));
  double hi = fmax(spacing[0], fmax(spacing[1], spacing[2]));
  /* A hair of slack, so that 1e-6 : 1e-4 is 100 whatever the rounding. */
  if (hi / lo > SW_SPACING_MAX_RATIO * (1.0 + 1e-12))
    return sw_diag_set(diag, SW_ERANGE, "spacings %g %g %g: largest / smallest is %g, more "
                       "than %g (anisotropy this strong is not supported; resample the "
                       "volume)", spacing[0], spacing[1], spacing[2], hi / lo,
                       SW_SPACING_MAX_RATIO);
  return 0;
}

