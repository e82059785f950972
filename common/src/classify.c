/* classify.c: transfer-function tables and the per-axis cell encodings. */
#include "sw_classify.h"

#include <math.h>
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
  c->nz_prefix = malloc((bins + 1) * sizeof *c->nz_prefix);
  if (!c->alpha || !c->color || !c->nz_prefix) {
    sw_classifier_destroy(c);
    return sw_diag_set(diag, SW_ENOMEM, "classify: out of memory for %zu bins", bins);
  }
  c->nz_prefix[0] = 0;
  for (size_t b = 0; b < bins; b++) {
    double q = c->tscale > 0 ? (double)b / c->tscale : 0.0;
    double v = c->vmin + q / c->qscale;
    double col[3];
    sw_tf_eval(tf, v, &c->alpha[b], col);
    for (int ch = 0; ch < c->channels; ch++)
      c->color[b * (size_t)c->channels + (size_t)ch] = (float)col[ch];
    c->nz_prefix[b + 1] = c->nz_prefix[b] + (c->alpha[b] > 0.0);
  }
  /* Per-code views of the prefix counts, so that testing a cell is two loads.
   * bin(q) is computed exactly as the compositor rounds its samples. */
  c->nz_lo = malloc(((size_t)c->qmax + 1) * sizeof *c->nz_lo);
  c->nz_hi = malloc(((size_t)c->qmax + 1) * sizeof *c->nz_hi);
  if (!c->nz_lo || !c->nz_hi) {
    sw_classifier_destroy(c);
    return sw_diag_set(diag, SW_ENOMEM, "classify: out of memory for %u codes", c->qmax + 1);
  }
  for (uint32_t q = 0; q <= c->qmax; q++) {
    uint32_t b = (uint32_t)((float)q * c->tscale + 0.5f);
    c->nz_lo[q] = c->nz_prefix[b];
    c->nz_hi[q] = c->nz_prefix[b + 1];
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
  c->nz_lo = NULL;
  c->nz_hi = NULL;
  c->alpha = NULL;
  c->color = NULL;
  c->nz_prefix = NULL;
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

/* The whole volume as codes, once per encoding build: the gathers below
 * then read two bytes per sample instead of converting every time.  Freed
 * as soon as the encoding is built. */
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

/* Cell i of a row spans columns i and i+1 (the last cell doubles column
 * ni-1); it is active if the table is non-zero anywhere on the range of its
 * corner codes, which bounds every bilinear (trilinear) sample in it.
 * lo[] and hi[] hold each column's range over its rows and planes. */
static inline int
sw__cell_active(const sw_classifier *c, const uint16_t *lo, const uint16_t *hi,
                size_t i, size_t ni)
{
  size_t i1 = i + 1 < ni ? i + 1 : i;
  unsigned l = lo[i] < lo[i1] ? lo[i] : lo[i1];
  unsigned h = hi[i] > hi[i1] ? hi[i] : hi[i1];
  return sw_classifier_any(c, l, h);
}

int
sw_encoding_build(sw_encoding **out, const sw_volume *vol,
                  const sw_classifier *c, int axis, int depth, int with_grad,
                  sw_diag *diag)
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
  size_t ni = e->n[0], nj = e->n[1], nk = e->n[2];
  e->layers = depth == 1 ? nk : nk - 1;
  size_t nrows = nj * e->layers, plane_n = ni * nj;
  e->nrows = nrows;
  const size_t cw = 2 * (size_t)depth;   /* codes per column */
  sw__plane pl[2] = { { ni, nj, NULL, NULL }, { ni, nj, NULL, NULL } };
  sw__vec runs = { NULL, 0, 0, sizeof(sw_run) };
  sw__vec cols = { NULL, 0, 0, cw * sizeof(uint16_t) };
  sw__vec grad = { NULL, 0, 0, 3 * cw * sizeof(float) };
  uint16_t *qv = NULL, *collo = NULL, *colhi = NULL;

  size_t *row_run = malloc((nrows + 1) * sizeof *row_run);
  size_t *row_col = malloc((nrows + 1) * sizeof *row_col);
  e->rows = calloc(nrows, sizeof *e->rows);
  collo = malloc(ni * sizeof *collo);
  colhi = malloc(ni * sizeof *colhi);
  int ok = row_run && row_col && e->rows && collo && colhi;
  for (int d = 0; d < depth && ok; d++) {
    pl[d].q = malloc(plane_n * sizeof *pl[d].q);
    if (with_grad)
      pl[d].g = malloc(plane_n * 3 * sizeof *pl[d].g);
    ok = pl[d].q && (!with_grad || pl[d].g);
  }
  if (!ok)
    goto fail;

  qv = sw__code_volume(vol, c);
  if (qv == NULL)
    goto fail;
  if (depth == 2)
    sw__gather(&pl[1], vol, qv, c->qscale, e->perm, 0);
  for (size_t k = 0; k < e->layers; k++) {
    if (depth == 2) {
      /* Slab k spans slices k and k+1: reuse the last plane as the first. */
      sw__plane tmp = pl[0];
      pl[0] = pl[1];
      pl[1] = tmp;
      sw__gather(&pl[1], vol, qv, c->qscale, e->perm, k + 1);
    } else {
      sw__gather(&pl[0], vol, qv, c->qscale, e->perm, k);
    }
    for (size_t j = 0; j < nj; j++) {
      size_t row = k * nj + j;
      size_t jb = j + 1 < nj ? j + 1 : j;
      row_run[row] = runs.n;
      row_col[row] = cols.n;
      const uint16_t *t[2] = { pl[0].q + j * ni, pl[depth - 1].q + j * ni };
      const uint16_t *b[2] = { pl[0].q + jb * ni, pl[depth - 1].q + jb * ni };
      for (size_t x = 0; x < ni; x++) {
        uint16_t l = t[0][x] < b[0][x] ? t[0][x] : b[0][x];
        uint16_t h = t[0][x] > b[0][x] ? t[0][x] : b[0][x];
        for (int d = 1; d < depth; d++) {
          l = t[d][x] < l ? t[d][x] : l;
          l = b[d][x] < l ? b[d][x] : l;
          h = t[d][x] > h ? t[d][x] : h;
          h = b[d][x] > h ? b[d][x] : h;
        }
        collo[x] = l;
        colhi[x] = h;
      }
      size_t i = 0;
      while (i < ni) {
        size_t start = i;
        while (i < ni && sw__cell_active(c, collo, colhi, i, ni))
          i++;
        if (i > start) {
          size_t len = i - start;
          if (sw__vec_reserve(&runs, 1) || sw__vec_reserve(&cols, len + 1) ||
              (with_grad && sw__vec_reserve(&grad, len + 1)))
            goto fail;
          ((sw_run *)runs.p)[runs.n++] = (sw_run){ (uint32_t)start, (uint32_t)len };
          for (size_t x = start; x <= start + len; x++) {
            size_t xc = x < ni ? x : ni - 1;
            uint16_t *q = (uint16_t *)cols.p + cw * cols.n++;
            float *g = with_grad ? (float *)grad.p + 3 * cw * grad.n++ : NULL;
            for (int d = 0; d < depth; d++) {
              q[2 * d] = t[d][xc];
              q[2 * d + 1] = b[d][xc];
              if (g != NULL) {
                memcpy(g + 6 * d, pl[d].g + 3 * (j * ni + xc), 3 * sizeof *g);
                memcpy(g + 6 * d + 3, pl[d].g + 3 * (jb * ni + xc), 3 * sizeof *g);
              }
            }
          }
          e->active_cells += len;
        }
        while (i < ni && !sw__cell_active(c, collo, colhi, i, ni))
          i++;
      }
    }
  }
  row_run[nrows] = runs.n;
  row_col[nrows] = cols.n;
  e->runs = runs.p;
  e->codes = cols.p;
  e->grad = grad.p;
  e->nruns = runs.n;
  e->ncols = cols.n;
  /* Rows point into the arrays only now that they have stopped moving. */
  for (size_t row = 0; row < nrows; row++) {
    sw_enc_row *er = &e->rows[row];
    er->nruns = (uint32_t)(row_run[row + 1] - row_run[row]);
    er->ncols = (uint32_t)(row_col[row + 1] - row_col[row]);
    er->runs = er->nruns ? e->runs + row_run[row] : NULL;
    er->codes = er->ncols ? e->codes + cw * row_col[row] : NULL;
    er->grad = er->ncols && e->grad ? e->grad + 3 * cw * row_col[row] : NULL;
  }
  free(row_run);
  free(row_col);
  free(qv);
  free(collo);
  free(colhi);
  for (int d = 0; d < 2; d++) {
    free(pl[d].q);
    free(pl[d].g);
  }
  *out = e;
  return 0;

fail:
  free(row_run);
  free(row_col);
  free(qv);
  free(collo);
  free(colhi);
  for (int d = 0; d < 2; d++) {
    free(pl[d].q);
    free(pl[d].g);
  }
  free(runs.p);
  free(cols.p);
  free(grad.p);
  sw_encoding_free(e);
  return sw_diag_set(diag, SW_ENOMEM, "encode: out of memory building the axis-%d encoding", axis);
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
