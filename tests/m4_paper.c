/* m4_paper.c: the paper's parallelogram, its exact equal-area strips and
 * formulas (1)-(7) as printed (m4_paper.h); used by test_partition.c. */
#include "m4_paper.h"

#include <math.h>

#include "sw_error.h"

void
sw_m4_params(const sw_factor *f, double *n, double *t)
{
  double nj = (double)f->n[1] - 1.0, nk = (double)f->n[2] - 1.0;
  *n = nj * f->scale[1];
  *t = nj > 0.0 ? fabs(f->sh[1]) * nk / nj : 0.0;
}

/* Area of the paper's parallelogram (base n, shift s, unit height) left of x. */
static double
sw__m4_area(double x, double n, double s)
{
  if (s <= 0.0)
    return x < n ? x : n;
  double F = x <= s ? x * x / (2.0 * s) : x - s / 2.0;
  double G = x <= n ? 0.0 : (x - n) * (x - n) / (2.0 * s);
  return F - G;
}

void
sw_m4_exact_sizes(double *size, int p, double n, double t)
{
  const double s = n * fabs(t), width = n + s;
  double prev = 0.0;
  for (int i = 1; i <= p; i++) {
    double x = width;
    if (i < p) {
      /* A is increasing on [0, width]: bisect to the last representable bit. */
      double target = n * (double)i / (double)p, lo = 0.0, hi = width;
      for (int it = 0; it < 200 && hi - lo > 0.0; it++) {
        double mid = 0.5 * (lo + hi);
        if (mid <= lo || mid >= hi)
          break;
        if (sw__m4_area(mid, n, s) < target)
          lo = mid;
        else
          hi = mid;
      }
      x = 0.5 * (lo + hi);
    }
    size[i - 1] = x - prev;
    prev = x;
  }
}

int
sw_m4_paper_case(int p, double t)
{
  double c = cbrt(2.0 / (double)p);
  t = fabs(t);
  if (fabs(t - c) <= 1e-9)
    return 2;
  return t < c ? 1 : 3;
}

int
sw_m4_paper_sizes(double *size, int p, double n, double t)
{
  if (p < 1)
    return SW_EINVAL;
  t = fabs(t);
  if (p == 1) {
    size[0] = n * (1.0 + t);
    return 0;
  }
  const double P = (double)p;
  double end, next = 0.0, mid = 0.0;
  int nend;   /* parts at each end before the middle rectangles */
  switch (sw_m4_paper_case(p, t)) {
  case 1: {
    if (p < 4 || t == 0.0)
      return SW_ERANGE;
    double pp = n / t;                                              /* p' as printed */
    end = n * sqrt(2.0 / (P * t)) * (sqrt(pp) - 1.0);               /* (1) */
    next = n * (2.0 / P - 0.5 * t + 1.0 - sqrt(2.0 / (P * t)));     /* (2) */
    if (p > 4)
      mid = n / (P - 4.0) * (0.5 * t - 4.0 / P - 1.0);              /* (3) */
    nend = 2;
    break;
  }
  case 2:
    if (p == 4)
      return SW_ERANGE;                                             /* (5) divides by 0 */
    end = n * t;                                                    /* (4) */
    if (p > 2)
      mid = n / (P - 4.0) * (0.5 * t - 4.0 / P - 1.0);              /* (5) */
    nend = 1;
    break;
  default:
    end = n * (t + 1.0 / P - 0.5 * t);                              /* (6) */
    if (p > 2)
      mid = n * (1.0 + 2.0 / P - 3.0 * t) / (P - 2.0);              /* (7) */
    nend = 1;
    break;
  }
  for (int w = 0; w < p; w++) {
    int from_end = w < p - 1 - w ? w : p - 1 - w;
    size[w] = from_end == 0 ? end : (from_end < nend ? next : mid);
  }
  for (int w = 0; w < p; w++)
    if (!isfinite(size[w]))
      return SW_ERANGE;
  return 0;
}
