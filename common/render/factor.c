/* factor.c: view -> principal axis, shear, intermediate image and warp. */
#include "sw_factor.h"

#include <math.h>


int
sw_factor_view(sw_factor *f, const sw_camera *cam, const size_t dims[3],
               const double spacing[3], double supersample, sw_diag *diag)
{
  if (!(supersample >= 1.0))
    supersample = 1.0;
  if (supersample > SW_FACTOR_MAX_SUPERSAMPLE)
    return sw_diag_set(diag, SW_ERANGE, "factor: supersample %g is more than %g", supersample,
                       SW_FACTOR_MAX_SUPERSAMPLE);
  double di[3];
  for (int a = 0; a < 3; a++)
    di[a] = cam->d[a] / spacing[a];
  int k = 0;
  for (int a = 1; a < 3; a++)
    if (fabs(di[a]) > fabs(di[k]))
      k = a;
  /* Cyclic order keeps (i, j, k) right-handed. */
  f->axis = k;
  f->perm[0] = (k + 1) % 3;
  f->perm[1] = (k + 2) % 3;
  f->perm[2] = k;
  for (int a = 0; a < 3; a++)
    f->n[a] = dims[f->perm[a]] > 1 ? dims[f->perm[a]] : 2;
  for (int a = 0; a < 3; a++)
    f->eye[a] = cam->c[a];

  double dk = di[k];
  f->sh[0] = di[f->perm[0]] / dk;
  f->sh[1] = di[f->perm[1]] / dk;
  f->k_step = dk > 0 ? 1 : -1;
  f->delta = spacing[k] / fabs(cam->d[k]);

  double span_k = (double)(f->n[2] - 1);
  double smin = fmin(spacing[0], fmin(spacing[1], spacing[2]));
  double size[2];
  for (int a = 0; a < 2; a++) {
    f->scale[a] = supersample * spacing[f->perm[a]] / smin;
    /* i - k*sh over the box; pixel 0 sits one margin pixel before its min. */
    double lo = fmin(0.0, -span_k * f->sh[a]);
    double hi = (double)(f->n[a] - 1) + fmax(0.0, -span_k * f->sh[a]);
    f->org[a] = lo - 1.0 / f->scale[a];
    size[a] = ceil((hi - lo) * f->scale[a] - SW_FACTOR_SNAP) + 3.0;
  }
  /* Checked as doubles, before anything becomes an int (NaN fails too). */
  if (!(size[0] * size[1] <= SW_FACTOR_MAX_PIXELS))
    return sw_diag_set(diag, SW_ETOOBIG,
                       "factor: the view needs a %.0fx%.0f intermediate image, more than %.0f "
                       "pixels (the volume's size, spacing ratio and supersampling set it)",
                       size[0], size[1], SW_FACTOR_MAX_PIXELS);
  f->width = (int)size[0];
  f->height = (int)size[1];

  /* Warp: final-image point -> world ray origin -> render index -> slice 0. */
  for (int row = 0; row < 3; row++) {
    double x = row == 1 ? 1.0 : 0.0, y = row == 2 ? 1.0 : 0.0;
    double p[3], q[3];
    sw_camera_ray_origin(cam, x, y, p);
    for (int a = 0; a < 3; a++) {
      int w = f->perm[a];
      q[a] = p[w] / spacing[w] + ((double)f->n[a] - 1.0) / 2.0;
    }
    double uv[2];
    for (int a = 0; a < 2; a++)
      uv[a] = (q[a] - q[2] * f->sh[a] - f->org[a]) * f->scale[a];
    for (int a = 0; a < 2; a++) {
      if (row == 0)
        f->warp[a][2] = uv[a];
      else
        f->warp[a][row - 1] = uv[a];
    }
  }
  for (int a = 0; a < 2; a++) {
    f->warp[a][0] -= f->warp[a][2];
    f->warp[a][1] -= f->warp[a][2];
  }
  return 0;
}

void
sw_factor_slice(const sw_factor *f, size_t k, sw_slice_place *p)
{
  for (int a = 0; a < 2; a++) {
    p->o[a] = f->org[a] + (double)k * f->sh[a];
    p->inv[a] = 1.0 / f->scale[a];
  }
}
