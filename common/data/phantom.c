/* phantom.c: the built-in "phantom:N" scene, a 3D Shepp-Logan head.
 *
 * The ellipsoids are the 3-D extension of Kak & Slaney's Shepp-Logan head
 * (Kak and Slaney, "Principles of Computerized Tomographic Imaging", 1988,
 * ch. 3) with the higher-contrast intensities of Toft ("The Radon Transform:
 * Theory and Implementation", 1996, pp. 199-200), as tabulated by the widely
 * used MATLAB phantom3d ("Modified Shepp-Logan", M. Schabel, MATLAB Central
 * File Exchange 9416).  Its geometry convention is kept too: a point p lies in
 * ellipsoid e when the rotated point A*p, minus the centre, is inside the
 * axis-aligned ellipsoid with semi-axes (a, b, c), where A is the z-x-z
 * Euler rotation of (phi, theta, psi).  (For the unrotated ellipsoids the
 * test is evaluated per row as (x-x0)^2/a^2 <= 1 - (y-y0)^2/b^2 -
 * (z-z0)^2/c^2, which is the same inequality.)
 *
 * Sample (i, j, k) of an N^3 grid is evaluated at the voxel centre
 * x = (2i - (N-1)) / (N-1) (likewise y from j, z from k), mapping [0, N-1] to
 * [-1, 1]; N = 1 samples the origin.  The densities of all ellipsoids holding
 * the point are added, and the total d (0..1 for this table: 1 in the skull,
 * 0.2 in the brain, 0 in the ventricles, 0.3 in the small features) is
 * stored as the uint8 value floor(255 * clamp(d, 0, 1) + 0.5).
 *
 * Edges are then anti-aliased, because a volume renderer's test scene should
 * be a sampled smooth function, as real scans are, and not a voxelised step
 * (whose exact image is dominated by staircase moire): every voxel with a
 * neighbour of a different point value is replaced by the density filtered
 * with a separable tent of radius one voxel, from 4x4x4 samples at offsets
 * +-0.25 and +-0.75 voxel (weights 0.75 and 0.25).  Voxels away from edges
 * keep their exact point value.
 *
 * Note that the Shepp-Logan head is deliberately not mirror-symmetric: the
 * two ventricles differ in size and the three small ellipsoids at the bottom
 * sit off centre.  The skull (ellipsoids 1 and 2) is symmetric in x.
 */
#include <math.h>
#include <stdlib.h>

#include "reader.h"

typedef struct {
  double amp;             /* additive density */
  double a, b, c;         /* semi-axes along x, y, z */
  double x0, y0, z0;      /* centre */
  double phi, theta, psi; /* Euler angles in degrees */
} sw__ellipsoid;

/* Modified Shepp-Logan (Toft intensities), phantom3d's table. */
static const sw__ellipsoid sw__shepp_logan[] = {
  {  1.0, 0.6900, 0.920, 0.810,  0.00,  0.0000,  0.00,   0, 0,  0 },
  { -0.8, 0.6624, 0.874, 0.780,  0.00, -0.0184,  0.00,   0, 0,  0 },
  { -0.2, 0.1100, 0.310, 0.220,  0.22,  0.0000,  0.00, -18, 0, 10 },
  { -0.2, 0.1600, 0.410, 0.280, -0.22,  0.0000,  0.00,  18, 0, 10 },
  {  0.1, 0.2100, 0.250, 0.410,  0.00,  0.3500, -0.15,   0, 0,  0 },
  {  0.1, 0.0460, 0.046, 0.050,  0.00,  0.1000,  0.25,   0, 0,  0 },
  {  0.1, 0.0460, 0.046, 0.050,  0.00, -0.1000,  0.25,   0, 0,  0 },
  {  0.1, 0.0460, 0.023, 0.050, -0.08, -0.6050,  0.00,   0, 0,  0 },
  {  0.1, 0.0230, 0.023, 0.020,  0.00, -0.6060,  0.00,   0, 0,  0 },
  {  0.1, 0.0230, 0.046, 0.020,  0.06, -0.6050,  0.00,   0, 0,  0 },
};

#define SW__NELLIPSOIDS (sizeof sw__shepp_logan / sizeof sw__shepp_logan[0])

/* An ellipsoid prepared for evaluation: rotation rows, inverse squared
 * semi-axes and a bounding sphere in the unrotated (world) frame. */
typedef struct {
  double amp;
  double r[3][3];
  double ia2, ib2, ic2;
  double x0, y0, z0;
  double wc[3];   /* centre in world coordinates, r^T (x0, y0, z0) */
  double radius;  /* largest semi-axis */
  int rotated;
} sw__prepared;

static void
sw__prepare(sw__prepared *p, const sw__ellipsoid *e)
{
  const double deg = acos(-1.0) / 180.0;
  double cphi = cos(e->phi * deg), sphi = sin(e->phi * deg);
  double cth = cos(e->theta * deg), sth = sin(e->theta * deg);
  double cpsi = cos(e->psi * deg), spsi = sin(e->psi * deg);
  p->amp = e->amp;
  p->rotated = (e->phi != 0 || e->theta != 0 || e->psi != 0);
  p->r[0][0] = cpsi * cphi - cth * sphi * spsi;
  p->r[0][1] = cpsi * sphi + cth * cphi * spsi;
  p->r[0][2] = spsi * sth;
  p->r[1][0] = -spsi * cphi - cth * sphi * cpsi;
  p->r[1][1] = -spsi * sphi + cth * cphi * cpsi;
  p->r[1][2] = cpsi * sth;
  p->r[2][0] = sth * sphi;
  p->r[2][1] = -sth * cphi;
  p->r[2][2] = cth;
  p->ia2 = 1.0 / (e->a * e->a);
  p->ib2 = 1.0 / (e->b * e->b);
  p->ic2 = 1.0 / (e->c * e->c);
  p->x0 = e->x0;
  p->y0 = e->y0;
  p->z0 = e->z0;
  for (int a = 0; a < 3; a++)
    p->wc[a] = p->r[0][a] * e->x0 + p->r[1][a] * e->y0 + p->r[2][a] * e->z0;
  p->radius = fmax(e->a, fmax(e->b, e->c));
}

static int sw__inside(const sw__prepared *p, double x, double y, double z);
static double sw__coord(size_t i, size_t n);

/* Total density at a point, clamped to [0, 1]. */
static double
sw__density(const sw__prepared *e, size_t ne, double x, double y, double z)
{
  double d = 0.0;
  for (size_t m = 0; m < ne; m++)
    if (sw__inside(&e[m], x, y, z))
      d += e[m].amp;
  return d < 0.0 ? 0.0 : (d > 1.0 ? 1.0 : d);
}

/* Replaces edge voxels by their tent-filtered density (see the top). */
static int
sw__antialias(sw_volume *v, const sw__prepared *e, size_t ne)
{
  size_t n = v->dims[0];
  if (n < 2)
    return 0;
  uint8_t *pt = malloc(v->nvoxels);
  if (pt == NULL)
    return SW_ENOMEM;
  uint8_t *dst = v->data;
  for (size_t i = 0; i < v->nvoxels; i++)
    pt[i] = dst[i];
  static const double off[4] = { -0.75, -0.25, 0.25, 0.75 };
  static const double wt[4] = { 0.125, 0.375, 0.375, 0.125 };   /* tent, normalised */
  double h = 2.0 / (double)(n - 1);   /* one voxel in phantom coordinates */
  for (size_t k = 0; k < n; k++)
    for (size_t j = 0; j < n; j++)
      for (size_t i = 0; i < n; i++) {
        size_t idx = i + n * (j + n * k);
        int edge = 0;
        for (int dk = -1; dk <= 1 && !edge; dk++)
          for (int dj = -1; dj <= 1 && !edge; dj++)
            for (int di = -1; di <= 1 && !edge; di++) {
              long x = (long)i + di, y = (long)j + dj, z = (long)k + dk;
              if (x < 0 || y < 0 || z < 0 || x >= (long)n || y >= (long)n || z >= (long)n)
                continue;
              edge = pt[(size_t)x + n * ((size_t)y + n * (size_t)z)] != pt[idx];
            }
        if (!edge)
          continue;
        double x0 = sw__coord(i, n), y0 = sw__coord(j, n), z0 = sw__coord(k, n), acc = 0.0;
        for (int c = 0; c < 4; c++)
          for (int b = 0; b < 4; b++)
            for (int a = 0; a < 4; a++)
              acc += wt[a] * wt[b] * wt[c] *
                     sw__density(e, ne, x0 + off[a] * h, y0 + off[b] * h, z0 + off[c] * h);
        dst[idx] = (uint8_t)(255.0 * acc + 0.5);
      }
  free(pt);
  return 0;
}

static int
sw__inside(const sw__prepared *p, double x, double y, double z)
{
  double u = x, v = y, w = z;
  if (p->rotated) {
    u = p->r[0][0] * x + p->r[0][1] * y + p->r[0][2] * z;
    v = p->r[1][0] * x + p->r[1][1] * y + p->r[1][2] * z;
    w = p->r[2][0] * x + p->r[2][1] * y + p->r[2][2] * z;
  }
  u -= p->x0;
  v -= p->y0;
  w -= p->z0;
  return u * u * p->ia2 + v * v * p->ib2 + w * w * p->ic2 <= 1.0;
}

/* Grid coordinate of index i on an n-sample axis; exact mirror images for
 * i and n-1-i, since the numerator is an exact integer. */
static double
sw__coord(size_t i, size_t n)
{
  if (n < 2)
    return 0.0;
  return (2.0 * (double)i - (double)(n - 1)) / (double)(n - 1);
}

int
sw_volume_phantom(sw_volume **out, size_t n, sw_diag *diag)
{
  *out = NULL;
  if (n < 1 || n > 1024)
    return sw_diag_set(diag, SW_EINVAL,
                       "phantom:%zu: N must be from 1 to 1024", n);
  sw_volume *v;
  int rc = sw_volume_create(&v, n, n, n, SW_TYPE_UINT8, diag);
  if (rc != 0)
    return rc;
  double *row = malloc(n * sizeof *row);
  double *xs = malloc(n * sizeof *xs);
  if (row == NULL || xs == NULL) {
    free(row);
    free(xs);
    sw_volume_free(v);
    return sw_diag_set(diag, SW_ENOMEM, "phantom:%zu: out of memory", n);
  }
  sw__prepared e[SW__NELLIPSOIDS];
  for (size_t m = 0; m < SW__NELLIPSOIDS; m++)
    sw__prepare(&e[m], &sw__shepp_logan[m]);
  for (size_t i = 0; i < n; i++)
    xs[i] = sw__coord(i, n);

  uint8_t *dst = v->data;
  uint8_t lo8 = 255, hi8 = 0;
  for (size_t k = 0; k < n; k++) {
    double z = sw__coord(k, n);
    for (size_t j = 0; j < n; j++) {
      double y = sw__coord(j, n);
      for (size_t i = 0; i < n; i++)
        row[i] = 0.0;
      for (size_t m = 0; m < SW__NELLIPSOIDS; m++) {
        const sw__prepared *q = &e[m];
        /* Limit the row to an x interval that can be inside (exact for an
         * unrotated ellipsoid, a bounding sphere otherwise, both widened a
         * little); the test of each sample decides. */
        double cx, half, rem = 0.0;
        if (!q->rotated) {
          double dy = y - q->y0, dz = z - q->z0;
          rem = 1.0 - dy * dy * q->ib2 - dz * dz * q->ic2;
          if (rem < 0.0)
            continue;
          cx = q->x0;
          half = sqrt(rem / q->ia2);
        } else {
          double dy = y - q->wc[1], dz = z - q->wc[2];
          double r2 = q->radius * q->radius - dy * dy - dz * dz;
          if (r2 < 0.0)
            continue;
          cx = q->wc[0];
          half = sqrt(r2);
        }
        half = half * 1.000001 + 1e-9;
        size_t lo = 0, hi = n - 1;
        if (n > 1) {
          double s = 0.5 * (double)(n - 1);
          double flo = floor((cx - half + 1.0) * s);
          double fhi = ceil((cx + half + 1.0) * s);
          if (fhi < 0.0 || flo > (double)(n - 1))
            continue;
          lo = flo < 0.0 ? 0 : (size_t)flo;
          hi = fhi > (double)(n - 1) ? n - 1 : (size_t)fhi;
        }
        if (!q->rotated) {
          for (size_t i = lo; i <= hi; i++) {
            double du = xs[i] - q->x0;
            if (du * du * q->ia2 <= rem)
              row[i] += q->amp;
          }
        } else {
          for (size_t i = lo; i <= hi; i++)
            if (sw__inside(q, xs[i], y, z))
              row[i] += q->amp;
        }
      }
      for (size_t i = 0; i < n; i++) {
        double d = row[i] < 0.0 ? 0.0 : (row[i] > 1.0 ? 1.0 : row[i]);
        uint8_t u = (uint8_t)(255.0 * d + 0.5);
        lo8 = u < lo8 ? u : lo8;
        hi8 = u > hi8 ? u : hi8;
        *dst++ = u;
      }
    }
  }
  free(row);
  free(xs);
  (void)lo8;
  (void)hi8;
  if (sw__antialias(v, e, SW__NELLIPSOIDS) != 0) {
    sw_volume_free(v);
    return sw_diag_set(diag, SW_ENOMEM, "phantom:%zu: out of memory", n);
  }
  rc = sw_volume_update_range(v, diag);
  if (rc != 0) {
    sw_volume_free(v);
    return rc;
  }
  *out = v;
  return 0;
}
