/* cost.c: a strip's cost in samples from its terms, and the least-squares
 * fit of their coefficients (sw_cost.h). */
#include "sw_cost.h"

#include <math.h>
#include <string.h>

void
sw_cost_model_samples(sw_cost_model *m)
{
  memset(m, 0, sizeof *m);
  m->q[SW_COST_SAMPLES] = SW_COST_ONE;
}

int
sw_cost_model_is_samples(const sw_cost_model *m)
{
  for (int t = 0; t < SW_COST_TERMS; t++)
    if (t != SW_COST_SAMPLES && m->q[t] != 0)
      return 0;
  return m->q[SW_COST_SAMPLES] == SW_COST_ONE;
}

double
sw_cost_model_eval(const sw_cost_model *m, const double *x)
{
  double s = 0.0;
  for (int t = 0; t < SW_COST_TERMS; t++)
    s += (double)m->q[t] * x[t];
  return s / SW_COST_ONE;
}

void
sw_cost_model_apply(const sw_cost_model *m, const double *terms, int height, double *cost)
{
  /* Whole terms times whole coefficients: exact below 2^53, so the sum in
   * any order is the same. */
  for (int v = 0; v < height; v++) {
    double s = 0.0;
    for (int t = 0; t < SW_COST_TERMS; t++)
      s += (double)m->q[t] * terms[(size_t)t * (size_t)height + (size_t)v];
    cost[v] = s / SW_COST_ONE;
  }
}

/* Solves the k x k system a c = b (a and b overwritten) by elimination
 * with partial pivoting; 0 when it is singular. */
static int
sw__solve(double a[SW_COST_TERMS][SW_COST_TERMS], double *b, int k, double *c)
{
  for (int i = 0; i < k; i++) {
    int p = i;
    for (int r = i + 1; r < k; r++)
      if (fabs(a[r][i]) > fabs(a[p][i]))
        p = r;
    if (!(fabs(a[p][i]) > 1e-12 * (fabs(a[0][0]) + 1e-300)))
      return 0;
    for (int j = 0; j < k; j++) {
      double t = a[i][j];
      a[i][j] = a[p][j];
      a[p][j] = t;
    }
    double t = b[i];
    b[i] = b[p];
    b[p] = t;
    for (int r = i + 1; r < k; r++) {
      double f = a[r][i] / a[i][i];
      for (int j = i; j < k; j++)
        a[r][j] -= f * a[i][j];
      b[r] -= f * b[i];
    }
  }
  for (int i = k - 1; i >= 0; i--) {
    double s = b[i];
    for (int j = i + 1; j < k; j++)
      s -= a[i][j] * c[j];
    c[i] = s / a[i][i];
  }
  return 1;
}

int
sw_cost_fit(sw_cost_model *m, const double *x, const double *ms, size_t n,
            double *ms_per_sample, sw_diag *diag)
{
  /* The terms scaled to their largest value, so that the normal equations
   * of samples (1e5 a block) and scanlines (8) are conditioned alike. */
  double scale[SW_COST_TERMS];
  for (int t = 0; t < SW_COST_TERMS; t++) {
    scale[t] = 0.0;
    for (size_t b = 0; b < n; b++)
      scale[t] = fmax(scale[t], fabs(x[b * SW_COST_TERMS + (size_t)t]));
  }
  for (size_t b = 0; b < n; b++)
    if (!isfinite(ms[b]))
      return sw_diag_set(diag, SW_EINVAL, "cost: a block's time is not finite");
  double best_c[SW_COST_TERMS] = { 0 }, best_r = INFINITY;
  /* Every subset of the other terms beside the samples: 2^3 fits of at
   * most 4 unknowns. */
  for (unsigned set = 0; set < 1u << (SW_COST_TERMS - 1); set++) {
    int idx[SW_COST_TERMS], k = 0;
    idx[k++] = SW_COST_SAMPLES;
    for (int t = 1; t < SW_COST_TERMS; t++)
      if (set & (1u << (t - 1)))
        idx[k++] = t;
    int ok = 1;
    for (int i = 0; i < k; i++)
      ok &= scale[idx[i]] > 0.0;
    if (!ok)
      continue;
    double a[SW_COST_TERMS][SW_COST_TERMS] = { { 0 } }, rhs[SW_COST_TERMS] = { 0 };
    for (size_t b = 0; b < n; b++) {
      const double *xb = x + b * SW_COST_TERMS;
      for (int i = 0; i < k; i++) {
        const double xi = xb[idx[i]] / scale[idx[i]];
        rhs[i] += xi * ms[b];
        for (int j = 0; j < k; j++)
          a[i][j] += xi * xb[idx[j]] / scale[idx[j]];
      }
    }
    double c[SW_COST_TERMS];
    if (!sw__solve(a, rhs, k, c))
      continue;
    for (int i = 0; i < k; i++)
      ok &= i == 0 ? c[i] > 0.0 : c[i] >= 0.0;
    if (!ok)
      continue;
    double res = 0.0;
    for (size_t b = 0; b < n; b++) {
      double p = 0.0;
      for (int i = 0; i < k; i++)
        p += c[i] * x[b * SW_COST_TERMS + (size_t)idx[i]] / scale[idx[i]];
      res += (p - ms[b]) * (p - ms[b]);
    }
    if (res < best_r) {
      best_r = res;
      memset(best_c, 0, sizeof best_c);
      for (int i = 0; i < k; i++)
        best_c[idx[i]] = c[i] / scale[idx[i]];
    }
  }
  if (!(best_c[SW_COST_SAMPLES] > 0.0) || !isfinite(best_r))
    return sw_diag_set(diag, SW_EINVAL, "cost: %zu blocks fit no positive cost per sample", n);
  sw_cost_model_samples(m);
  for (int t = 0; t < SW_COST_TERMS; t++) {
    if (t == SW_COST_SAMPLES)
      continue;
    double q = round(best_c[t] / best_c[SW_COST_SAMPLES] * SW_COST_ONE);
    m->q[t] = q > SW_COST_Q_MAX ? SW_COST_Q_MAX : (int64_t)q;
  }
  if (ms_per_sample != NULL)
    *ms_per_sample = best_c[SW_COST_SAMPLES];
  return 0;
}
