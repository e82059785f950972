/* factor.c: view -> principal axis, shear, intermediate image and warp. */
#include "sw_factor.h"

#include <math.h>


void
sw_factor_view(sw_factor *f, const sw_camera *cam, const size_t dims[3],
               const double spacing[3], double supersample)
{
  if (!(supersample >= 1.0))
    supersample = 1.0;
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
  int size[2];
  for (int a = 0; a < 2; a++) {
    f->scale[a] = supersample * spacing[f->perm[a]] / smin;
    /* i - k*sh over the box; pixel 0 sits one margin pixel before its min. */
    double lo = fmin(0.0, -span_k * f->sh[a]);
    double hi = (double)(f->n[a] - 1) + fmax(0.0, -span_k * f->sh[a]);
    f->org[a] = lo - 1.0 / f->scale[a];
    size[a] = (int)ceil((hi - lo) * f->scale[a] - SW_FACTOR_SNAP) + 3;
  }
  f->width = size[0];
  f->height = size[1];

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
}

void
sw_factor_slice(const sw_factor *f, size_t k, sw_slice_place *p)
{
  for (int a = 0; a < 2; a++) {
    p->o[a] = f->org[a] + (double)k * f->sh[a];
    p->inv[a] = 1.0 / f->scale[a];
  }
}
