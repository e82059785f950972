/* classify.c: transfer-function tables and the per-axis cell encodings. */
#include "sw_classify.h"
#include "sw_clip.h"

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

void
sw_grad_code(float gx, float gy, float gz, double scale, uint16_t *dir, uint8_t *len)
{
  float l1 = fabsf(gx) + fabsf(gy) + fabsf(gz);
  if (!(l1 > 0.0f)) {
    *dir = 0;
    *len = 0;
    return;
  }
  float x = gx / l1, y = gy / l1;
  if (gz < 0.0f) {   /* the lower half folds over the diamond's corners */
    float fx = (1.0f - fabsf(y)) * (x < 0.0f ? -1.0f : 1.0f);
    float fy = (1.0f - fabsf(x)) * (y < 0.0f ? -1.0f : 1.0f);
    x = fx;
    y = fy;
  }
  /* Rounded to nearest, ties to even, as lrintf does, without its call:
   * for |v| < 2^22, adding and taking away 2^23 leaves v rounded. */
  const float r23 = 8388608.0f;
  long iu = (long)(((x + 1.0f) * 127.5f + r23) - r23), iv = (long)(((y + 1.0f) * 127.5f + r23) - r23);
  iu = iu < 0 ? 0 : (iu > 255 ? 255 : iu);
  iv = iv < 0 ? 0 : (iv > 255 ? 255 : iv);
  *dir = (uint16_t)(iu | iv << 8);
  /* Length on the caller's scale, to the nearest of SW_GRAD_STEPS log steps
   * per octave: the exponent, and the mantissa against the steps' midpoints. */
  static const float mid[SW_GRAD_STEPS] = {
    1.04427378f, 1.13878863f, 1.24185781f, 1.35425555f,
    1.47682651f, 1.61049033f, 1.75625216f, 1.91520656f,
  };
  float lq = (float)(l1 * scale);
  long code;
  if (!(lq >= 1.17549435e-38f)) {   /* below the normal floats: the smallest code */
    code = 1;
  } else if (!(lq < 3.0e38f)) {
    code = 255;
  } else {
    uint32_t bits;
    memcpy(&bits, &lq, sizeof bits);
    long e = (long)(bits >> 23) - 127;
    uint32_t mb = (bits & 0x7fffffu) | 0x3f800000u;
    float m;
    memcpy(&m, &mb, sizeof m);
    long k = 0;
    for (int i = 0; i < SW_GRAD_STEPS; i++)
      k += m >= mid[i];
    code = SW_GRAD_STEPS * e + k + SW_GRAD_BIAS;
  }
  *len = (uint8_t)(code < 1 ? 1 : (code > 255 ? 255 : code));
}

/* 2^((c - SW_GRAD_BIAS) / SW_GRAD_STEPS), rounded to float; 0 for code 0. */
const float sw_grad_len[256] = {
  0.0f, 0.000266237243f, 0.000290333759f, 0.000316611229f,
  0.000345266977f, 0.000376516313f, 0.000410593959f, 0.000447755883f,
  0.00048828125f, 0.000532474485f, 0.000580667518f, 0.000633222458f,
  0.000690533954f, 0.000753032626f, 0.000821187918f, 0.000895511766f,
  0.0009765625f, 0.00106494897f, 0.00116133504f, 0.00126644492f,
  0.00138106791f, 0.00150606525f, 0.00164237584f, 0.00179102353f,
  0.001953125f, 0.00212989794f, 0.00232267007f, 0.00253288983f,
  0.00276213582f, 0.0030121305f, 0.00328475167f, 0.00358204707f,
  0.00390625f, 0.00425979588f, 0.00464534014f, 0.00506577967f,
  0.00552427163f, 0.00602426101f, 0.00656950334f, 0.00716409413f,
  0.0078125f, 0.00851959176f, 0.00929068029f, 0.0101315593f,
  0.0110485433f, 0.012048522f, 0.0131390067f, 0.0143281883f,
  0.015625f, 0.0170391835f, 0.0185813606f, 0.0202631187f,
  0.0220970865f, 0.024097044f, 0.0262780134f, 0.0286563765f,
  0.03125f, 0.0340783671f, 0.0371627212f, 0.0405262373f,
  0.0441941731f, 0.048194088f, 0.0525560267f, 0.0573127531f,
  0.0625f, 0.0681567341f, 0.0743254423f, 0.0810524747f,
  0.0883883461f, 0.0963881761f, 0.105112053f, 0.114625506f,
  0.125f, 0.136313468f, 0.148650885f, 0.162104949f,
  0.176776692f, 0.192776352f, 0.210224107f, 0.229251012f,
  0.25f, 0.272626936f, 0.297301769f, 0.324209899f,
  0.353553385f, 0.385552704f, 0.420448214f, 0.458502024f,
  0.5f, 0.545253873f, 0.594603539f, 0.648419797f,
  0.707106769f, 0.771105409f, 0.840896428f, 0.917004049f,
  1.0f, 1.09050775f, 1.18920708f, 1.29683959f,
  1.41421354f, 1.54221082f, 1.68179286f, 1.8340081f,
  2.0f, 2.18101549f, 2.37841415f, 2.59367919f,
  2.82842708f, 3.08442163f, 3.36358571f, 3.6680162f,
  4.0f, 4.36203098f, 4.75682831f, 5.18735838f,
  5.65685415f, 6.16884327f, 6.72717142f, 7.33603239f,
  8.0f, 8.72406197f, 9.51365662f, 10.3747168f,
  11.3137083f, 12.3376865f, 13.4543428f, 14.6720648f,
  16.0f, 17.4481239f, 19.0273132f, 20.7494335f,
  22.6274166f, 24.6753731f, 26.9086857f, 29.3441296f,
  32.0f, 34.8962479f, 38.0546265f, 41.498867f,
  45.2548332f, 49.3507462f, 53.8173714f, 58.6882591f,
  64.0f, 69.7924957f, 76.1092529f, 82.9977341f,
  90.5096664f, 98.7014923f, 107.634743f, 117.376518f,
  128.0f, 139.584991f, 152.218506f, 165.995468f,
  181.019333f, 197.402985f, 215.269485f, 234.753036f,
  256.0f, 279.169983f, 304.437012f, 331.990936f,
  362.038666f, 394.805969f, 430.538971f, 469.506073f,
  512.0f, 558.339966f, 608.874023f, 663.981873f,
  724.077332f, 789.611938f, 861.077942f, 939.012146f,
  1024.0f, 1116.67993f, 1217.74805f, 1327.96375f,
  1448.15466f, 1579.22388f, 1722.15588f, 1878.02429f,
  2048.0f, 2233.35986f, 2435.49609f, 2655.92749f,
  2896.30933f, 3158.44775f, 3444.31177f, 3756.04858f,
  4096.0f, 4466.71973f, 4870.99219f, 5311.85498f,
  5792.61865f, 6316.89551f, 6888.62354f, 7512.09717f,
  8192.0f, 8933.43945f, 9741.98438f, 10623.71f,
  11585.2373f, 12633.791f, 13777.2471f, 15024.1943f,
  16384.0f, 17866.8789f, 19483.9688f, 21247.4199f,
  23170.4746f, 25267.582f, 27554.4941f, 30048.3887f,
  32768.0f, 35733.7578f, 38967.9375f, 42494.8398f,
  46340.9492f, 50535.1641f, 55108.9883f, 60096.7773f,
  65536.0f, 71467.5156f, 77935.875f, 84989.6797f,
  92681.8984f, 101070.328f, 110217.977f, 120193.555f,
  131072.0f, 142935.031f, 155871.75f, 169979.359f,
  185363.797f, 202140.656f, 220435.953f, 240387.109f,
  262144.0f, 285870.062f, 311743.5f, 339958.719f,
  370727.594f, 404281.312f, 440871.906f, 480774.219f,
  524288.0f, 571740.125f, 623487.0f, 679917.438f,
  741455.188f, 808562.625f, 881743.812f, 961548.438f,
};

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

/* The encoding's storage: runs, code columns and gradient codes appended in
 * chunks of about SW__CHUNK_BYTES, which the rows point into.  A row is
 * written into one chunk (sw__vec_room first), so nothing is ever copied or
 * grown in place, and no more memory is touched than the encoding holds. */
#define SW__CHUNK_BYTES ((size_t)1 << 20)
typedef struct {
  char *base;
  size_t used, cap;   /* elements */
} sw__chunk;

typedef struct {
  sw__chunk *chunk;
  size_t nchunk, cap;
  size_t n;       /* elements in all chunks */
  size_t elem;    /* bytes each */
} sw__vec;

/* Room for m more elements in the current chunk (a new one if needed). */
static int
sw__vec_room(sw__vec *v, size_t m)
{
  if (v->nchunk > 0) {
    const sw__chunk *c = &v->chunk[v->nchunk - 1];
    if (c->cap - c->used >= m)
      return 0;
  }
  if (v->nchunk == v->cap) {
    size_t cap = v->cap ? 2 * v->cap : 16;
    sw__chunk *p = realloc(v->chunk, cap * sizeof *p);
    if (p == NULL)
      return SW_ENOMEM;
    v->chunk = p;
    v->cap = cap;
  }
  size_t per = SW__CHUNK_BYTES / v->elem;
  if (per < m)
    per = m;
  char *base = malloc(per * v->elem);
  if (base == NULL)
    return SW_ENOMEM;
  v->chunk[v->nchunk++] = (sw__chunk){ base, 0, per };
  return 0;
}

/* Where the next element goes (after sw__vec_room). */
static void *
sw__vec_next(const sw__vec *v)
{
  const sw__chunk *c = &v->chunk[v->nchunk - 1];
  return c->base + c->used * v->elem;
}

/* The next element's slot, within the room made. */
static void *
sw__vec_push(sw__vec *v)
{
  sw__chunk *c = &v->chunk[v->nchunk - 1];
  v->n++;
  return c->base + c->used++ * v->elem;
}

/* What a built encoding owns (sw_encoding.store): the parts' vectors. */
#define SW__ENC_MAX_THREADS 64
typedef struct {
  int n;
  sw__vec v[4 * SW__ENC_MAX_THREADS];
} sw__store;

static void
sw__vec_free(sw__vec *v)
{
  for (size_t c = 0; c < v->nchunk; c++)
    free(v->chunk[c].base);
  free(v->chunk);
  memset(v, 0, sizeof *v);
}

/* One slice of the render grid, gathered in (i, j) order.  Its gradient
 * codes are made one sample at a time, when a stored column first needs
 * them (sw__plane_grad): most samples of most scans are in no stored cell. */
typedef struct {
  size_t ni, nj;
  uint16_t *q;    /* ni*nj codes */
  uint16_t *n;    /* ni*nj gradient direction codes, or NULL */
  uint8_t *l;     /* ni*nj gradient length codes, with n */
  uint8_t *done;  /* ni*nj: the sample's gradient codes are made, with n */
  size_t k;       /* the slice gathered */
} sw__plane;

static uint16_t *sw__code_volume(const sw_volume *vol, const sw_classifier *c);

/* Where the gathers read codes: a code volume, or, when the codes are the
 * samples less vmin exactly (sw_classifier_direct), the samples themselves,
 * which saves the code volume's two bytes per sample. */
typedef struct {
  const uint16_t *q;    /* the code volume, or NULL */
  const void *raw;      /* else the samples, of type `type` */
  sw_scalar_type type;
  long off;             /* code = sample - off */
} sw__src;

/* n codes from x on, stride `stride`, into dst. */
static void
sw__src_row(const sw__src *s, size_t x, size_t stride, size_t n, uint16_t *dst)
{
  if (s->q != NULL) {
    if (stride == 1) {
      memcpy(dst, s->q + x, n * sizeof *dst);
    } else {
      for (size_t i = 0; i < n; i++)
        dst[i] = s->q[x + i * stride];
    }
    return;
  }
  const long off = s->off;
  switch (s->type) {
  case SW_TYPE_UINT8: {
    const uint8_t *p = (const uint8_t *)s->raw + x;
    for (size_t i = 0; i < n; i++)
      dst[i] = (uint16_t)((long)p[i * stride] - off);
    break;
  }
  case SW_TYPE_INT16: {
    const int16_t *p = (const int16_t *)s->raw + x;
    for (size_t i = 0; i < n; i++)
      dst[i] = (uint16_t)((long)p[i * stride] - off);
    break;
  }
  default: {
    const uint16_t *p = (const uint16_t *)s->raw + x;
    for (size_t i = 0; i < n; i++)
      dst[i] = (uint16_t)((long)p[i * stride] - off);
    break;
  }
  }
}

int
sw_classifier_direct(const sw_volume *vol, const sw_classifier *c)
{
  return c->qscale == 1.0 && vol->type != SW_TYPE_FLOAT32;
}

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

/* The difference of two samples' codes, the source's kind a constant (0
 * the code volume, else the sample type) so that the gathers below compile
 * one loop per kind with no switch inside.  Codes of raw samples are the
 * samples less an offset, which cancels. */
static inline __attribute__((always_inline)) double
sw__dval(const sw__src *s, size_t hi, size_t lo, const int kind)
{
  switch (kind) {
  case 0: return (double)((long)s->q[hi] - (long)s->q[lo]);
  case 1: return (double)((long)((const uint8_t *)s->raw)[hi] - (long)((const uint8_t *)s->raw)[lo]);
  case 2: return (double)((long)((const int16_t *)s->raw)[hi] - (long)((const int16_t *)s->raw)[lo]);
  default:
    return (double)((long)((const uint16_t *)s->raw)[hi] - (long)((const uint16_t *)s->raw)[lo]);
  }
}

/* Where a central difference along one world axis reads, for a sample at
 * index x of n on that axis (stride st, world spacing sp): samples base -
 * lo and base + hi, times f (SCENE.md: one-sided on the border, zero along
 * a single-sample axis), in value units per world unit (qscale codes per
 * value unit). */
typedef struct {
  size_t lo, hi;
  double f;
} sw__dstep;

static sw__dstep
sw__dstep_at(size_t x, size_t n, size_t st, double sp, double qscale)
{
  if (n < 2)
    return (sw__dstep){ 0, 0, 0.0 };
  if (x == 0)
    return (sw__dstep){ 0, st, 1.0 / (sp * qscale) };
  if (x == n - 1)
    return (sw__dstep){ st, 0, 1.0 / (sp * qscale) };
  return (sw__dstep){ st, st, 1.0 / (2.0 * sp * qscale) };
}

static void
sw__gather(sw__plane *pl, const sw_volume *vol, const sw__src *q, const int perm[3], size_t k)
{
  const size_t st[3] = { 1, vol->dims[0], vol->dims[0] * vol->dims[1] };
  /* A single-sample axis has stride 0: its two render-grid samples are the
   * same voxel. */
  size_t sr[3];
  for (int a = 0; a < 3; a++)
    sr[a] = vol->dims[perm[a]] > 1 ? st[perm[a]] : 0;
  for (size_t j = 0; j < pl->nj; j++)
    sw__src_row(q, k * sr[2] + j * sr[1], sr[0], pl->ni, pl->q + j * pl->ni);
  if (pl->n != NULL) {
    memset(pl->done, 0, pl->ni * pl->nj);
    pl->k = k;
  }
}

/* What a gradient needs of the volume, once per encoding part. */
typedef struct {
  const sw_volume *vol;
  const sw__src *q;
  int kind;             /* sw__dval's */
  size_t st[3];         /* world-axis strides */
  double f1[3], f2[3];  /* one-sided and central factors (sw__dstep_at) */
  double gscale;        /* the length codes' scale */
} sw__gctx;

static void
sw__gctx_init(sw__gctx *g, const sw_volume *vol, const sw__src *q, double qscale)
{
  g->vol = vol;
  g->q = q;
  g->kind = q->q != NULL ? 0 : (q->type == SW_TYPE_UINT8 ? 1 : (q->type == SW_TYPE_INT16 ? 2 : 3));
  g->st[0] = 1;
  g->st[1] = vol->dims[0];
  g->st[2] = vol->dims[0] * vol->dims[1];
  for (int a = 0; a < 3; a++) {
    sw__dstep e = sw__dstep_at(0, vol->dims[a], 1, vol->spacing[a], qscale);
    sw__dstep c = sw__dstep_at(1, vol->dims[a], 1, vol->spacing[a], qscale);
    g->f1[a] = e.f;
    g->f2[a] = c.f;
  }
  /* Lengths in codes per smallest spacing: a central difference of one
   * code is then 1/2 or more (less only across anisotropic spacings), a
   * full-range jump below 3 * 2^16, both well inside the length codes. */
  double minsp = vol->spacing[0];
  for (int a = 1; a < 3; a++)
    if (vol->spacing[a] < minsp)
      minsp = vol->spacing[a];
  g->gscale = qscale * minsp;
}

/* The gradient codes of render-grid sample (i, j) of pl, made if not yet. */
static inline void
sw__plane_grad(sw__plane *pl, const sw__gctx *g, const int perm[3], size_t j, size_t i)
{
  const size_t e = j * pl->ni + i;
  if (pl->done[e])
    return;
  pl->done[e] = 1;
  const size_t *dims = g->vol->dims;
  const size_t r[3] = { i, j, pl->k };
  size_t x[3];
  for (int a = 0; a < 3; a++) {
    size_t n = dims[perm[a]];
    x[perm[a]] = r[a] < n ? r[a] : n - 1;   /* single samples are doubled */
  }
  const size_t base = x[0] * g->st[0] + x[1] * g->st[1] + x[2] * g->st[2];
  float v[3];
  for (int a = 0; a < 3; a++) {
    /* SCENE.md: central differences, one-sided on the border, zero along a
     * single-sample axis (its factor is 0). */
    size_t lo = g->st[a], hi = g->st[a];
    double f = g->f2[a];
    if (x[a] == 0 || x[a] == dims[a] - 1) {
      f = g->f1[a];
      lo = x[a] == 0 ? 0 : lo;
      hi = x[a] == dims[a] - 1 ? 0 : hi;
    }
    v[a] = dims[a] < 2 ? 0.0f : (float)(sw__dval(g->q, base + hi, base - lo, g->kind) * f);
  }
  sw_grad_code(v[0], v[1], v[2], g->gscale, &pl->n[e], &pl->l[e]);
}

/* One thread's share of an encoding: layers [k0, k1) into its own arrays,
 * with row offsets relative to them; merged in layer order afterwards. */
typedef struct {
  const sw_volume *vol;
  const sw_classifier *c;
  const sw__src *src;
  const sw_encoding *e;    /* shape only */
  int with_grad;
  size_t k0, k1;
  sw_enc_row *rows;            /* the encoding's, written for layers [k0, k1) */
  sw__vec runs, cols, norm, glen;   /* handed to the encoding's store afterwards */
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
  sw__plane pl[2] = { { ni, nj, NULL, NULL, NULL, NULL, 0 }, { ni, nj, NULL, NULL, NULL, NULL, 0 } };
  sw__gctx gctx;
  sw__gctx_init(&gctx, pt->vol, pt->src, c->qscale);
  int32_t *zc = malloc(ni * sizeof *zc);
  int ok = zc != NULL;
  for (int d = 0; d < depth && ok; d++) {
    pl[d].q = malloc(plane_n * sizeof *pl[d].q);
    if (with_grad) {
      pl[d].n = malloc(plane_n * sizeof *pl[d].n);
      pl[d].l = malloc(plane_n * sizeof *pl[d].l);
      pl[d].done = malloc(plane_n);
    }
    ok = pl[d].q && (!with_grad || (pl[d].n && pl[d].l && pl[d].done));
  }
  if (!ok)
    goto fail;
  /* Clip planes: only the cells a kept sample can reach are stored
   * (sw_clip.h); the rest stay empty rows and runs. */
  size_t blo[3], bhi[3], clo[3], chi[3];
  const int any = sw_clip_cells(pt->vol, blo, bhi);
  for (int a = 0; a < 3; a++) {
    clo[a] = any ? blo[e->perm[a]] : 1;
    chi[a] = any ? bhi[e->perm[a]] : 0;
  }
  double cp[SW_CLIP_MAX][4];
  const int ncp = sw_clip_index_planes(pt->vol, e->perm, cp);
  if (depth == 2)
    sw__gather(&pl[1], pt->vol, pt->src, e->perm, pt->k0);
  for (size_t k = pt->k0; k < pt->k1; k++) {
    if (depth == 2) {
      /* Slab k spans slices k and k+1: reuse the last plane as the first. */
      sw__plane tmp = pl[0];
      pl[0] = pl[1];
      pl[1] = tmp;
      sw__gather(&pl[1], pt->vol, pt->src, e->perm, k + 1);
    } else {
      if (k < clo[2] || k > chi[2])
        continue;   /* a slice no kept sample reaches: its rows stay empty */
      sw__gather(&pl[0], pt->vol, pt->src, e->perm, k);
    }
    for (size_t j = 0; j < nj; j++) {
      size_t jb = j + 1 < nj ? j + 1 : j;
      /* A row has at most ni runs and 2 ni columns: one chunk holds it. */
      if (sw__vec_room(&pt->runs, ni) || sw__vec_room(&pt->cols, 2 * ni) ||
          (with_grad && (sw__vec_room(&pt->norm, 2 * ni) || sw__vec_room(&pt->glen, 2 * ni + 1))))
        goto fail;
      sw_enc_row *er = &pt->rows[k * nj + j];
      size_t rlo = clo[0], rhi = chi[0];
      if (k < clo[2] || k > chi[2] || j < clo[1] || j > chi[1] ||
          (ncp > 0 && !sw_clip_row_cells((const double (*)[4])cp, ncp, j, k, depth, &rlo, &rhi)))
        continue;   /* rows start empty (calloc) */
      const size_t runs0 = pt->runs.n, cols0 = pt->cols.n;
      er->runs = sw__vec_next(&pt->runs);
      er->codes = sw__vec_next(&pt->cols);
      er->norm = with_grad ? sw__vec_next(&pt->norm) : NULL;
      er->glen = with_grad ? sw__vec_next(&pt->glen) : NULL;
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
      size_t i = rlo;
      const size_t iend = rhi + 1 < ni ? rhi + 1 : ni;
      while (i < iend) {
        size_t start = i;
        while (i < iend && (zc[i] < 0 || zc[i] != zc[i + 1 < ni ? i + 1 : i]))
          i++;
        if (i > start) {
          size_t len = i - start;
          sw_run *run = sw__vec_push(&pt->runs);
          *run = (sw_run){ (uint32_t)start, (uint32_t)len };
          for (size_t x = start; x <= start + len; x++) {
            size_t xc = x < ni ? x : ni - 1;
            uint16_t *q = sw__vec_push(&pt->cols);
            uint16_t *nc = with_grad ? sw__vec_push(&pt->norm) : NULL;
            uint8_t *lc = with_grad ? sw__vec_push(&pt->glen) : NULL;
            for (int d = 0; d < depth; d++) {
              q[2 * d] = t[d][xc];
              q[2 * d + 1] = b[d][xc];
              if (nc != NULL) {
                sw__plane_grad(&pl[d], &gctx, e->perm, j, xc);
                sw__plane_grad(&pl[d], &gctx, e->perm, jb, xc);
                nc[2 * d] = pl[d].n[j * ni + xc];
                nc[2 * d + 1] = pl[d].n[jb * ni + xc];
                lc[2 * d] = pl[d].l[j * ni + xc];
                lc[2 * d + 1] = pl[d].l[jb * ni + xc];
              }
            }
          }
          pt->active_cells += len;
        }
        while (i < iend && zc[i] >= 0 && zc[i] == zc[i + 1 < ni ? i + 1 : i])
          i++;
      }
      er->nruns = (uint32_t)(pt->runs.n - runs0);
      er->ncols = (uint32_t)(pt->cols.n - cols0);
      /* Length codes are padded to 4 bytes, as sw_encoding_row_bytes counts
       * them (depth 1 with an odd column count: one more column). */
      if (with_grad && depth == 1 && (er->ncols & 1u))
        memset(sw__vec_push(&pt->glen), 0, 2);
      if (er->nruns == 0) {
        er->runs = NULL;
        er->codes = NULL;
        er->norm = NULL;
        er->glen = NULL;
      }
    }
  }
  goto done;
fail:
  pt->err = SW_ENOMEM;
done:
  free(zc);
  for (int d = 0; d < 2; d++) {
    free(pl[d].q);
    free(pl[d].n);
    free(pl[d].l);
    free(pl[d].done);
  }
  return NULL;
}

void
sw_encoding_shape(sw_encoding *e, const size_t dims[3], int axis, int depth)
{
  e->axis = axis;
  e->depth = depth;
  e->perm[0] = (axis + 1) % 3;
  e->perm[1] = (axis + 2) % 3;
  e->perm[2] = axis;
  /* A single-sample axis is a slab one spacing thick: two samples. */
  for (int a = 0; a < 3; a++)
    e->n[a] = dims[e->perm[a]] > 1 ? dims[e->perm[a]] : 2;
  e->layers = depth == 1 ? e->n[2] : e->n[2] - 1;
  e->nrows = e->layers * e->n[1];
}

int
sw_encoding_build(sw_encoding **out, const sw_volume *vol,
                  const sw_classifier *c, int axis, int depth, int with_grad,
                  sw_diag *diag)
{
  return sw_encoding_build_mt(out, vol, c, axis, depth, with_grad, 1, NULL, diag);
}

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
  sw_encoding_shape(e, vol->dims, axis, depth);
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
  /* The caller's code volume when it keeps one across axes, else the
   * samples themselves when they are the codes, else a code volume of ours. */
  sw__src src = { codes, vol->data, vol->type, (long)c->vmin };
  uint16_t *own = NULL;
  if (codes == NULL && !sw_classifier_direct(vol, c))
    src.q = own = sw__code_volume(vol, c);
  e->rows = calloc(e->nrows, sizeof *e->rows);
  if ((src.q == NULL && !sw_classifier_direct(vol, c)) || e->rows == NULL) {
    err = SW_ENOMEM;
    goto done;
  }
  for (int t = 0; t < threads; t++) {
    sw__enc_part *pt = &parts[t];
    pt->vol = vol;
    pt->c = c;
    pt->src = &src;
    pt->e = e;
    pt->with_grad = with_grad;
    pt->k0 = e->layers * (size_t)t / (size_t)threads;
    pt->k1 = e->layers * (size_t)(t + 1) / (size_t)threads;
    pt->rows = e->rows;
    pt->runs = (sw__vec){ .elem = sizeof(sw_run) };
    pt->cols = (sw__vec){ .elem = cw * sizeof(uint16_t) };
    pt->norm = (sw__vec){ .elem = cw * sizeof(uint16_t) };
    pt->glen = (sw__vec){ .elem = cw };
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

  /* The rows point into the parts' chunks, which the encoding keeps. */
  sw__store *st = calloc(1, sizeof *st);
  if (st == NULL)
    err = SW_ENOMEM;
  for (int t = 0; t < threads; t++) {
    sw__enc_part *pt = &parts[t];
    if (pt->err)
      err = pt->err;
    e->nruns += pt->runs.n;
    e->ncols += pt->cols.n;
    e->active_cells += pt->active_cells;
    if (st != NULL) {
      st->v[st->n++] = pt->runs;
      st->v[st->n++] = pt->cols;
      st->v[st->n++] = pt->norm;
      st->v[st->n++] = pt->glen;
      memset(&pt->runs, 0, sizeof pt->runs);
      memset(&pt->cols, 0, sizeof pt->cols);
      memset(&pt->norm, 0, sizeof pt->norm);
      memset(&pt->glen, 0, sizeof pt->glen);
    }
  }
  e->store = st;
  e->grad = with_grad;

done:
  free(own);
  for (int t = 0; t < threads; t++) {
    sw__vec_free(&parts[t].runs);
    sw__vec_free(&parts[t].cols);
    sw__vec_free(&parts[t].norm);
    sw__vec_free(&parts[t].glen);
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
  sw__store *st = e->store;
  if (st != NULL) {
    for (int i = 0; i < st->n; i++)
      sw__vec_free(&st->v[i]);
    free(st);
  }
  free(e);
}

size_t
sw_encoding_row_bytes(const sw_enc_row *r, int depth)
{
  size_t cw = 2 * (size_t)depth;
  return r->nruns * sizeof(sw_run) + r->ncols * cw * sizeof(uint16_t) +
         (r->norm ? r->ncols * cw * sizeof(uint16_t) + ((r->ncols * cw + 3) & ~(size_t)3) : 0);
}

size_t
sw_encoding_bytes(const sw_encoding *e)
{
  if (e == NULL)
    return 0;
  size_t n = sizeof *e + e->nrows * sizeof(sw_enc_row);
  for (size_t k = 0; k < e->nrows; k++)
    n += sw_encoding_row_bytes(&e->rows[k], e->depth);
  return n;
}
