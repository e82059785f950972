/* clip.c: clip planes and the millimetre crop box (sw_clip.h). */
#include "sw_clip.h"

#include <math.h>
#include <string.h>

/* Where the volume's world frame puts millimetre 0: the world position of
 * sample (0, 0, 0) is -centre (SCENE.md "Volume"). */
static double
sw__centre_mm(const sw_volume *vol, int a)
{
  return (double)(vol->dims[a] - 1) / 2.0 * vol->spacing[a];
}

int
sw_clip_add_mm(sw_volume *vol, const double point[3], const double normal[3], sw_diag *diag)
{
  for (int a = 0; a < 3; a++)
    if (!isfinite(point[a]) || !isfinite(normal[a]))
      return sw_diag_set(diag, SW_EINVAL, "the point and the normal must be finite");
  double len = sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]);
  if (!(len > 0.0) || !isfinite(len))
    return sw_diag_set(diag, SW_EINVAL, "the normal (%g, %g, %g) has no direction", normal[0],
                       normal[1], normal[2]);
  if (vol->nclip >= SW_CLIP_MAX)
    return sw_diag_set(diag, SW_ERANGE, "at most %d clip planes", SW_CLIP_MAX);
  /* n . (x - P) >= 0 with x = p + centre (p the world position). */
  double c[4] = { 0.0, 0.0, 0.0, 0.0 };
  for (int a = 0; a < 3; a++) {
    c[a] = normal[a] / len;
    c[3] += c[a] * (sw__centre_mm(vol, a) - point[a]);
  }
  if (!isfinite(c[3]))
    return sw_diag_set(diag, SW_ERANGE, "the plane through (%g, %g, %g) lies too far away",
                       point[0], point[1], point[2]);
  memcpy(vol->clip[vol->nclip++], c, sizeof c);
  return 0;
}

int
sw_crop_mm_box(const sw_volume *vol, const double mm_lo[3], const double mm_hi[3], size_t lo[3],
               size_t hi[3], sw_diag *diag)
{
  for (int a = 0; a < 3; a++) {
    const char ax = "xyz"[a];
    double s = vol->spacing[a], top = (double)(vol->dims[a] - 1);
    if (!isfinite(mm_lo[a]) || !isfinite(mm_hi[a]) || mm_lo[a] > mm_hi[a])
      return sw_diag_set(diag, SW_EINVAL, "%c range %gmm:%gmm is not a range", ax, mm_lo[a],
                         mm_hi[a]);
    /* In voxels, snapped to a sample within rounding, so 0.3mm at 0.1mm
     * spacing is sample 3. */
    double x0 = mm_lo[a] / s, x1 = mm_hi[a] / s;
    const double eps = 1e-9;
    if (x0 < -eps || x1 > top + eps)
      return sw_diag_set(diag, SW_ERANGE, "%c range %gmm:%gmm is outside the volume's 0mm:%gmm",
                         ax, mm_lo[a], mm_hi[a], top * s);
    double i0 = ceil(x0 - eps), i1 = floor(x1 + eps);
    if (i0 < 0.0)
      i0 = 0.0;
    if (i1 > top)
      i1 = top;
    if (i0 > i1)
      return sw_diag_set(diag, SW_ERANGE, "%c range %gmm:%gmm holds no sample (spacing %gmm)",
                         ax, mm_lo[a], mm_hi[a], s);
    lo[a] = (size_t)i0;
    hi[a] = (size_t)i1;
  }
  return 0;
}

int
sw_clip_segment(const sw_volume *vol, const double p[3], const double d[3], double *t0,
                double *t1)
{
  for (int i = 0; i < vol->nclip; i++) {
    const double *c = vol->clip[i];
    double a = c[0] * d[0] + c[1] * d[1] + c[2] * d[2];
    double b = c[0] * p[0] + c[1] * p[1] + c[2] * p[2] + c[3];
    /* a t + b >= 0; a ray parallel to the plane is wholly in or out. */
    if (a == 0.0) {
      if (b < 0.0) {
        *t1 = *t0;
        return 0;
      }
    } else if (a > 0.0) {
      double t = -b / a;
      if (t > *t0)
        *t0 = t;
    } else {
      double t = -b / a;
      if (t < *t1)
        *t1 = t;
    }
  }
  return *t1 > *t0;
}

/* Solves the 3x3 system rows . x = rhs by Cramer's rule; 0 when singular. */
static int
sw__solve3(const double m[3][3], const double rhs[3], double x[3])
{
  double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
               m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
               m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  if (!(fabs(det) > 1e-12))
    return 0;
  for (int c = 0; c < 3; c++) {
    double t[3][3];
    for (int r = 0; r < 3; r++)
      for (int k = 0; k < 3; k++)
        t[r][k] = k == c ? rhs[r] : m[r][k];
    x[c] = (t[0][0] * (t[1][1] * t[2][2] - t[1][2] * t[2][1]) -
            t[0][1] * (t[1][0] * t[2][2] - t[1][2] * t[2][0]) +
            t[0][2] * (t[1][0] * t[2][1] - t[1][1] * t[2][0])) / det;
  }
  return 1;
}

int
sw_clip_cells(const sw_volume *vol, size_t lo[3], size_t hi[3])
{
  size_t nr[3];
  double bound[3], tol = 0.0;
  for (int a = 0; a < 3; a++) {
    nr[a] = vol->dims[a] > 1 ? vol->dims[a] : 2;
    bound[a] = vol->dims[a] > 1 ? (double)(vol->dims[a] - 1) * vol->spacing[a] / 2.0
                                : vol->spacing[a] / 2.0;
    tol += 1e-6 * bound[a];
    lo[a] = 0;
    hi[a] = nr[a] - 1;
  }
  if (vol->nclip == 0)
    return 1;
  /* The kept part of the box is a convex polytope: its bounding box is
   * that of its vertices, found among the points where three of its
   * planes (the box's six faces and the clip planes) meet.  A point within
   * tol (a millionth of the box) of every plane counts, so that rounding
   * in an ill-conditioned meeting point can only widen the box. */
  double pl[6 + SW_CLIP_MAX][4];
  int np = 0;
  for (int a = 0; a < 3; a++)
    for (int sgn = -1; sgn <= 1; sgn += 2) {
      for (int b = 0; b < 3; b++)
        pl[np][b] = b == a ? (double)sgn : 0.0;
      pl[np++][3] = bound[a];   /* sgn x_a + bound >= 0 */
    }
  for (int i = 0; i < vol->nclip; i++, np++)
    for (int b = 0; b < 4; b++)
      pl[np][b] = vol->clip[i][b];
  double mn[3] = { INFINITY, INFINITY, INFINITY }, mx[3] = { -INFINITY, -INFINITY, -INFINITY };
  for (int i = 0; i < np; i++)
    for (int j = i + 1; j < np; j++)
      for (int k = j + 1; k < np; k++) {
        const double m[3][3] = { { pl[i][0], pl[i][1], pl[i][2] },
                                 { pl[j][0], pl[j][1], pl[j][2] },
                                 { pl[k][0], pl[k][1], pl[k][2] } };
        const double rhs[3] = { -pl[i][3], -pl[j][3], -pl[k][3] };
        double x[3];
        if (!sw__solve3(m, rhs, x))
          continue;
        int in = 1;
        for (int q = 0; q < np && in; q++)
          in = pl[q][0] * x[0] + pl[q][1] * x[1] + pl[q][2] * x[2] + pl[q][3] >= -tol;
        if (!in)
          continue;
        for (int a = 0; a < 3; a++) {
          mn[a] = fmin(mn[a], x[a]);
          mx[a] = fmax(mx[a], x[a]);
        }
      }
  if (!(mn[0] <= mx[0]))
    return 0;
  for (int a = 0; a < 3; a++) {
    /* World to render index, then the cells either side, one more for
     * rounding; clamped to the grid. */
    double h = (double)(nr[a] - 1) / 2.0;
    double i0 = floor(mn[a] / vol->spacing[a] + h) - 1.0;
    double i1 = floor(mx[a] / vol->spacing[a] + h) + 1.0;
    lo[a] = i0 <= 0.0 ? 0 : (size_t)i0;
    hi[a] = i1 >= (double)(nr[a] - 1) ? nr[a] - 1 : (size_t)i1;
  }
  return 1;
}

int
sw_clip_index_planes(const sw_volume *vol, const int perm[3], double c[SW_CLIP_MAX][4])
{
  for (int p = 0; p < vol->nclip; p++) {
    /* World x_a = (index - (n_a - 1) / 2) * s_a, n_a the render grid's. */
    c[p][3] = vol->clip[p][3];
    for (int q = 0; q < 3; q++) {
      int a = perm[q];
      double n = vol->dims[a] > 1 ? (double)vol->dims[a] : 2.0;
      c[p][q] = vol->clip[p][a] * vol->spacing[a];
      c[p][3] -= c[p][q] * (n - 1.0) / 2.0;
    }
  }
  return vol->nclip;
}

int
sw_clip_row_cells(const double c[][4], int nclip, size_t j, size_t k, int depth, size_t *lo,
                  size_t *hi)
{
  double ilo = (double)*lo, ihi = (double)*hi;
  /* The cell around (i, j, k), one wider each way: i - 1 .. i + 2,
   * j - 1 .. j + 2, k - 1 .. k + depth. */
  const double j0 = (double)j - 1.0, j1 = (double)j + 2.0;
  const double k0 = (double)k - 1.0, k1 = (double)k + (double)depth;
  for (int p = 0; p < nclip; p++) {
    /* The plane's largest value over the cell's j and k. */
    double m = c[p][1] * (c[p][1] > 0.0 ? j1 : j0) + c[p][2] * (c[p][2] > 0.0 ? k1 : k0) +
               c[p][3];
    if (c[p][0] > 0.0)
      ilo = fmax(ilo, -m / c[p][0] - 2.0);   /* c0 (i + 2) + m >= 0 */
    else if (c[p][0] < 0.0)
      ihi = fmin(ihi, -m / c[p][0] + 1.0);   /* c0 (i - 1) + m >= 0 */
    else if (m < 0.0)
      return 0;
  }
  if (!(ilo <= ihi))
    return 0;
  *lo = (size_t)ceil(ilo);
  *hi = (size_t)floor(ihi);
  return *lo <= *hi;
}
