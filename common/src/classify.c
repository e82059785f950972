/* classify.c: transfer-function tables and the per-axis cell encodings. */
#include "sw_classify.h"

#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

int
sw_classifier_init(sw_classifier *c, const sw_volume *vol, const sw_tf *tf,
                   size_t bins, sw_diag *diag)
{
  memset(c, 0, sizeof *c);
  if (tf->channels != 1 && tf->channels != 3)
    return sw_diag_set(diag, SW_EINVAL, "classify: transfer function has %d channels",
                       tf->channels);
  if (bins == 0)
    bins = SW_CLASSIFY_DEFAULT_BINS;
  if (bins < 2 || bins > SW_CLASSIFY_MAX_BINS)
    return sw_diag_set(diag, SW_ERANGE, "classify: table size %zu is outside [2, %d]",
                       bins, SW_CLASSIFY_MAX_BINS);
  double range = vol->vmax - vol->vmin;
  if (!isfinite(range) || range < 0)
    return sw_diag_set(diag, SW_ERANGE, "classify: volume value range is not finite");
  c->channels = tf->channels;
  c->vmin = vol->vmin;
  if (vol->type != SW_TYPE_FLOAT32 && range <= 65535.0)
    c->qscale = 1.0;   /* integer data: codes are the values themselves, exactly */
  else
    c->qscale = range > 0 ? 65535.0 / range : 1.0;
  c->qmax = (uint32_t)lrint(range * c->qscale);
  if (c->qmax == 0)
    bins = 1;
  c->bins = bins;
  c->tscale = c->qmax ? (float)((double)(bins - 1) / c->qmax) : 0.0f;

  c->alpha = malloc(bins * sizeof *c->alpha);
  c->color = malloc(bins * (size_t)c->channels * sizeof *c->color);
  if (!c->alpha || !c->color) {
    sw_classifier_destroy(c);
    return sw_diag_set(diag, SW_ENOMEM, "classify: out of memory for %zu bins", bins);
  }
  for (size_t b = 0; b < bins; b++) {
    double q = c->tscale > 0 ? (double)b / c->tscale : 0.0;
    double v = c->vmin + q / c->qscale;
    double col[3];
    sw_tf_eval(tf, v, &c->alpha[b], col);
    for (int ch = 0; ch < c->channels; ch++)
      c->color[b * (size_t)c->channels + (size_t)ch] = (float)col[ch];
  }
  return sw_classifier_finish(c, diag);
}

int
sw_classifier_finish(sw_classifier *c, sw_diag *diag)
{
  size_t bins = c->bins;
  c->nz_prefix = malloc((bins + 1) * sizeof *c->nz_prefix);
  /* Per-code views of the prefix counts, so that testing a cell is two
   * loads, and zero runs: maximal runs of bins with alpha 0, numbered in
   * order (a code whose bin has alpha > 0 gets -1). */
  c->nz_lo = malloc(((size_t)c->qmax + 1) * sizeof *c->nz_lo);
  c->nz_hi = malloc(((size_t)c->qmax + 1) * sizeof *c->nz_hi);
  c->zrun = malloc(((size_t)c->qmax + 1) * sizeof *c->zrun);
  if (!c->nz_prefix || !c->nz_lo || !c->nz_hi || !c->zrun) {
    sw_classifier_destroy(c);
    return sw_diag_set(diag, SW_ENOMEM, "classify: out of memory for %u codes", c->qmax + 1);
  }
  c->nz_prefix[0] = 0;
  for (size_t b = 0; b < bins; b++)
    c->nz_prefix[b + 1] = c->nz_prefix[b] + (c->alpha[b] > 0.0);
  for (uint32_t q = 0; q <= c->qmax; q++) {
    /* bin(q) exactly as the compositor rounds its samples; the clamp only
     * guards the bounds against a tscale from outside. */
    uint32_t b = (uint32_t)((float)q * c->tscale + 0.5f);
    if (b > bins - 1)
      b = (uint32_t)(bins - 1);
    c->nz_lo[q] = c->nz_prefix[b];
    c->nz_hi[q] = c->nz_prefix[b + 1];
    /* Bins below b with alpha > 0 separate the zero runs before b. */
    c->zrun[q] = c->alpha[b] > 0.0 ? -1 : (int32_t)c->nz_prefix[b];
  }
  return 0;
}

void
sw_classifier_destroy(sw_classifier *c)
{
  free(c->alpha);
  free(c->color);
  free(c->nz_prefix);
  free(c->nz_lo);
  free(c->nz_hi);
  free(c->zrun);
  c->zrun = NULL;
  c->nz_lo = NULL;
  c->nz_hi = NULL;
  c->alpha = NULL;
  c->color = NULL;
  c->nz_prefix = NULL;
}

void
sw_classifier_tables(const sw_classifier *c, double delta, float *full, float *half)
{
  size_t stride = 1 + (size_t)c->channels;
  for (size_t b = 0; b < c->bins; b++) {
    double a = c->alpha[b];
    double l = a < 1.0 ? log1p(-a) : -INFINITY;
    double af = a > 0 ? -expm1(delta * l) : 0.0;
    double ah = a > 0 ? -expm1(0.5 * delta * l) : 0.0;
    float *f = full + b * stride, *h = half + b * stride;
    f[0] = (float)af;
    h[0] = (float)ah;
    for (size_t ch = 0; ch < stride - 1; ch++) {
      double col = c->color[b * (stride - 1) + ch];
      f[1 + ch] = (float)(af * col);
      h[1 + ch] = (float)(ah * col);
    }
  }
}

uint16_t
sw_classifier_code(const sw_classifier *c, double v)
{
  double q = (v - c->vmin) * c->qscale;
  if (!(q > 0))
    return 0;
  if (q >= c->qmax)
    return (uint16_t)c->qmax;
  return (uint16_t)lrint(q);
}

/* Growable arrays for the encoder; elements are appended one run at a time. */
typedef struct {
  void *p;
  size_t n, cap, elem;
} sw__vec;

static int
sw__vec_reserve(sw__vec *v, size_t more)
{
  if (v->n + more <= v->cap)
    return 0;
  size_t cap = v->cap ? v->cap : 1024;
  while (cap < v->n + more) {
    if (cap > SIZE_MAX / 2 / v->elem)
      return SW_ENOMEM;
    cap *= 2;
  }
  void *p = realloc(v->p, cap * v->elem);
  if (p == NULL)
    return SW_ENOMEM;
  v->p = p;
  v->cap = cap;
  return 0;
}

/* One slice of the render grid, gathered in (i, j) order. */
typedef struct {
  size_t ni, nj;
  uint16_t *q;   /* ni*nj codes */
  float *g;      /* ni*nj*3 gradients, or NULL */
} sw__plane;

static uint16_t *sw__code_volume(const sw_volume *vol, const sw_classifier *c);

/* The whole volume as codes, once per encoding build: the gathers below
 * then read two bytes per sample instead of converting every time.  Freed
 * as soon as the encoding is built. */
uint16_t *
sw_classifier_code_volume(const sw_volume *vol, const sw_classifier *c)
{
  return sw__code_volume(vol, c);
}

static uint16_t *
sw__code_volume(const sw_volume *vol, const sw_classifier *c)
{
  size_t n = vol->nvoxels;
  uint16_t *q = malloc(n * sizeof *q);
  if (q == NULL)
    return NULL;
  /* Integer data whose range fits 16 bits: the code is v - vmin, exactly. */
  if (c->qscale == 1.0 && vol->type != SW_TYPE_FLOAT32) {
    const long off = (long)c->vmin;
    switch (vol->type) {
    case SW_TYPE_UINT8: {
      const uint8_t *p = vol->data;
      for (size_t i = 0; i < n; i++)
        q[i] = (uint16_t)((long)p[i] - off);
      return q;
    }
    case SW_TYPE_INT16: {
      const int16_t *p = vol->data;
      for (size_t i = 0; i < n; i++)
        q[i] = (uint16_t)((long)p[i] - off);
      return q;
    }
    default: {
      const uint16_t *p = vol->data;
      for (size_t i = 0; i < n; i++)
        q[i] = (uint16_t)((long)p[i] - off);
      return q;
    }
    }
  }
  switch (vol->type) {
  case SW_TYPE_UINT8: {
    const uint8_t *p = vol->data;
    for (size_t i = 0; i < n; i++)
      q[i] = sw_classifier_code(c, p[i]);
    break;
  }
  case SW_TYPE_INT16: {
    const int16_t *p = vol->data;
    for (size_t i = 0; i < n; i++)
      q[i] = sw_classifier_code(c, p[i]);
    break;
  }
  case SW_TYPE_UINT16: {
    const uint16_t *p = vol->data;
    for (size_t i = 0; i < n; i++)
      q[i] = sw_classifier_code(c, p[i]);
    break;
  }
  default: {
    const float *p = vol->data;
    for (size_t i = 0; i < n; i++)
      q[i] = sw_classifier_code(c, p[i]);
    break;
  }
  }
  return q;
}

/* Central difference along world axis a at sample x, in value units per
 * world unit (one-sided on the border, zero along a single-sample axis).
 * Computed on the codes, which are exact for integer data. */
static float
sw__diff(const sw_volume *vol, const uint16_t *q, const size_t x[3], const size_t st[3],
         int a, double qscale)
{
  size_t n = vol->dims[a];
  if (n < 2)
    return 0.0f;
  size_t base = x[0] * st[0] + x[1] * st[1] + x[2] * st[2];
  size_t lo = base, hi = base;
  double h = 2.0;
  if (x[a] == 0) {
    hi += st[a];
    h = 1.0;
  } else if (x[a] == n - 1) {
    lo -= st[a];
    h = 1.0;
  } else {
    lo -= st[a];
    hi += st[a];
  }
  return (float)(((double)q[hi] - (double)q[lo]) / (h * vol->spacing[a] * qscale));
}

static void
sw__gather(sw__plane *pl, const sw_volume *vol, const uint16_t *q, double qscale,
           const int perm[3], size_t k)
{
  const size_t st[3] = { 1, vol->dims[0], vol->dims[0] * vol->dims[1] };
  /* A single-sample axis has stride 0: its two render-grid samples are the
   * same voxel. */
  size_t sr[3];
  for (int a = 0; a < 3; a++)
    sr[a] = vol->dims[perm[a]] > 1 ? st[perm[a]] : 0;
  const uint16_t *qk = q + k * sr[2];
  for (size_t j = 0; j < pl->nj; j++) {
    const uint16_t *src = qk + j * sr[1];
    uint16_t *dst = pl->q + j * pl->ni;
    if (sr[0] == 1) {
      memcpy(dst, src, pl->ni * sizeof *dst);
    } else {
      for (size_t i = 0; i < pl->ni; i++)
        dst[i] = src[i * sr[0]];
    }
  }
  if (pl->g == NULL)
    return;
  for (size_t j = 0; j < pl->nj; j++) {
    for (size_t i = 0; i < pl->ni; i++) {
      size_t r[3] = { i, j, k };   /* render-grid (i, j, k) */
      size_t x[3];
      for (int a = 0; a < 3; a++) {
        size_t n = vol->dims[perm[a]];
        x[perm[a]] = r[a] < n ? r[a] : n - 1;   /* single samples are doubled */
      }
      float *g = pl->g + 3 * (j * pl->ni + i);
      for (int a = 0; a < 3; a++)
        g[a] = sw__diff(vol, q, x, st, a, qscale);
    }
  }
}

/* One thread's share of an encoding: layers [k0, k1) into its own arrays,
 * with row offsets relative to them; merged in layer order afterwards. */
typedef struct {
  const sw_volume *vol;
  const sw_classifier *c;
  const uint16_t *qv;
  const sw_encoding *e;    /* shape only */
  int with_grad;
  size_t k0, k1;
  sw__vec runs, cols, grad;
  size_t *row_run, *row_col;   /* (k1 - k0) * nj + 1 */
  size_t active_cells;
  int err;
} sw__enc_part;

static void *
sw__encode_part(void *arg)
{
  sw__enc_part *pt = arg;
  const sw_encoding *e = pt->e;
  const sw_classifier *c = pt->c;
  const int depth = e->depth, with_grad = pt->with_grad;
  const size_t ni = e->n[0], nj = e->n[1], plane_n = ni * nj;
  const size_t cw = 2 * (size_t)depth;
  sw__plane pl[2] = { { ni, nj, NULL, NULL }, { ni, nj, NULL, NULL } };
  int32_t *zc = malloc(ni * sizeof *zc);
  int ok = zc != NULL;
  for (int d = 0; d < depth && ok; d++) {
    pl[d].q = malloc(plane_n * sizeof *pl[d].q);
    if (with_grad)
      pl[d].g = malloc(plane_n * 3 * sizeof *pl[d].g);
    ok = pl[d].q && (!with_grad || pl[d].g);
  }
  if (!ok)
    goto fail;
  if (depth == 2)
    sw__gather(&pl[1], pt->vol, pt->qv, c->qscale, e->perm, pt->k0);
  for (size_t k = pt->k0; k < pt->k1; k++) {
    if (depth == 2) {
      /* Slab k spans slices k and k+1: reuse the last plane as the first. */
      sw__plane tmp = pl[0];
      pl[0] = pl[1];
      pl[1] = tmp;
      sw__gather(&pl[1], pt->vol, pt->qv, c->qscale, e->perm, k + 1);
    } else {
      sw__gather(&pl[0], pt->vol, pt->qv, c->qscale, e->perm, k);
    }
    for (size_t j = 0; j < nj; j++) {
      size_t row = (k - pt->k0) * nj + j;
      size_t jb = j + 1 < nj ? j + 1 : j;
      pt->row_run[row] = pt->runs.n;
      pt->row_col[row] = pt->cols.n;
      const uint16_t *t[2] = { pl[0].q + j * ni, pl[depth - 1].q + j * ni };
      const uint16_t *b[2] = { pl[0].q + jb * ni, pl[depth - 1].q + jb * ni };
      /* A column's zero run, or -1: the zero-alpha run of bins that holds
       * all of its codes (over its two rows and planes), if there is one.
       * Cell i (columns i and i+1; the last cell doubles column ni-1) is
       * transparent exactly when both columns sit in the same zero run:
       * then no bin between its smallest and largest code has alpha. */
      for (size_t x = 0; x < ni; x++) {
        int32_t z = c->zrun[t[0][x]];
        int same = c->zrun[b[0][x]] == z;
        for (int d = 1; d < depth; d++)
          same &= (c->zrun[t[d][x]] == z) & (c->zrun[b[d][x]] == z);
        zc[x] = same ? z : -1;
      }
      size_t i = 0;
      while (i < ni) {
        size_t start = i;
        while (i < ni && (zc[i] < 0 || zc[i] != zc[i + 1 < ni ? i + 1 : i]))
          i++;
        if (i > start) {
          size_t len = i - start;
          if (sw__vec_reserve(&pt->runs, 1) || sw__vec_reserve(&pt->cols, len + 1) ||
              (with_grad && sw__vec_reserve(&pt->grad, len + 1)))
            goto fail;
          ((sw_run *)pt->runs.p)[pt->runs.n++] = (sw_run){ (uint32_t)start, (uint32_t)len };
          for (size_t x = start; x <= start + len; x++) {
            size_t xc = x < ni ? x : ni - 1;
            uint16_t *q = (uint16_t *)pt->cols.p + cw * pt->cols.n++;
            float *g = with_grad ? (float *)pt->grad.p + 3 * cw * pt->grad.n++ : NULL;
            for (int d = 0; d < depth; d++) {
              q[2 * d] = t[d][xc];
              q[2 * d + 1] = b[d][xc];
              if (g != NULL) {
                memcpy(g + 6 * d, pl[d].g + 3 * (j * ni + xc), 3 * sizeof *g);
                memcpy(g + 6 * d + 3, pl[d].g + 3 * (jb * ni + xc), 3 * sizeof *g);
              }
            }
          }
          pt->active_cells += len;
        }
        while (i < ni && zc[i] >= 0 && zc[i] == zc[i + 1 < ni ? i + 1 : i])
          i++;
      }
    }
  }
  pt->row_run[(pt->k1 - pt->k0) * nj] = pt->runs.n;
  pt->row_col[(pt->k1 - pt->k0) * nj] = pt->cols.n;
  goto done;
fail:
  pt->err = SW_ENOMEM;
done:
  free(zc);
  for (int d = 0; d < 2; d++) {
    free(pl[d].q);
    free(pl[d].g);
  }
  return NULL;
}

int
sw_encoding_build(sw_encoding **out, const sw_volume *vol,
                  const sw_classifier *c, int axis, int depth, int with_grad,
                  sw_diag *diag)
{
  return sw_encoding_build_mt(out, vol, c, axis, depth, with_grad, 1, NULL, diag);
}

#define SW__ENC_MAX_THREADS 64

int
sw_encoding_build_mt(sw_encoding **out, const sw_volume *vol,
                     const sw_classifier *c, int axis, int depth, int with_grad,
                     int threads, const uint16_t *codes, sw_diag *diag)
{
  *out = NULL;
  if (axis < 0 || axis > 2 || depth < 1 || depth > 2)
    return sw_diag_set(diag, SW_EINVAL, "encode: axis %d, depth %d", axis, depth);
  sw_encoding *e = calloc(1, sizeof *e);
  if (e == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "encode: out of memory");
  e->axis = axis;
  e->depth = depth;
  e->perm[0] = (axis + 1) % 3;
  e->perm[1] = (axis + 2) % 3;
  e->perm[2] = axis;
  for (int a = 0; a < 3; a++)
    e->n[a] = vol->dims[e->perm[a]] > 1 ? vol->dims[e->perm[a]] : 2;
  const size_t nj = e->n[1];
  e->layers = depth == 1 ? e->n[2] : e->n[2] - 1;
  e->nrows = nj * e->layers;
  const size_t cw = 2 * (size_t)depth;   /* codes per column */
  if (threads < 1)
    threads = 1;
  if (threads > SW__ENC_MAX_THREADS)
    threads = SW__ENC_MAX_THREADS;
  if ((size_t)threads > e->layers)
    threads = (int)e->layers;

  sw__enc_part parts[SW__ENC_MAX_THREADS];
  pthread_t tids[SW__ENC_MAX_THREADS];
  memset(parts, 0, sizeof parts);
  int err = 0, started = 0;
  /* The caller's code volume when it keeps one across axes, else ours. */
  uint16_t *own = codes ? NULL : sw__code_volume(vol, c);
  const uint16_t *qv = codes ? codes : own;
  e->rows = calloc(e->nrows, sizeof *e->rows);
  if (qv == NULL || e->rows == NULL) {
    err = SW_ENOMEM;
    goto done;
  }
  for (int t = 0; t < threads; t++) {
    sw__enc_part *pt = &parts[t];
    pt->vol = vol;
    pt->c = c;
    pt->qv = qv;
    pt->e = e;
    pt->with_grad = with_grad;
    pt->k0 = e->layers * (size_t)t / (size_t)threads;
    pt->k1 = e->layers * (size_t)(t + 1) / (size_t)threads;
    pt->runs = (sw__vec){ NULL, 0, 0, sizeof(sw_run) };
    pt->cols = (sw__vec){ NULL, 0, 0, cw * sizeof(uint16_t) };
    pt->grad = (sw__vec){ NULL, 0, 0, 3 * cw * sizeof(float) };
    size_t nr = (pt->k1 - pt->k0) * nj + 1;
    pt->row_run = malloc(nr * sizeof *pt->row_run);
    pt->row_col = malloc(nr * sizeof *pt->row_col);
    if (pt->row_run == NULL || pt->row_col == NULL) {
      err = SW_ENOMEM;
      goto done;
    }
  }
  for (int t = 1; t < threads; t++) {
    if (pthread_create(&tids[t], NULL, sw__encode_part, &parts[t]) != 0)
      break;
    started = t;
  }
  sw__encode_part(&parts[0]);
  for (int t = 1; t <= started; t++)
    pthread_join(tids[t], NULL);
  for (int t = started + 1; t < threads; t++)
    sw__encode_part(&parts[t]);   /* a thread that could not start */

  size_t nruns = 0, ncols = 0;
  for (int t = 0; t < threads; t++) {
    if (parts[t].err)
      err = parts[t].err;
    nruns += parts[t].runs.n;
    ncols += parts[t].cols.n;
    e->active_cells += parts[t].active_cells;
  }
  if (err)
    goto done;
  e->runs = malloc((nruns ? nruns : 1) * sizeof *e->runs);
  e->codes = malloc((ncols ? ncols : 1) * cw * sizeof *e->codes);
  if (with_grad)
    e->grad = malloc((ncols ? ncols : 1) * 3 * cw * sizeof *e->grad);
  if (!e->runs || !e->codes || (with_grad && !e->grad)) {
    err = SW_ENOMEM;
    goto done;
  }
  /* Concatenate the parts in layer order; rows point into the final arrays. */
  size_t rbase = 0, cbase = 0;
  for (int t = 0; t < threads; t++) {
    sw__enc_part *pt = &parts[t];
    if (pt->runs.n)
      memcpy(e->runs + rbase, pt->runs.p, pt->runs.n * sizeof *e->runs);
    if (pt->cols.n) {
      memcpy(e->codes + cw * cbase, pt->cols.p, pt->cols.n * cw * sizeof *e->codes);
      if (with_grad)
        memcpy(e->grad + 3 * cw * cbase, pt->grad.p, pt->cols.n * 3 * cw * sizeof *e->grad);
    }
    size_t nr = (pt->k1 - pt->k0) * nj;
    for (size_t lr = 0; lr < nr; lr++) {
      sw_enc_row *er = &e->rows[pt->k0 * nj + lr];
      er->nruns = (uint32_t)(pt->row_run[lr + 1] - pt->row_run[lr]);
      er->ncols = (uint32_t)(pt->row_col[lr + 1] - pt->row_col[lr]);
      er->runs = er->nruns ? e->runs + rbase + pt->row_run[lr] : NULL;
      er->codes = er->ncols ? e->codes + cw * (cbase + pt->row_col[lr]) : NULL;
      er->grad = er->ncols && with_grad ? e->grad + 3 * cw * (cbase + pt->row_col[lr]) : NULL;
    }
    rbase += pt->runs.n;
    cbase += pt->cols.n;
  }
  e->nruns = nruns;
  e->ncols = ncols;

done:
  free(own);
  for (int t = 0; t < threads; t++) {
    free(parts[t].runs.p);
    free(parts[t].cols.p);
    free(parts[t].grad.p);
    free(parts[t].row_run);
    free(parts[t].row_col);
  }
  if (err) {
    sw_encoding_free(e);
    return sw_diag_set(diag, err, "encode: out of memory building the axis-%d encoding", axis);
  }
  *out = e;
  return 0;
}

void
sw_encoding_free(sw_encoding *e)
{
  if (e == NULL)
    return;
  free(e->rows);
  free(e->runs);
  free(e->codes);
  free(e->grad);
  free(e);
}

size_t
sw_encoding_bytes(const sw_encoding *e)
{
  if (e == NULL)
    return 0;
  size_t cw = 2 * (size_t)e->depth;
  return sizeof *e + e->nrows * sizeof(sw_enc_row) + e->nruns * sizeof(sw_run) +
         e->ncols * cw * sizeof(uint16_t) + (e->grad ? e->ncols * 3 * cw * sizeof(float) : 0);
}
