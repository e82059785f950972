/* partition.c: per-scanline costs, rows needed, strip partitions (m3, m4,
 * weighted), worker speeds, merging, "over", and the slice/volume partition
 * logic of m1 and m2.  m1's binary-swap schedule is bswap.c.
 *
 * Everything here walks the sample planes exactly as composite.c does (layers
 * in ray order, sub-samples within a slab) and clips with the same
 * arithmetic (sw_partition_row_at, sw_partition_run_span), so a strip's cost
 * and rows are those of the compositor, not an estimate of them.
 */
#include "sw_partition.h"

#include <math.h>
#include <string.h>

#include "sw_error.h"

sw_partition_method
sw_partition_method_from_name(const char *name)
{
  static const char *const names[] = { "m1", "m2", "m3", "m4", "weighted" };
  if (name == NULL)
    return SW_PARTITION_UNKNOWN;
  for (int i = 0; i < 5; i++)
    if (strcmp(name, names[i]) == 0)
      return (sw_partition_method)(SW_PARTITION_M1 + i);
  return SW_PARTITION_UNKNOWN;
}

const char *
sw_partition_method_name(sw_partition_method m)
{
  switch (m) {
  case SW_PARTITION_M1: return "m1";
  case SW_PARTITION_M2: return "m2";
  case SW_PARTITION_M3: return "m3";
  case SW_PARTITION_M4: return "m4";
  case SW_PARTITION_WEIGHTED: return "weighted";
  default: return "unknown";
  }
}

/* One sample plane: layer k, offsets of sub-sample m in it. */
typedef struct {
  long k;
  double o0, o1;
} sw__plane;

/* The planes of a frame in ray order, as composite.c walks them. */
typedef struct {
  const sw_encoding *e;
  const sw_factor *f;
  const sw_slice_place *place;
  int nsub;
  long li;   /* layer in ray order */
  int m;     /* sub-sample in the layer */
} sw__planes;

static void
sw__planes_init(sw__planes *it, const sw_encoding *e, const sw_factor *f,
                const sw_slice_place *place, int substeps)
{
  it->e = e;
  it->f = f;
  it->place = place;
  it->nsub = e->depth == 1 ? 1 : (substeps > 1 ? substeps : 1);
  it->li = 0;
  it->m = 0;
}

static int
sw__planes_next(sw__planes *it, sw__plane *pl)
{
  const long layers = (long)it->e->layers;
  const int depth = it->e->depth;
  while (it->li < layers) {
    const int last = it->li == layers - 1;
    if (it->m < sw_partition_nsamp(depth, it->nsub, last)) {
      const sw_factor *f = it->f;
      const long k = f->k_step > 0 ? it->li : layers - 1 - it->li;
      const sw_slice_place *p = &it->place[k];
      const double fk = sw_partition_fk(f, depth, it->nsub, it->m);
      pl->k = k;
      pl->o0 = p->o[0] + fk * f->sh[0];
      pl->o1 = p->o[1] + fk * f->sh[1];
      it->m++;
      return 1;
    }
    it->li++;
    it->m = 0;
  }
  return 0;
}

/* Pixels of one row's runs in a plane. */
static double
sw__row_pixels(const sw_enc_row *er, const sw_factor *f, const sw_partition_span *sp)
{
  const long ni = (long)f->n[0];
  const uint32_t W = (uint32_t)f->width;
  if (er->nruns == 0)
    return 0.0;
  if (sp->unit) {
    /* One pixel per cell: a run of len cells is len pixels, less the last
     * cell's when it is open at the far side (as sw_partition_run_span
     * counts), as long as the row's runs lie inside the scanline.  The
     * cells are the row's code columns, one fewer per run. */
    const sw_run *first = &er->runs[0], *last = &er->runs[er->nruns - 1];
    long c1 = (long)last->start + (long)last->len - 1;
    if (c1 > ni - 1)
      c1 = ni - 1;
    if ((long)first->start - sp->ubase >= 0 && c1 - sp->ubase <= (long)W - 1 &&
        (long)last->start + (long)last->len - 1 <= ni - 1)
      return (double)(er->ncols - er->nruns) - (double)(c1 == ni - 1 && sp->uw > 0.0f);
  }
  uint64_t n = 0;
  for (uint32_t i = 0; i < er->nruns; i++) {
    const sw_run *run = &er->runs[i];
    uint32_t ua, ub;
    n += sw_partition_run_span(sp, run->start, (long)run->start + (long)run->len - 1, ni, W,
                               &ua, &ub);
  }
  return (double)n;
}

/* Shared by the per-scanline and per-layer costs. */
static void
sw__costs(const sw_encoding *e, const sw_factor *f, const sw_slice_place *place, int substeps,
          double *by_v, double *by_layer)
{
  const long nj = (long)f->n[1];
  if (by_v != NULL)
    for (int v = 0; v < f->height; v++)
      by_v[v] = 0.0;
  if (by_layer != NULL)
    for (size_t k = 0; k < e->layers; k++)
      by_layer[k] = 0.0;
  sw__planes it;
  sw__plane pl;
  sw__planes_init(&it, e, f, place, substeps);
  while (sw__planes_next(&it, &pl)) {
    /* Scanlines hit rows in increasing order; each row's pixels are the same
     * for every scanline that hits it in this plane. */
    long last_r = -1;
    double pix = 0.0;
    const double pinv1 = place[pl.k].inv[1];
    sw_partition_span sp;
    sw_partition_span_init(&sp, pl.o0, f->scale[0]);
    for (long v = 0; v < f->height; v++) {
      long r = sw_partition_row_at(v, pinv1, pl.o1, nj);
      if (r < 0)
        continue;
      if (r != last_r) {
        pix = sw__row_pixels(&e->rows[(size_t)pl.k * (size_t)nj + (size_t)r], f, &sp);
        last_r = r;
      }
      if (by_v != NULL)
        by_v[v] += pix;
      if (by_layer != NULL)
        by_layer[pl.k] += pix;
    }
  }
}

void
sw_partition_cost_terms(const sw_encoding *e, const sw_factor *f, const sw_slice_place *place,
                        int substeps, double *terms)
{
  const long nj = (long)f->n[1];
  const size_t H = (size_t)f->height;
  double *S = terms, *R = terms + H, *U = terms + 2 * H, *L = terms + 3 * H;
  sw__costs(e, f, place, substeps, S, NULL);
  for (size_t v = 0; v < H; v++)
    R[v] = U[v] = 0.0, L[v] = 1.0;
  sw__planes it;
  sw__plane pl;
  sw__planes_init(&it, e, f, place, substeps);
  while (sw__planes_next(&it, &pl)) {
    const double pinv1 = place[pl.k].inv[1];
    for (long v = 0; v < f->height; v++) {
      long r = sw_partition_row_at(v, pinv1, pl.o1, nj);
      if (r < 0)
        continue;
      const sw_enc_row *er = &e->rows[(size_t)pl.k * (size_t)nj + (size_t)r];
      if (er->nruns == 0)
        continue;
      R[v] += 1.0;
      U[v] += (double)er->nruns;
    }
  }
}

void
sw_partition_costs(const sw_encoding *e, const sw_factor *f, const sw_slice_place *place,
                   int substeps, double *cost)
{
  sw__costs(e, f, place, substeps, cost, NULL);
}

void
sw_partition_layer_costs(const sw_encoding *e, const sw_factor *f, const sw_slice_place *place,
                         int substeps, double *cost)
{
  sw__costs(e, f, place, substeps, NULL, cost);
}

size_t
sw_partition_rows_for_strip(const sw_encoding *e, const sw_factor *f,
                            const sw_slice_place *place, int substeps, int v0, int v1,
                            uint8_t *need)
{
  const long nj = (long)f->n[1];
  size_t marked = 0;
  memset(need, 0, e->nrows);
  if (v0 < 0)
    v0 = 0;
  if (v1 > f->height)
    v1 = f->height;
  sw__planes it;
  sw__plane pl;
  sw__planes_init(&it, e, f, place, substeps);
  while (sw__planes_next(&it, &pl)) {
    for (long v = v0; v < v1; v++) {
      long r = sw_partition_row_at(v, place[pl.k].inv[1], pl.o1, nj);
      if (r < 0)
        continue;
      size_t row = (size_t)pl.k * (size_t)nj + (size_t)r;
      if (!need[row] && e->rows[row].nruns != 0) {
        need[row] = 1;
        marked++;
      }
    }
  }
  return marked;
}

size_t
sw_partition_rows_missing(uint8_t *missing, const uint8_t *need, const uint8_t *has,
                          size_t nrows)
{
  size_t n = 0;
  for (size_t i = 0; i < nrows; i++) {
    missing[i] = need[i] && !has[i];
    n += missing[i];
  }
  return n;
}

int
sw_partition_equal(sw_strip *out, int p, int height)
{
  if (p < 1 || height < 0)
    return SW_EINVAL;
  for (int w = 0; w < p; w++) {
    out[w].v0 = (int)((long long)w * height / p);
    out[w].v1 = (int)((long long)(w + 1) * height / p);
  }
  return 0;
}

/* Item i's cost: in reverse order when `reverse`, 1 when `unit`. */
static double
sw__cost_at(const double *cost, int n, int reverse, int unit, int i)
{
  if (unit)
    return 1.0;
  return cost[reverse ? n - 1 - i : i];
}

/* The weighted split over n items, optionally read back to front. */
static int
sw__split(sw_strip *out, int p, const double *cost, int n, int reverse, const double *speed)
{
  if (p < 1 || n < 0)
    return SW_EINVAL;
  double total = 0.0;
  if (cost != NULL)
    for (int i = 0; i < n; i++) {
      if (!(cost[i] >= 0.0) || !isfinite(cost[i]))
        return SW_EINVAL;
      total += cost[i];
    }
  const int unit = cost == NULL || !(total > 0.0);
  if (unit)
    total = (double)n;
  double ssum;
  int last_pos;
  if (sw_partition_speeds(speed, p, &ssum, &last_pos) != 0)
    return SW_EINVAL;

  /* Sweep: P(b) <= target < P(b+1); flat is the first index with P == P(b). */
  int b = 0, flat = 0, prev = 0;
  double Pb = 0.0, cum = 0.0;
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
    while (b < n) {
      double c = sw__cost_at(cost, n, reverse, unit, b);
      if (Pb + c > T)
        break;
      Pb += c;
      b++;
      if (c > 0.0)
        flat = b;
    }
    int lo = flat > prev ? flat : prev, cut;
    if (b == n || T - Pb <= Pb + sw__cost_at(cost, n, reverse, unit, b) - T) {
      cut = lo + (b - lo) / 2;   /* the middle of the zero-cost run ending at b */
    } else {
      int e2 = b + 1;
      while (e2 < n && sw__cost_at(cost, n, reverse, unit, e2) == 0.0)
        e2++;
      cut = b + 1 + (e2 - (b + 1)) / 2;
    }
    if (cut < prev)
      cut = prev;
    out[w] = (sw_strip){ prev, cut };
    prev = cut;
  }
  return 0;
}

int
sw_partition_speeds(const double *speed, int p, double *ssum, int *last)
{
  *ssum = 0.0;
  *last = -1;
  for (int w = 0; w < p; w++) {
    double s = speed != NULL ? speed[w] : 1.0;
    if (!(s >= 0.0) || !isfinite(s))
      return SW_EINVAL;
    if (s > 0.0) {
      *ssum += s;
      *last = w;
    }
  }
  return *last < 0 ? SW_EINVAL : 0;
}

int
sw_partition_fixed_speeds(double *eff, const double *speed, const double *fixed_ms, int p,
                          double total)
{
  double ssum;
  int last;
  if (p < 1 || sw_partition_speeds(speed, p, &ssum, &last) != 0 || !(total >= 0.0) ||
      !isfinite(total))
    return SW_EINVAL;
  int any = 0;
  for (int w = 0; w < p; w++) {
    if (fixed_ms == NULL)
      break;
    if (!(fixed_ms[w] >= 0.0) || !isfinite(fixed_ms[w]))
      return SW_EINVAL;
    any |= fixed_ms[w] > 0.0 && (speed == NULL || speed[w] > 0.0);
  }
  if (!any || !(total > 0.0)) {   /* nothing fixed, or nothing to split */
    for (int w = 0; w < p; w++)
      eff[w] = speed != NULL ? speed[w] : 1.0;
    return 0;
  }
  /* sum over the free workers of (T - a) s, plus FLOOR T s over the held
   * ones, is total: T = (total + sum a s) / (sum s + FLOOR sum' s).  Holding
   * one raises its work and so lowers T: at most p rounds. */
  uint8_t floored[256] = { 0 };
  if (p > 256)
    return SW_EINVAL;
  double T = 0.0;
  for (int round = 0; round <= p; round++) {
    double num = total, den = 0.0;
    for (int w = 0; w < p; w++) {
      double s = speed != NULL ? speed[w] : 1.0;
      if (!(s > 0.0))
        continue;
      if (floored[w]) {
        den += SW_PARTITION_FIXED_FLOOR * s;
      } else {
        num += fixed_ms[w] * s;
        den += s;
      }
    }
    T = num / den;
    int more = 0;
    for (int w = 0; w < p; w++) {
      double s = speed != NULL ? speed[w] : 1.0;
      if (s > 0.0 && !floored[w] && T - fixed_ms[w] < SW_PARTITION_FIXED_FLOOR * T) {
        floored[w] = 1;
        more = 1;
      }
    }
    if (!more)
      break;
  }
  for (int w = 0; w < p; w++) {
    double s = speed != NULL ? speed[w] : 1.0;
    eff[w] = !(s > 0.0) ? 0.0
             : floored[w] ? SW_PARTITION_FIXED_FLOOR * T * s
                          : (T - fixed_ms[w]) * s;
  }
  return 0;
}

int
sw_partition_weighted(sw_strip *out, int p, const double *cost, int n, const double *speed)
{
  return sw__split(out, p, cost, n, 0, speed);
}

int
sw_partition_strips_check(const sw_strip *s, int p, int height)
{
  int at = 0;
  for (int w = 0; w < p; w++) {
    if (s[w].v0 != at || s[w].v1 < s[w].v0 || s[w].v1 > height)
      return SW_EINVAL;
    at = s[w].v1;
  }
  return at == height ? 0 : SW_EINVAL;
}

int
sw_partition_strips_cover_once(const sw_strip *s, size_t n, int height)
{
  long long sum = 0;
  for (size_t a = 0; a < n; a++) {
    if (s[a].v0 < 0 || s[a].v1 < s[a].v0 || s[a].v1 > height)
      return SW_EINVAL;
    sum += s[a].v1 - s[a].v0;
    for (size_t b = 0; b < a; b++)
      if (s[a].v0 < s[b].v1 && s[b].v0 < s[a].v1)
        return SW_EINVAL;
  }
  /* Disjoint, inside [0, height) and as long as it: they cover it. */
  return sum == height ? 0 : SW_EINVAL;
}

void
sw_partition_footprint(const sw_encoding *e, const sw_factor *f, const sw_slice_place *place,
                       int substeps, sw_footprint_kind kind, double *area)
{
  const long nj = (long)f->n[1], ni = (long)f->n[0];
  const uint32_t W = (uint32_t)f->width;
  for (long v = 0; v < f->height; v++) {
    double lo = INFINITY, hi = -INFINITY, dens = 0.0;
    sw__planes it;
    sw__plane pl;
    sw__planes_init(&it, e, f, place, substeps);
    while (sw__planes_next(&it, &pl)) {
      if (sw_partition_row_at(v, place[pl.k].inv[1], pl.o1, nj) < 0)
        continue;
      uint32_t ua = 0, ub = 0;
      sw_partition_span sp;
      sw_partition_span_init(&sp, pl.o0, f->scale[0]);
      uint32_t n = sw_partition_run_span(&sp, 0, ni - 1, ni, W, &ua, &ub);
      if (n == 0)
        continue;
      dens += n;
      lo = fmin(lo, (double)ua);
      hi = fmax(hi, (double)ub);
    }
    if (kind == SW_FOOTPRINT_EXTENT)
      area[v] = hi >= lo ? hi - lo + 1.0 : 0.0;
    else
      area[v] = dens;
  }
}

void
sw_partition_speed_update(double *speed, double samples, double ms, double alpha)
{
  if (!(samples > 0.0) || !(ms > 0.0) || !isfinite(samples) || !isfinite(ms))
    return;
  if (!(alpha > 0.0 && alpha <= 1.0))
    alpha = SW_SPEED_ALPHA;
  double s = samples / ms;
  if (!(*speed > 0.0) || !isfinite(*speed))
    *speed = s;
  else
    *speed += alpha * (s - *speed);
}

void
sw_partition_merge_strip(float *inter, int width, int channels, int v0, int v1,
                         const float *strip)
{
  if (v1 <= v0)
    return;
  const size_t row = (size_t)width * (size_t)channels;
  memcpy(inter + (size_t)v0 * row, strip, (size_t)(v1 - v0) * row * sizeof *strip);
}

void
sw_partition_over(float *dst_c, float *dst_a, const float *fc, const float *fa, const float *bc,
                  const float *ba, size_t npix, int channels)
{
  for (size_t i = 0; i < npix; i++) {
    const float T = 1.0f - fa[i];
    const float a = fa[i] + T * ba[i];
    for (int c = 0; c < channels; c++) {
      size_t x = i * (size_t)channels + (size_t)c;
      dst_c[x] = fc[x] + T * bc[x];
    }
    dst_a[i] = a;
  }
}

void
sw_partition_over_rows(float *dst_c, float *dst_a, const float *fc, const float *fa,
                       const float *bc, const float *ba, int width, int channels, int v0, int v1)
{
  if (v1 <= v0)
    return;
  const size_t pix = (size_t)v0 * (size_t)width, cx = pix * (size_t)channels;
  sw_partition_over(dst_c + cx, dst_a + pix, fc + cx, fa + pix, bc + cx, ba + pix,
                    (size_t)(v1 - v0) * (size_t)width, channels);
}

int
sw_partition_slices(sw_strip *out, int p, int nlayers, int k_step, const double *layer_cost,
                    const double *speed)
{
  const int reverse = k_step < 0;
  int err = sw__split(out, p, layer_cost, nlayers, reverse, speed);
  if (err || !reverse)
    return err;
  /* Ranges in ray order -> layer indices. */
  for (int w = 0; w < p; w++) {
    int a = out[w].v0, b = out[w].v1;
    out[w].v0 = nlayers - b;
    out[w].v1 = nlayers - a;
  }
  return 0;
}

void
sw_partition_volume_strip(sw_strip *out, const sw_encoding *e, const sw_factor *f,
                          const sw_slice_place *place, int substeps, int j0, int j1)
{
  const long nj = (long)f->n[1];
  long lo = f->height, hi = -1;
  sw__planes it;
  sw__plane pl;
  sw__planes_init(&it, e, f, place, substeps);
  while (sw__planes_next(&it, &pl)) {
    for (long v = 0; v < f->height; v++) {
      long r = sw_partition_row_at(v, place[pl.k].inv[1], pl.o1, nj);
      if (r >= j0 && r < j1) {
        if (v < lo)
          lo = v;
        if (v > hi)
          hi = v;
      }
    }
  }
  *out = hi >= lo ? (sw_strip){ (int)lo, (int)hi + 1 } : (sw_strip){ 0, 0 };
}

void
sw_partition_volume_order(int *order, int p, const sw_factor *f)
{
  const int descending = f->sh[1] * (double)f->k_step < 0.0;
  for (int i = 0; i < p; i++)
    order[i] = descending ? p - 1 - i : i;
}
