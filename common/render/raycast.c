/* raycast.c: the reference ray caster (SCENE.md's exact image in the limit).
 *
 * Each pixel's ray is clipped to the closed world box, the chord is cut into
 * equal steps no longer than opts->step, and the trilinear scalar is sampled
 * at the step midpoints, classified after reconstruction, opacity-corrected
 * and composited front to back in double precision.  Equal steps over the
 * exact chord make a constant volume come out exactly as 1 - (1 - alpha)^L.
 *
 * A min/max grid over bricks of SW__BRICK^3 cells marks the bricks where the
 * transfer function is transparent over the whole scalar range; the sampler
 * jumps over them, but only ever to sample positions of the same regular
 * sequence, so skipping changes no sample.  Rows are shared out to threads;
 * every pixel is computed by the same code whichever thread takes it.
 *
 * MIP and MinIP take no steps: the ray is walked cell by cell (the
 * crossings of the integer planes, in index space), and in each cell the
 * trilinear field along the segment is a cubic in t whose extremes lie at
 * the segment's ends or at the real roots of its derivative, a quadratic.
 * The exact supremum (infimum) is the best of those candidates.
 */
#include "sw_raycast.h"
#include "sw_mip.h"
#include "sw_clip.h"
#include "sw_orient.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* Cells per brick edge of the empty-space grid. */
#define SW__BRICK 8
/* Most samples a ray may take (box diagonal / step), and most threads. */
#define SW__MAX_STEPS 1e9
#define SW__MAX_THREADS 256

typedef struct sw__rc {
  const sw_volume *vol;
  const sw_tf *tf;
  sw_camera cam;
  double step;
  double stop_alpha;
  int shade;
  int mode;           /* sw_mode */
  int channels;
  int threads;

  size_t n[3];
  size_t stride[3];   /* 1, nx, nx*ny */
  double bound[3];    /* world half-extent of the box per axis */
  double inv_s[3];    /* index = world * inv_s + half */
  double half[3];     /* (n - 1) / 2 */

  size_t nb[3];       /* bricks per axis */
  unsigned char *empty;   /* 1 where the brick is transparent throughout */

  sw_image *img;
  atomic_int next_row;
} sw__rc;

/* One sample's cell: the corner index, the offsets to the +1 neighbours (0
 * along a single-sample axis) and the fractions. */
typedef struct sw__cell {
  size_t ic[3];
  size_t base;
  size_t off[3];
  double f[3];
} sw__cell;

static inline double
sw__fetch(const void *data, sw_scalar_type type, size_t idx)
{
  switch (type) {
  case SW_TYPE_UINT8: return ((const uint8_t *)data)[idx];
  case SW_TYPE_INT16: return ((const int16_t *)data)[idx];
  case SW_TYPE_UINT16: return ((const uint16_t *)data)[idx];
  default: return ((const float *)data)[idx];
  }
}

/* The 8 corner samples of a cell, ordered x fastest; one dispatch on the
 * type per cell rather than per fetch. */
#define SW__CORNERS(ctype)                                            \
  do {                                                                \
    const ctype *p_ = (const ctype *)data + c->base;                  \
    v[0] = p_[0];                                                     \
    v[1] = p_[c->off[0]];                                             \
    v[2] = p_[c->off[1]];                                             \
    v[3] = p_[c->off[0] + c->off[1]];                                 \
    v[4] = p_[c->off[2]];                                             \
    v[5] = p_[c->off[0] + c->off[2]];                                 \
    v[6] = p_[c->off[1] + c->off[2]];                                 \
    v[7] = p_[c->off[0] + c->off[1] + c->off[2]];                     \
  } while (0)

static inline void
sw__corners(const sw__rc *rc, const sw__cell *c, double v[8])
{
  const void *data = rc->vol->data;
  switch (rc->vol->type) {
  case SW_TYPE_UINT8: SW__CORNERS(uint8_t); break;
  case SW_TYPE_INT16: SW__CORNERS(int16_t); break;
  case SW_TYPE_UINT16: SW__CORNERS(uint16_t); break;
  default: SW__CORNERS(float); break;
  }
}

#undef SW__CORNERS

/* Trilinear interpolation in lerp form, so that equal corners give exactly
 * the corner value (a constant volume reconstructs exactly). */
static inline double
sw__trilerp(const double v[8], const double f[3])
{
  double x00 = v[0] + f[0] * (v[1] - v[0]);
  double x10 = v[2] + f[0] * (v[3] - v[2]);
  double x01 = v[4] + f[0] * (v[5] - v[4]);
  double x11 = v[6] + f[0] * (v[7] - v[6]);
  double y0 = x00 + f[1] * (x10 - x00);
  double y1 = x01 + f[1] * (x11 - x01);
  return y0 + f[2] * (y1 - y0);
}

/* The cell holding index-space point x, clamped to the sample box.  A point
 * on an inner cell face belongs to the upper cell; one on the last face to
 * the last cell (fraction 1). */
static inline void
sw__locate(const sw__rc *rc, const double x[3], sw__cell *c)
{
  c->base = 0;
  for (int a = 0; a < 3; a++) {
    size_t n = rc->n[a];
    if (n == 1) {
      c->ic[a] = 0;
      c->off[a] = 0;
      c->f[a] = 0.0;
      continue;
    }
    double top = (double)(n - 1);
    double xa = x[a] > 0.0 ? (x[a] < top ? x[a] : top) : 0.0;
    size_t i = (size_t)xa;   /* xa >= 0, so truncation is floor */
    if (i > n - 2)
      i = n - 2;
    c->ic[a] = i;
    c->off[a] = rc->stride[a];
    c->f[a] = xa - (double)i;
    c->base += i * rc->stride[a];
  }
}

static inline size_t
sw__brick_of(const sw__rc *rc, const sw__cell *c)
{
  return c->ic[0] / SW__BRICK +
         rc->nb[0] * (c->ic[1] / SW__BRICK + rc->nb[1] * (c->ic[2] / SW__BRICK));
}

/* Gradient component along axis a at grid point g: central differences over
 * the spacing, one-sided on the border, zero along a single-sample axis. */
static double
sw__grad_axis(const sw__rc *rc, const size_t g[3], int a)
{
  size_t n = rc->n[a];
  if (n == 1)
    return 0.0;
  const void *data = rc->vol->data;
  sw_scalar_type type = rc->vol->type;
  size_t idx = g[0] * rc->stride[0] + g[1] * rc->stride[1] + g[2] * rc->stride[2];
  size_t st = rc->stride[a];
  double s = rc->vol->spacing[a];
  if (g[a] == 0)
    return (sw__fetch(data, type, idx + st) - sw__fetch(data, type, idx)) / s;
  if (g[a] == n - 1)
    return (sw__fetch(data, type, idx) - sw__fetch(data, type, idx - st)) / s;
  return (sw__fetch(data, type, idx + st) - sw__fetch(data, type, idx - st)) /
         (2.0 * s);
}

/* SCENE.md's headlight factor at a sample: the 8 corner gradients
 * interpolated trilinearly, then 0.3 + 0.7 |n . c|, or 1 where g = 0. */
static double
sw__shade_factor(const sw__rc *rc, const sw__cell *c)
{
  double gc[3][8];
  for (int corner = 0; corner < 8; corner++) {
    size_t g[3];
    for (int a = 0; a < 3; a++)
      g[a] = c->ic[a] + (((corner >> a) & 1) && rc->n[a] > 1 ? 1 : 0);
    for (int a = 0; a < 3; a++)
      gc[a][corner] = sw__grad_axis(rc, g, a);
  }
  double gv[3];
  for (int a = 0; a < 3; a++)
    gv[a] = sw__trilerp(gc[a], c->f);
  double len = sqrt(gv[0] * gv[0] + gv[1] * gv[1] + gv[2] * gv[2]);
  if (!(len > 0.0))
    return 1.0;
  const double *e = rc->cam.c;
  double dot = (gv[0] * e[0] + gv[1] * e[1] + gv[2] * e[2]) / len;
  return 0.3 + 0.7 * fabs(dot);
}

/* Where to resume after sample m, which lies in an empty brick: the first
 * sample past the point where the ray leaves the brick's box, less one step,
 * so that rounding can never jump over a sample outside the brick (the loop
 * classifies every sample it lands on again).  Always > m. */
static int64_t
sw__skip(const sw__rc *rc, const sw__cell *c, const double p[3], double t0,
         double delta, int64_t m, int64_t nsteps)
{
  const double *d = rc->cam.d;
  double texit = INFINITY;
  for (int a = 0; a < 3; a++) {
    if (rc->n[a] == 1 || d[a] == 0.0)
      continue;
    size_t b = c->ic[a] / SW__BRICK;
    double face;
    if (d[a] > 0.0) {
      size_t hi = (b + 1) * SW__BRICK;
      face = (double)(hi < rc->n[a] - 1 ? hi : rc->n[a] - 1);
    } else {
      face = (double)(b * SW__BRICK);
    }
    double wface = (face - rc->half[a]) * rc->vol->spacing[a];
    double ta = (wface - p[a]) / d[a];
    if (ta < texit)
      texit = ta;
  }
  if (!(texit < INFINITY))
    return nsteps;   /* the brick spans the rest of the chord */
  double mf = ceil((texit - t0) / delta - 0.5) - 1.0;
  if (!(mf > (double)m))
    return m + 1;
  if (mf >= (double)nsteps)
    return nsteps;
  return (int64_t)mf;
}

/* Pixel (px, py)'s ray: its origin p and its chord [*t0, *t1] through the
 * closed world box (slab intersection); 0 when it misses on an axis it runs
 * parallel to.  That axis is a test on the origin, inclusive, so a ray
 * along a face is inside and nothing is divided by zero.  *t1 < *t0 is a
 * miss too. */
static int
sw__chord(const sw__rc *rc, int px, int py, double p[3], double *t0, double *t1)
{
  sw_camera_ray_origin(&rc->cam, px + 0.5, py + 0.5, p);
  const double *d = rc->cam.d;
  *t0 = -INFINITY;
  *t1 = INFINITY;
  for (int a = 0; a < 3; a++) {
    double b = rc->bound[a];
    if (d[a] == 0.0) {
      if (p[a] < -b || p[a] > b)
        return 0;
      continue;
    }
    double ta = (-b - p[a]) / d[a];
    double tb = (b - p[a]) / d[a];
    if (ta > tb) {
      double tmp = ta;
      ta = tb;
      tb = tmp;
    }
    if (ta > *t0)
      *t0 = ta;
    if (tb < *t1)
      *t1 = tb;
  }
  /* Clip planes cut the chord exactly (sw_clip.h); it stays one segment. */
  if (rc->vol->nclip > 0 && !sw_clip_segment(rc->vol, p, d, t0, t1))
    return 0;
  return 1;
}

/* Casts pixel (px, py)'s ray; writes rc->channels values into out. */
static void
sw__cast(const sw__rc *rc, int px, int py, double *out)
{
  int ch = rc->channels;
  for (int k = 0; k < ch; k++)
    out[k] = 0.0;

  double p[3], t0, t1;
  const double *d = rc->cam.d;
  if (!sw__chord(rc, px, py, p, &t0, &t1) || !(t1 > t0))
    return;   /* a miss, or a chord of length zero: nothing to composite */

  double len = t1 - t0;
  double nf = ceil(len / rc->step);
  int64_t nsteps = nf < 1.0 ? 1 : (int64_t)nf;
  double delta = len / (double)nsteps;

  double trans = 1.0;   /* 1 - A */
  double acc[3] = {0.0, 0.0, 0.0};
  double col[3];
  double v[8];
  sw__cell c;
  for (int64_t m = 0; m < nsteps;) {
    double t = t0 + ((double)m + 0.5) * delta;
    double x[3];
    for (int a = 0; a < 3; a++)
      x[a] = (p[a] + t * d[a]) * rc->inv_s[a] + rc->half[a];
    sw__locate(rc, x, &c);
    if (rc->empty[sw__brick_of(rc, &c)]) {
      m = sw__skip(rc, &c, p, t0, delta, m, nsteps);
      continue;
    }
    sw__corners(rc, &c, v);
    double s = sw__trilerp(v, c.f);
    double alpha;
    sw_tf_eval(rc->tf, s, &alpha, col);
    m++;
    if (!(alpha > 0.0))
      continue;
    /* 1 - (1 - alpha)^delta, accurate for small alpha; exactly 1 at alpha 1
     * (log1p(-1) = -inf). */
    double ad = -expm1(delta * log1p(-alpha));
    double w = trans * ad;
    if (rc->shade)
      w *= sw__shade_factor(rc, &c);
    for (int k = 0; k < ch; k++)
      acc[k] += w * col[k];
    trans -= trans * ad;
    if (1.0 - trans >= rc->stop_alpha)
      break;
  }
  for (int k = 0; k < ch; k++)
    out[k] = acc[k];
}

/* Candidate s (segment parameter, world units from the start) in cell c:
 * the trilinear value at the point, its fractions clamped to the cell. */
static double
sw__mip_at(const double v[8], const double F[3], const double G[3], double s)
{
  double f[3];
  for (int a = 0; a < 3; a++) {
    double x = F[a] + G[a] * s;
    f[a] = x > 0.0 ? (x < 1.0 ? x : 1.0) : 0.0;
  }
  return sw__trilerp(v, f);
}

static inline double
sw__mip_better(int minip, double a, double b)
{
  return minip ? (b < a ? b : a) : (b > a ? b : a);
}

/* The extreme of the field over one cell's segment: fractions F + G s for s
 * in [0, len].  The trilinear form's coefficients (a0 + a1 x + ... + a7 xyz)
 * composed with the lines make a cubic c0 + c1 s + c2 s^2 + c3 s^3, whose
 * derivative's roots in (0, len) are the interior candidates. */
static double
sw__mip_segment(const double v[8], const double F[3], const double G[3], double len,
                int minip, double best)
{
  best = sw__mip_better(minip, best, sw__mip_at(v, F, G, 0.0));
  if (!(len > 0.0))
    return best;
  best = sw__mip_better(minip, best, sw__mip_at(v, F, G, len));
  const double a1 = v[1] - v[0], a2 = v[2] - v[0], a3 = v[4] - v[0];
  const double a4 = v[3] - v[2] - v[1] + v[0], a5 = v[5] - v[4] - v[1] + v[0];
  const double a6 = v[6] - v[4] - v[2] + v[0];
  const double a7 = v[7] - v[6] - v[5] - v[3] + v[4] + v[2] + v[1] - v[0];
  const double Fx = F[0], Fy = F[1], Fz = F[2], Gx = G[0], Gy = G[1], Gz = G[2];
  /* Products of the lines, as polynomials in s. */
  const double xy[3] = { Fx * Fy, Fx * Gy + Gx * Fy, Gx * Gy };
  const double xz[3] = { Fx * Fz, Fx * Gz + Gx * Fz, Gx * Gz };
  const double yz[3] = { Fy * Fz, Fy * Gz + Gy * Fz, Gy * Gz };
  const double xyz[4] = { xy[0] * Fz, xy[0] * Gz + xy[1] * Fz, xy[1] * Gz + xy[2] * Fz,
                          xy[2] * Gz };
  const double c1 = a1 * Gx + a2 * Gy + a3 * Gz + a4 * xy[1] + a5 * xz[1] + a6 * yz[1] +
                    a7 * xyz[1];
  const double c2 = a4 * xy[2] + a5 * xz[2] + a6 * yz[2] + a7 * xyz[2];
  const double c3 = a7 * xyz[3];
  /* 3 c3 s^2 + 2 c2 s + c1 = 0, in the form that loses no digits. */
  const double A = 3.0 * c3, B = 2.0 * c2, C = c1;
  double roots[2];
  int nr = 0;
  if (A == 0.0) {
    if (B != 0.0)
      roots[nr++] = -C / B;
  } else {
    const double disc = B * B - 4.0 * A * C;
    if (disc >= 0.0) {
      const double q = -0.5 * (B + copysign(sqrt(disc), B));
      roots[nr++] = q / A;
      if (q != 0.0)
        roots[nr++] = C / q;
    }
  }
  for (int i = 0; i < nr; i++)
    if (roots[i] > 0.0 && roots[i] < len)
      best = sw__mip_better(minip, best, sw__mip_at(v, F, G, roots[i]));
  return best;
}

/* MIP / MinIP of pixel (px, py): the exact extreme of the trilinear field
 * over the ray's chord through the closed box, cell by cell. */
static void
sw__cast_mip(const sw__rc *rc, int px, int py, double *out)
{
  const int ch = rc->channels, minip = rc->mode == SW_MODE_MINIP;
  for (int k = 0; k < ch; k++)
    out[k] = 0.0;
  double p[3], t0, t1;
  const double *d = rc->cam.d;
  if (!sw__chord(rc, px, py, p, &t0, &t1) || !(t1 >= t0))
    return;   /* a miss (a chord of one point, a grazed edge, still counts) */
  /* Index space: x(t) = X + D t; a single-sample axis has no planes and a
   * fraction of 0 throughout. */
  double X[3], D[3];
  for (int a = 0; a < 3; a++) {
    X[a] = p[a] * rc->inv_s[a] + rc->half[a];
    D[a] = rc->n[a] > 1 ? d[a] * rc->inv_s[a] : 0.0;
  }
  double best = minip ? INFINITY : -INFINITY;
  double v[8];
  sw__cell c;
  /* Each segment crosses into a new cell; the count is bounded by the
   * planes, and the bound guards against rounding ever stalling the walk. */
  long guard = 2 * (long)(rc->n[0] + rc->n[1] + rc->n[2]) + 16;
  for (double t = t0; guard-- > 0;) {
    double tn = t1;
    for (int a = 0; a < 3; a++) {
      if (D[a] == 0.0)
        continue;
      const double xa = X[a] + D[a] * t;
      double m = D[a] > 0.0 ? floor(xa) + 1.0 : ceil(xa) - 1.0;
      double ta = (m - X[a]) / D[a];
      if (!(ta > t)) {
        m += D[a] > 0.0 ? 1.0 : -1.0;
        ta = (m - X[a]) / D[a];
      }
      tn = ta < tn ? ta : tn;
    }
    /* The segment's cell is the one holding its midpoint. */
    const double tm = 0.5 * (t + tn);
    double x[3];
    for (int a = 0; a < 3; a++)
      x[a] = X[a] + D[a] * tm;
    sw__locate(rc, x, &c);
    sw__corners(rc, &c, v);
    double F[3];
    for (int a = 0; a < 3; a++)
      F[a] = rc->n[a] > 1 ? X[a] + D[a] * t - (double)c.ic[a] : 0.0;
    best = sw__mip_segment(v, F, D, tn - t, minip, best);
    if (!(tn < t1))
      break;
    t = tn;
  }
  double alpha, col[3];
  sw_tf_eval(rc->tf, best, &alpha, col);
  for (int k = 0; k < ch; k++)
    out[k] = alpha * col[k];
}

static void *
sw__worker(void *arg)
{
  sw__rc *rc = arg;
  sw_image *img = rc->img;
  int ch = rc->channels;
  double out[3];
  for (;;) {
    int py = atomic_fetch_add(&rc->next_row, 1);
    if (py >= img->height)
      break;
    float *row = img->px + (size_t)py * (size_t)img->width * (size_t)ch;
    for (int px = 0; px < img->width; px++) {
      if (rc->mode != SW_MODE_COMPOSITE)
        sw__cast_mip(rc, px, py, out);
      else
        sw__cast(rc, px, py, out);
      for (int k = 0; k < ch; k++)
        row[(size_t)px * (size_t)ch + (size_t)k] = (float)out[k];
    }
  }
  return NULL;
}

/* Min/max per brick over its corner samples (trilinear values stay within
 * them), then transparent or not.  The range is widened by a hair so that
 * trilinear rounding can never leave it: a brick is marked empty only if no
 * sample the loop could compute in it has a non-zero alpha. */
static int
sw__build_bricks(sw__rc *rc, sw_diag *diag)
{
  const sw_volume *vol = rc->vol;
  size_t total = rc->nb[0] * rc->nb[1] * rc->nb[2];
  rc->empty = malloc(total);
  if (rc->empty == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "raycast: no memory for %zu bricks", total);
  size_t lo[3], hi[3];
  for (size_t bz = 0; bz < rc->nb[2]; bz++) {
    for (size_t by = 0; by < rc->nb[1]; by++) {
      for (size_t bx = 0; bx < rc->nb[0]; bx++) {
        size_t b[3] = {bx, by, bz};
        for (int a = 0; a < 3; a++) {
          lo[a] = b[a] * SW__BRICK;
          hi[a] = lo[a] + SW__BRICK;
          if (hi[a] > rc->n[a] - 1)
            hi[a] = rc->n[a] - 1;
        }
        double vmin = INFINITY, vmax = -INFINITY;
        for (size_t k = lo[2]; k <= hi[2]; k++) {
          for (size_t j = lo[1]; j <= hi[1]; j++) {
            size_t row = rc->stride[1] * j + rc->stride[2] * k;
            for (size_t i = lo[0]; i <= hi[0]; i++) {
              double s = sw__fetch(vol->data, vol->type, row + i);
              if (!isfinite(s)) {
                free(rc->empty);
                rc->empty = NULL;
                return sw_diag_set(diag, SW_ERANGE,
                                   "raycast: sample (%zu, %zu, %zu) is not finite",
                                   i, j, k);
              }
              if (s < vmin)
                vmin = s;
              if (s > vmax)
                vmax = s;
            }
          }
        }
        double eps = 1e-9 * (1.0 + fmax(fabs(vmin), fabs(vmax)));
        double amax = sw_tf_max_alpha(rc->tf, vmin - eps, vmax + eps);
        rc->empty[bx + rc->nb[0] * (by + rc->nb[1] * bz)] = !(amax > 0.0);
      }
    }
  }
  return 0;
}

static int
sw__check_inputs(const sw_volume *vol, const sw_tf *tf, const sw_view *view,
                 sw_diag *diag)
{
  if (vol == NULL || tf == NULL || view == NULL)
    return sw_diag_set(diag, SW_EINVAL, "raycast: %s is NULL",
                       vol == NULL ? "volume" : tf == NULL ? "transfer function" : "view");
  if (vol->type <= SW_TYPE_UNKNOWN || vol->type >= SW_TYPE_LAST)
    return sw_diag_set(diag, SW_EINVAL, "raycast: volume has invalid scalar type %d",
                       (int)vol->type);
  if (vol->data == NULL)
    return sw_diag_set(diag, SW_EINVAL, "raycast: volume has no data");
  size_t count = 1;
  for (int a = 0; a < 3; a++) {
    if (vol->dims[a] < 1)
      return sw_diag_set(diag, SW_EINVAL, "raycast: volume size %zux%zux%zu has an empty axis",
                         vol->dims[0], vol->dims[1], vol->dims[2]);
    if (!(vol->spacing[a] > 0.0) || !isfinite(vol->spacing[a]))
      return sw_diag_set(diag, SW_EINVAL,
                         "raycast: volume spacing %g on axis %c must be positive and finite",
                         vol->spacing[a], "xyz"[a]);
    if (sw_size_mul(&count, count, vol->dims[a]) != 0)
      return sw_diag_set(diag, SW_ETOOBIG, "raycast: volume size overflows");
  }
  if (count != vol->nvoxels)
    return sw_diag_set(diag, SW_EINVAL,
                       "raycast: volume has %zu voxels but its size %zux%zux%zu needs %zu",
                       vol->nvoxels, vol->dims[0], vol->dims[1], vol->dims[2], count);
  if (tf->channels != 1 && tf->channels != 3)
    return sw_diag_set(diag, SW_EINVAL,
                       "raycast: transfer function has %d channels (1 or 3 expected)",
                       tf->channels);
  if (tf->npoints < 1 || tf->value == NULL || tf->alpha == NULL || tf->color == NULL)
    return sw_diag_set(diag, SW_EINVAL, "raycast: transfer function has no points");
  return 0;
}

/* Checks the arguments and fills rc (camera, geometry, brick grid); on
 * success the caller frees rc->empty. */
static int
sw__prepare(sw__rc *rc, const sw_volume *vol, const sw_tf *tf,
            const sw_view *view, const sw_raycast_opts *opts, sw_diag *diag)
{
  int err = sw__check_inputs(vol, tf, view, diag);
  if (err != 0)
    return err;
  sw_raycast_opts o = {0};
  if (opts != NULL)
    o = *opts;
  if (!(o.step >= 0.0) || !isfinite(o.step))
    return sw_diag_set(diag, SW_EINVAL, "raycast: step %g must be positive (or 0 for the default)",
                       o.step);
  if (!(o.stop_alpha >= 0.0 && o.stop_alpha <= 1.0))
    return sw_diag_set(diag, SW_EINVAL,
                       "raycast: stop_alpha %g must be in (0, 1] (or 0 for the default)",
                       o.stop_alpha);
  if (o.threads < 0)
    return sw_diag_set(diag, SW_EINVAL, "raycast: thread count %d is negative", o.threads);
  if (o.mode < 0 || o.mode >= SW_MODE_LAST)
    return sw_diag_set(diag, SW_EINVAL, "raycast: projection mode %d is unknown", o.mode);
  if (o.mode != SW_MODE_COMPOSITE && o.shade)
    return sw_diag_set(diag, SW_EINVAL, "raycast: shading does not apply to %s (SCENE.md)",
                       sw_mode_name(o.mode));

  memset(rc, 0, sizeof *rc);
  rc->vol = vol;
  rc->tf = tf;
  rc->channels = tf->channels;
  rc->shade = o.shade != 0;
  rc->mode = o.mode;
  double rot[3][3];
  sw_orient_rotation(vol, rot);
  err = sw_camera_setup_place(&rc->cam, view, vol->dims, vol->spacing,
                              sw_orient_rotated(vol) ? rot : NULL,
                              vol->cropped ? vol->crop_centre : NULL, vol->crop_diag, diag);
  if (err != 0)
    return err;

  double smin = fmin(vol->spacing[0], fmin(vol->spacing[1], vol->spacing[2]));
  rc->step = o.step > 0.0 ? o.step : smin / 8.0;
  rc->stop_alpha = o.stop_alpha > 0.0 ? o.stop_alpha : 1.0 - 1e-6;
  if (rc->cam.diag / rc->step > SW__MAX_STEPS)
    return sw_diag_set(diag, SW_ERANGE,
                       "raycast: step %g is too small for a volume %g across (over %g samples a ray)",
                       rc->step, rc->cam.diag, SW__MAX_STEPS);

  for (int a = 0; a < 3; a++) {
    size_t n = vol->dims[a];
    double s = vol->spacing[a];
    rc->n[a] = n;
    rc->inv_s[a] = 1.0 / s;
    rc->half[a] = (double)(n - 1) / 2.0;
    rc->bound[a] = n > 1 ? (double)(n - 1) * s / 2.0 : s / 2.0;
    rc->nb[a] = n > 1 ? (n - 2) / SW__BRICK + 1 : 1;
  }
  rc->stride[0] = 1;
  rc->stride[1] = vol->dims[0];
  rc->stride[2] = vol->dims[0] * vol->dims[1];

  int nthreads = o.threads;
  if (nthreads == 0) {
    long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    nthreads = ncpu > 0 ? (ncpu < SW__MAX_THREADS ? (int)ncpu : SW__MAX_THREADS) : 1;
  }
  if (nthreads > SW__MAX_THREADS)
    nthreads = SW__MAX_THREADS;
  if (nthreads > view->height)
    nthreads = view->height;
  rc->threads = nthreads;

  return sw__build_bricks(rc, diag);
}

int
sw_raycast_render(sw_image **out, const sw_volume *vol, const sw_tf *tf,
                  const sw_view *view, const sw_raycast_opts *opts,
                  sw_diag *diag)
{
  if (out == NULL)
    return sw_diag_set(diag, SW_EINVAL, "raycast: output pointer is NULL");
  *out = NULL;
  sw__rc rc;
  int err = sw__prepare(&rc, vol, tf, view, opts, diag);
  if (err != 0)
    return err;
  err = sw_image_create(&rc.img, view->width, view->height, rc.channels, diag);
  if (err != 0) {
    free(rc.empty);
    return err;
  }

  /* The calling thread works too; if a thread cannot be started, the ones
   * that did (and this one) take its rows, so the image is the same. */
  atomic_init(&rc.next_row, 0);
  pthread_t tid[SW__MAX_THREADS];
  int started = 0;
  for (int i = 1; i < rc.threads; i++) {
    if (pthread_create(&tid[started], NULL, sw__worker, &rc) != 0)
      break;
    started++;
  }
  sw__worker(&rc);
  for (int i = 0; i < started; i++)
    pthread_join(tid[i], NULL);

  free(rc.empty);
  *out = rc.img;
  return 0;
}
