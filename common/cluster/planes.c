/* planes.c: a frame's sample planes as row intervals, costs by prefix sums
 * and the weighted split on them (see sw_planes.h). */
#include "sw_planes.h"

#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

void
sw_planes_axis_free(sw_planes_axis *ax)
{
  free(ax->pix);
  free(ax->last);
  free(ax->rows);
  free(ax->runs);
  free(ax->bytes);
  free(ax->cmin);
  free(ax->cmax);
  memset(ax, 0, sizeof *ax);
}

int
sw_planes_axis_build(sw_planes_axis *ax, const sw_encoding *e, sw_diag *diag)
{
  sw_planes_axis_free(ax);
  const size_t nj = e->n[1], L = e->layers, np = L * (nj + 1);
  ax->pix = malloc((np ? np : 1) * sizeof *ax->pix);
  ax->last = malloc((np ? np : 1) * sizeof *ax->last);
  ax->rows = malloc((np ? np : 1) * sizeof *ax->rows);
  ax->runs = malloc((np ? np : 1) * sizeof *ax->runs);
  ax->bytes = malloc((np ? np : 1) * sizeof *ax->bytes);
  ax->cmin = malloc((L ? L : 1) * sizeof *ax->cmin);
  ax->cmax = malloc((L ? L : 1) * sizeof *ax->cmax);
  if (!ax->pix || !ax->last || !ax->rows || !ax->runs || !ax->bytes || !ax->cmin || !ax->cmax) {
    sw_planes_axis_free(ax);
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory for the planning tables");
  }
  const long ni = (long)e->n[0];
  for (size_t k = 0; k < L; k++) {
    int64_t *pix = ax->pix + k * (nj + 1), *last = ax->last + k * (nj + 1);
    int64_t *rows = ax->rows + k * (nj + 1), *runs = ax->runs + k * (nj + 1);
    uint64_t *bytes = ax->bytes + k * (nj + 1);
    pix[0] = last[0] = rows[0] = runs[0] = 0;
    bytes[0] = 0;
    long cmin = LONG_MAX, cmax = LONG_MIN;
    for (size_t j = 0; j < nj; j++) {
      const sw_enc_row *er = &e->rows[k * nj + j];
      int64_t p = 0, l = 0;
      uint64_t b = 0;
      if (er->nruns > 0) {
        const sw_run *f = &er->runs[0], *z = &er->runs[er->nruns - 1];
        long end = (long)z->start + (long)z->len - 1;
        p = (int64_t)er->ncols - (int64_t)er->nruns;
        l = end == ni - 1;
        b = sw_encoding_row_bytes(er, e->depth);
        cmin = (long)f->start < cmin ? (long)f->start : cmin;
        cmax = end > cmax ? end : cmax;
      }
      pix[j + 1] = pix[j] + p;
      last[j + 1] = last[j] + l;
      rows[j + 1] = rows[j] + (er->nruns > 0);
      runs[j + 1] = runs[j] + (int64_t)er->nruns;
      bytes[j + 1] = bytes[j] + b;
    }
    ax->cmin[k] = cmin;
    ax->cmax[k] = cmax;
  }
  ax->enc = e;
  return 0;
}

uint64_t
sw_planes_bytes(const sw_planes_axis *ax, size_t k, long lo, long hi)
{
  if (hi <= lo)
    return 0;
  const uint64_t *b = ax->bytes + k * (ax->enc->n[1] + 1);
  return b[hi] - b[lo];
}

void
sw_planes_frame_free(sw_planes_frame *fr)
{
  free(fr->pl);
  free(fr->cost);
  free(fr->prefix);
  free(fr->samp);
  free(fr->sprefix);
  memset(fr, 0, sizeof *fr);
}

/* The first scanline of [lo, hi) at which `high` (0: the row is inside or
 * past the top, 1: past the top) holds, by bisection: the row is monotone
 * in v.  hi when none. */
static int32_t
sw__first(const sw_planes_one *p, long nj, int32_t lo, int32_t hi, int high)
{
  while (lo < hi) {
    int32_t mid = lo + (hi - lo) / 2;
    double y = (double)mid * p->inv1 + p->o1;
    long r = (long)(y + SW_FACTOR_SNAP + 1.0) - 1;
    int past = r > nj - 1 || (r == nj - 1 && y - (double)r > SW_FACTOR_SNAP);
    if (high ? past : (r >= 0))
      hi = mid;
    else
      lo = mid + 1;
  }
  return lo;
}

/* Whether x is this far from a whole number: then rounding (positions
 * below 2^20, errors below 2^-30) cannot move a floor or a ceiling. */
static int
sw__clear(double x)
{
  const double ph = x - floor(x);
  return fabs(x) < 1048576.0 && ph > 1e-9 && ph < 1.0 - 1e-9;
}

/* Whether plane p is planned by prefix sums (sw_planes_one): sets s0, s1,
 * c and dlast.  o0 is its horizontal offset. */
static int
sw__fast_plane(sw_planes_one *p, const sw_planes_axis *ax, const sw_factor *f, double o0)
{
  const double S0 = f->scale[0], S1 = f->scale[1];
  if (S0 != floor(S0) || S1 != floor(S1) || S0 > 64.0 || S1 > SW_PLANES_MAX_SCALE ||
      p->inv1 != 1.0 / S1)
    return 0;
  p->s0 = (int)S0;
  p->s1 = (int)S1;
  if (p->va >= p->vb)
    return 1;   /* samples nothing */
  const long nj = (long)f->n[1];
  for (int rho = 0; rho < p->s1; rho++) {
    if (!sw__clear((double)rho * p->inv1 + p->o1 + SW_FACTOR_SNAP))
      return 0;
    const int32_t v = p->va + ((rho - p->va % p->s1) % p->s1 + p->s1) % p->s1;
    if (v >= p->vb)
      continue;   /* no scanline of this class samples it */
    const int32_t w = v + (p->vb - 1 - v) / p->s1 * p->s1;   /* its last */
    p->c[rho] = sw_partition_row_at(v, p->inv1, p->o1, nj) - (v - rho) / p->s1;
    if (sw_partition_row_at(w, p->inv1, p->o1, nj) != (w - rho) / p->s1 + p->c[rho])
      return 0;
  }
  const long ni = (long)f->n[0], cmin = ax->cmin[p->k], cmax = ax->cmax[p->k];
  if (cmin > cmax)
    return 1;   /* an empty layer */
  if (cmax > ni - 1)
    return 0;
  sw_partition_span sp;
  sw_partition_span_init(&sp, o0, S0);
  if (sp.unit) {
    if (cmin - sp.ubase < 0 || cmax - sp.ubase > (long)f->width - 1)
      return 0;
    p->dlast = sp.uw > 0.0f;
    return 1;
  }
  /* s0 pixels a cell (sw_partition_run_span's ceilings are then whole
   * steps apart), the runs' first and last pixels inside the scanline. */
  if (!sw__clear((-SW_FACTOR_SNAP - o0) * S0) || !sw__clear((SW_FACTOR_SNAP - o0) * S0))
    return 0;
  if (ceil(((double)cmin - SW_FACTOR_SNAP - o0) * S0) < 0.0)
    return 0;
  uint32_t ua, ub;
  /* Every cell but the last inside the scanline; the last one's pixels,
   * clipped to it as they may be, are counted on their own (nlast). */
  const long cin = cmax < ni - 2 ? cmax : ni - 2;
  if (cin >= cmin && (long)ceil(((double)cin + 1.0 - SW_FACTOR_SNAP - o0) * S0) - 1 >
                         (long)f->width - 1)
    return 0;
  /* A run that reaches the last cell ends at its floor, not a whole cell. */
  uint32_t nlast = ni >= 2 ? sw_partition_run_span(&sp, ni - 1, ni - 1, ni, (uint32_t)f->width,
                                                   &ua, &ub)
                           : 0;
  p->dlast = (long)p->s0 - (long)nlast;
  return 1;
}

int
sw_planes_frame_set(sw_planes_frame *fr, const sw_planes_axis *ax, const sw_factor *f,
                    const sw_slice_place *place, int substeps, const double *cost,
                    const sw_cost_model *model, sw_diag *diag)
{
  const sw_encoding *e = ax->enc;
  const int nsub = e->depth == 1 ? 1 : (substeps > 1 ? substeps : 1);
  const size_t H = (size_t)f->height, most = e->layers * (size_t)(nsub + 1);
  if (sw_grow((void **)&fr->pl, &fr->pl_cap, most ? most : 1, sizeof *fr->pl))
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
  fr->ax = ax;
  fr->height = f->height;
  fr->npl = 0;
  fr->tau.n = 0;
  fr->tau.rest = 0;
  fr->has_samp = 0;
  fr->unit = cost == NULL;
  if (model != NULL)
    fr->model = *model;
  else
    sw_cost_model_samples(&fr->model);
  const long nj = (long)f->n[1];
  /* The planes in ray order, as composite.c walks them (sw_partition.c's
   * iterator): the last layer in ray order has the closing sample. */
  for (size_t li = 0; li < e->layers; li++) {
    const int last = li == e->layers - 1;
    const size_t k = f->k_step > 0 ? li : e->layers - 1 - li;
    for (int m = 0; m < sw_partition_nsamp(e->depth, nsub, last); m++) {
      const double fk = sw_partition_fk(f, e->depth, nsub, m);
      sw_planes_one *p = &fr->pl[fr->npl++];
      memset(p, 0, sizeof *p);
      p->k = (int32_t)k;
      p->inv1 = place[k].inv[1];
      p->o1 = place[k].o[1] + fk * f->sh[1];
      p->va = sw__first(p, nj, 0, f->height, 0);
      p->vb = sw__first(p, nj, p->va, f->height, 1);
      if (fr->unit && !sw__fast_plane(p, ax, f, place[k].o[0] + fk * f->sh[0]))
        fr->unit = 0;
    }
  }
  if (fr->unit)
    return 0;
  if (sw_grow((void **)&fr->cost, &fr->cost_cap, H + 1, sizeof *fr->cost) ||
      sw_grow((void **)&fr->prefix, &fr->prefix_cap, H + 1, sizeof *fr->prefix))
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
  if (cost == NULL && (sw_grow((void **)&fr->samp, &fr->samp_cap, H + 1, sizeof *fr->samp) ||
                       sw_grow((void **)&fr->sprefix, &fr->sprefix_cap, H + 1,
                               sizeof *fr->sprefix)))
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
  if (cost != NULL) {
    memcpy(fr->cost, cost, H * sizeof *cost);
  } else if (sw_cost_model_is_samples(&fr->model)) {
    sw_partition_costs(e, f, place, substeps, fr->cost);
    memcpy(fr->samp, fr->cost, H * sizeof *fr->samp);
  } else {
    /* The terms of every scanline, then their cost: in the prefix's room
     * (SW_COST_TERMS of it, grown here) before the prefix is taken. */
    if (sw_grow((void **)&fr->prefix, &fr->prefix_cap, (size_t)SW_COST_TERMS * (H + 1),
                sizeof *fr->prefix))
      return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
    sw_partition_cost_terms(e, f, place, substeps, fr->prefix);
    sw_cost_model_apply(&fr->model, fr->prefix, (int)H, fr->cost);
    memcpy(fr->samp, fr->prefix + (size_t)SW_COST_SAMPLES * H, H * sizeof *fr->samp);
  }
  if (cost == NULL) {
    fr->has_samp = 1;
    fr->sprefix[0] = 0.0;
    for (size_t v = 0; v < H; v++)
      fr->sprefix[v + 1] = fr->sprefix[v] + fr->samp[v];
  }
  fr->prefix[0] = 0.0;
  for (size_t v = 0; v < H; v++)
    fr->prefix[v + 1] = fr->prefix[v] + fr->cost[v];
  return 0;
}

static inline int32_t
sw__clamp(int32_t v, int32_t lo, int32_t hi)
{
  return v < lo ? lo : (v > hi ? hi : v);
}

/* The terms of scanlines [v0, v1) on a prefix-sum frame (clamped to its
 * planes): samples counted, rows and runs. */
static void
sw__unit_terms(const sw_planes_frame *fr, int v0, int v1, int64_t *samples, int64_t *rows_out,
               int64_t *runs_out)
{
  const size_t stride = fr->ax->enc->n[1] + 1;
  int64_t S = 0, R = 0, U = 0;
  for (size_t i = 0; i < fr->npl; i++) {
    const sw_planes_one *p = &fr->pl[i];
    int32_t a = sw__clamp(v0, p->va, p->vb), b = sw__clamp(v1, p->va, p->vb);
    if (a >= b)
      continue;
    const int64_t *pix = fr->ax->pix + (size_t)p->k * stride;
    const int64_t *last = fr->ax->last + (size_t)p->k * stride;
    const int64_t *rows = fr->ax->rows + (size_t)p->k * stride;
    const int64_t *runs = fr->ax->runs + (size_t)p->k * stride;
    for (int rho = 0; rho < p->s1; rho++) {
      /* The scanlines s1 * q + rho in [a, b): q in [q0, q1). */
      const long q0 = a - rho > 0 ? (a - rho + p->s1 - 1) / p->s1 : 0;
      const long q1 = b - rho > 0 ? (b - rho + p->s1 - 1) / p->s1 : 0;
      if (q0 >= q1)
        continue;
      const long r0 = q0 + p->c[rho], r1 = q1 + p->c[rho];
      S += p->s0 * (pix[r1] - pix[r0]) - p->dlast * (last[r1] - last[r0]);
      R += rows[r1] - rows[r0];
      U += runs[r1] - runs[r0];
    }
  }
  *samples = S;
  *rows_out = R;
  *runs_out = U;
}

/* The samples of [v0, v1) (S of them counted) times the frame's factor,
 * in 1/SW_PLANES_TAU_ONE samples: each segment's counted samples times
 * its factor, the rest's times `rest`; whole numbers. */
static double
sw__weighed(const sw_planes_frame *fr, int v0, int v1, double S)
{
  const sw_planes_tau *t = &fr->tau;
  const double base = t->rest > 0 ? t->rest : SW_PLANES_TAU_ONE;
  double w = base * S;
  for (int i = 0; i < t->n; i++) {
    const int a = t->v0[i] > v0 ? t->v0[i] : v0, b = t->v1[i] < v1 ? t->v1[i] : v1;
    if (a < b)
      w += (t->tau[i] - base) * sw_planes_samples(fr, a, b);
  }
  return w;
}

double
sw_planes_cost(const sw_planes_frame *fr, int v0, int v1)
{
  v0 = v0 < 0 ? 0 : v0;
  v1 = v1 > fr->height ? fr->height : v1;
  if (v1 <= v0)
    return 0.0;
  if (!fr->unit)
    return fr->prefix[v1] - fr->prefix[v0];
  const int64_t *q = fr->model.q;
  int64_t S, R, U;
  sw__unit_terms(fr, v0, v1, &S, &R, &U);
  /* In 1/SW_COST_ONE samples: exact, as the per-scanline costs' sums. */
  const int64_t rest = q[SW_COST_LINES] * (int64_t)(v1 - v0) + q[SW_COST_ROWS] * R +
                       q[SW_COST_RUNS] * U;
  const sw_planes_tau *t = &fr->tau;
  if (t->rest == 0 && t->n == 0)
    return (double)(rest + q[SW_COST_SAMPLES] * S) / SW_COST_ONE;
  /* With the factor: in 1/(SW_COST_ONE * SW_PLANES_TAU_ONE) samples, still
   * exact sums of integers (below 2^53). */
  const double tS = sw__weighed(fr, v0, v1, (double)S);
  return ((double)rest * SW_PLANES_TAU_ONE + (double)q[SW_COST_SAMPLES] * tS) /
         (SW_COST_ONE * (double)SW_PLANES_TAU_ONE);
}

double
sw_planes_samples(const sw_planes_frame *fr, int v0, int v1)
{
  v0 = v0 < 0 ? 0 : v0;
  v1 = v1 > fr->height ? fr->height : v1;
  if (!fr->unit && !fr->has_samp)
    return -1.0;
  if (v1 <= v0)
    return 0.0;
  if (!fr->unit)
    return fr->sprefix[v1] - fr->sprefix[v0];
  int64_t S, R, U;
  sw__unit_terms(fr, v0, v1, &S, &R, &U);
  return (double)S;
}

double
sw_planes_samples_weighed(const sw_planes_frame *fr, int v0, int v1)
{
  const double S = sw_planes_samples(fr, v0, v1);
  const sw_planes_tau *t = &fr->tau;
  if (!(S > 0) || (t->rest == 0 && t->n == 0))
    return S;
  return sw__weighed(fr, v0, v1, S) / SW_PLANES_TAU_ONE;
}

int
sw_planes_frame_tau(sw_planes_frame *fr, const sw_planes_tau *tau)
{
  fr->tau.n = 0;
  fr->tau.rest = 0;
  if ((!fr->unit && !fr->has_samp) || tau == NULL || tau->n < 0 || tau->n > SW_PLANES_TAU_SEGS ||
      tau->rest < 0 || tau->rest > SW_PLANES_TAU_MAX)
    return SW_EINVAL;
  for (int i = 0; i < tau->n; i++)
    if (tau->v0[i] < (i ? tau->v1[i - 1] : 0) || tau->v1[i] <= tau->v0[i] ||
        tau->v1[i] > fr->height || tau->tau[i] < 1 || tau->tau[i] > SW_PLANES_TAU_MAX)
      return SW_EINVAL;
  fr->tau = *tau;
  if (fr->unit)
    return 0;
  /* Per-scanline costs: each scanline's samples term weighed, the prefix
   * taken again (exact: multiples of 1/(SW_COST_ONE * SW_PLANES_TAU_ONE)). */
  const double qs = (double)fr->model.q[SW_COST_SAMPLES] / SW_COST_ONE;
  const int32_t base = tau->rest > 0 ? tau->rest : SW_PLANES_TAU_ONE;
  for (int i = -1; i < tau->n; i++) {
    const int a = i < 0 ? 0 : tau->v0[i], b = i < 0 ? fr->height : tau->v1[i];
    const int32_t t = i < 0 ? base : tau->tau[i];
    const int32_t was = i < 0 ? SW_PLANES_TAU_ONE : base;
    if (t == was)
      continue;
    for (int v = a; v < b; v++)
      fr->cost[v] += qs * fr->samp[v] * (double)(t - was) / SW_PLANES_TAU_ONE;
  }
  for (int v = 0; v < fr->height; v++)
    fr->prefix[v + 1] = fr->prefix[v] + fr->cost[v];
  return 0;
}

void
sw_planes_strip_rows(const sw_planes_frame *fr, int v0, int v1, sw_rowspan *span)
{
  const sw_encoding *e = fr->ax->enc;
  const long nj = (long)e->n[1];
  for (size_t k = 0; k < e->layers; k++)
    span[k] = (sw_rowspan){ 0, 0 };
  for (size_t i = 0; i < fr->npl; i++) {
    const sw_planes_one *p = &fr->pl[i];
    int32_t a = v0 > p->va ? v0 : p->va, b = v1 < p->vb ? v1 : p->vb;
    if (a >= b)
      continue;
    /* Steps of at most one row: the rows from the first to the last. */
    int32_t lo = (int32_t)sw_partition_row_at(a, p->inv1, p->o1, nj);
    int32_t hi = (int32_t)sw_partition_row_at(b - 1, p->inv1, p->o1, nj) + 1;
    sw_rowspan *s = &span[p->k];
    if (s->hi <= s->lo) {
      *s = (sw_rowspan){ lo, hi };
    } else {
      /* A slab's sub-samples are within a row of each other: the union of
       * their intervals is one interval. */
      s->lo = lo < s->lo ? lo : s->lo;
      s->hi = hi > s->hi ? hi : s->hi;
    }
  }
}

/* P(i): the cost of the first i scanlines from v0 (i when `unit`). */
static double
sw__P(const sw_planes_frame *fr, int v0, int i, int unit)
{
  return unit ? (double)i : sw_planes_cost(fr, v0, v0 + i);
}

/* The least i in [lo, hi) with P(i + 1) > x; hi when none. */
static int
sw__first_above(const sw_planes_frame *fr, int v0, int unit, int lo, int hi, double x)
{
  while (lo < hi) {
    int mid = lo + (hi - lo) / 2;
    if (sw__P(fr, v0, mid + 1, unit) > x)
      hi = mid;
    else
      lo = mid + 1;
  }
  return lo;
}

int
sw_planes_weighted(sw_strip *out, int p, const sw_planes_frame *fr, int v0, int v1,
                   const double *speed)
{
  /* sw_partition.c's sweep (sw__split), with each scan along the items
   * replaced by a bisection on the prefix: the same comparisons on the
   * same exact sums, so the same strips. */
  const int n = v1 - v0;
  if (p < 1 || n < 0)
    return SW_EINVAL;
  double total = sw_planes_cost(fr, v0, v1);
  const int unit = !(total > 0.0);
  if (unit)
    total = (double)n;
  double ssum;
  int last_pos;
  if (sw_partition_speeds(speed, p, &ssum, &last_pos) != 0)
    return SW_EINVAL;
  int b = 0, flat = 0, prev = 0;
  double cum = 0.0;
  for (int w = 0; w < p; w++) {
    double s = speed != NULL ? speed[w] : 1.0;
    if (!(s > 0.0)) {
      out[w] = (sw_strip){ prev, prev };
      continue;
    }
    if (w == last_pos) {
      out[w] = (sw_strip){ prev, n };
      prev = n;
      continue;
    }
    cum += s;
    const double T = total * (cum / ssum);
    /* b: the first item past b whose end passes T.  flat: the first
     * index with P == P(b), when a positive cost was passed on the way. */
    const int b0 = b;
    b = sw__first_above(fr, v0, unit, b, n, T);
    const double Pb = sw__P(fr, v0, b, unit);
    if (b > b0) {
      int g = b0, h = b;   /* the least g in [b0, b] with P(g) == P(b) */
      while (g < h) {
        int mid = g + (h - g) / 2;
        if (sw__P(fr, v0, mid, unit) >= Pb)
          h = mid;
        else
          g = mid + 1;
      }
      if (g > b0)
        flat = g;
    }
    int lo = flat > prev ? flat : prev, cut;
    const double cb = b < n ? sw__P(fr, v0, b + 1, unit) - Pb : 0.0;
    if (b == n || T - Pb <= Pb + cb - T) {
      cut = lo + (b - lo) / 2;   /* the middle of the zero-cost run ending at b */
    } else {
      /* e2: the first item after b with a cost. */
      int e2 = unit ? b + 1 : sw__first_above(fr, v0, 0, b + 1, n, Pb + cb);
      cut = b + 1 + (e2 - (b + 1)) / 2;
    }
    if (cut < prev)
      cut = prev;
    out[w] = (sw_strip){ prev, cut };
    prev = cut;
  }
  return 0;
}
