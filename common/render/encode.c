/* encode.c: the per-axis cell encodings of sw_classify.h.
 *
 * A part (one thread's layers) gathers the slices it needs a block at a
 * time, reading the volume along its contiguous axis whatever the encoding's
 * axis; looks up each sample's zero run once; finds each row's runs from
 * them; and copies the runs' columns.  When shading, a voxel's gradient
 * codes are made the first time any axis stores it, into the caller's
 * gradient volume (sw_encode_cache), so that all three axes share them.
 * Large arrays are mapped in huge pages: a fresh 4 KiB page costs about
 * 10 us to touch on the machines measured, which made page faults a
 * quarter of a shaded encoding's time.
 */
#include "encode_int.h"
#include "sw_classify.h"
#include "sw_clip.h"
#include "sw_hugemem.h"

#include <pthread.h>
#include <stdlib.h>
#include <string.h>

/* Sizes below SW__MAP_MIN come from malloc (not zeroed); larger arrays
 * are mapped (sw_hugemem.h: zero-filled, in 2 MiB pages where it can). */
#define SW__MAP_MIN ((size_t)1 << 20)

/* The encoding's runs and their offsets, appended in
 * chunks, which the rows point into (the voxel rows are in arenas,
 * encode_vrow.c).  A row is written into one chunk
 * (sw__vec_room first), so nothing is ever copied or grown in place, and no
 * more memory is touched than the encoding holds.  Chunks start small (a
 * small volume's encoding stays small) and double up to SW_HUGE_PAGE, from
 * which on they are mapped. */
#define SW__CHUNK0 ((size_t)64 << 10)
typedef struct {
  char *base;
  size_t used, cap;   /* elements */
  int mapped;
} sw__chunk;

typedef struct {
  sw__chunk *chunk;
  size_t nchunk, cap;
  size_t n;       /* elements in all chunks */
  size_t elem;    /* bytes each */
  size_t next;    /* bytes of the next chunk */
} sw__vec;

/* An empty vector of elem-byte elements whose first chunk holds about
 * `expect` of them, within [SW__CHUNK0, SW_HUGE_PAGE] bytes. */
static sw__vec
sw__vec_make(size_t elem, size_t expect)
{
  size_t bytes = expect < SW_HUGE_PAGE / elem ? expect * elem : SW_HUGE_PAGE;
  return (sw__vec){ .elem = elem, .next = bytes < SW__CHUNK0 ? SW__CHUNK0 : bytes };
}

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
  size_t bytes = v->next < SW__CHUNK0 ? SW__CHUNK0 : v->next;
  size_t per = bytes / v->elem;
  if (per < m)
    per = m;
  int mapped = per * v->elem >= SW_HUGE_PAGE;
  char *base = mapped ? sw_huge_map(per * v->elem) : malloc(per * v->elem);
  if (base == NULL)
    return SW_ENOMEM;
  v->next = bytes < SW_HUGE_PAGE ? 2 * bytes : SW_HUGE_PAGE;
  v->chunk[v->nchunk++] = (sw__chunk){ base, 0, per, mapped };
  return 0;
}

/* Where the next element goes (after sw__vec_room). */
static void *
sw__vec_next(const sw__vec *v)
{
  const sw__chunk *c = &v->chunk[v->nchunk - 1];
  return c->base + c->used * v->elem;
}

/* The next n elements' slots, within the room made. */
static void *
sw__vec_take(sw__vec *v, size_t n)
{
  sw__chunk *c = &v->chunk[v->nchunk - 1];
  void *p = c->base + c->used * v->elem;
  v->n += n;
  c->used += n;
  return p;
}

static void
sw__vec_free(sw__vec *v)
{
  for (size_t c = 0; c < v->nchunk; c++) {
    if (v->chunk[c].mapped)
      sw_huge_unmap(v->chunk[c].base, v->chunk[c].cap * v->elem);
    else
      free(v->chunk[c].base);
  }
  free(v->chunk);
  memset(v, 0, sizeof *v);
}

/* What a built encoding owns (sw_encoding.store): the parts' vectors, and
 * the rows when they were mapped. */
#define SW__ENC_MAX_THREADS 64
typedef struct {
  int n;
  sw__vec v[2 * SW__ENC_MAX_THREADS];
  sw__arena ar[SW__ENC_MAX_THREADS];
  size_t rows_mapped;   /* bytes of e->rows when mapped, else 0 */
} sw__store;

int
sw_classifier_direct(const sw_volume *vol, const sw_classifier *c)
{
  return c->qscale == 1.0 && vol->type != SW_TYPE_FLOAT32;
}

/* The whole volume as codes (for samples that are not their own codes),
 * once for all the axes a caller builds (sw_encode_cache). */
static uint16_t *
sw__code_volume(const sw_volume *vol, const sw_classifier *c)
{
  size_t n = vol->nvoxels;
  if (n > SIZE_MAX / sizeof(uint16_t))
    return NULL;
  uint16_t *q = sw_huge_map(n * sizeof *q);
  if (q == NULL)
    return NULL;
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

void
sw_encode_cache_free(sw_encode_cache *c)
{
  if (c == NULL)
    return;
  sw_huge_unmap(c->codes, c->nvoxels * sizeof *c->codes);
  sw_huge_unmap(c->grads, c->nvoxels * sizeof *c->grads);
  memset(c, 0, sizeof *c);
}

/* One thread's share of an encoding: layers [k0, k1) into its own arrays,
 * with row offsets relative to them; merged in layer order afterwards. */
typedef struct {
  const sw_volume *vol;
  const sw_classifier *c;
  const sw__src *src;
  const sw_encoding *e;    /* shape only */
  uint32_t *grads;         /* with gradients: the shared gradient volume */
  size_t k0, k1;
  sw_enc_row *rows;            /* the encoding's, written for layers [k0, k1) */
  sw__vec runs, offs;          /* handed to the encoding's store afterwards, */
  sw__arena ar;                /* with the voxel rows */
  uint32_t *rowix;             /* unshaded: each row's first index in ar, (k - k0) * n[1] + j */
  size_t active_cells, ncols;
  int err;
} sw__enc_part;

/* The gradient codes of the corners of the cells that a z-axis encoding
 * would store, for slices [k0, k1), made in the volume's own order: most
 * of what every axis's encoding then needs, made where neighbouring samples
 * and codes share cache lines (an x-axis encoding visits them a cache line
 * apiece).  Whatever it misses, the encodings make as they go. */
static inline __attribute__((always_inline)) void
sw__fill_kind(sw__enc_part *pt, int32_t *zbuf, uint64_t *skip, const int kind)
{
  const sw_volume *vol = pt->vol;
  const int32_t *zr = pt->c->zrun;
  const size_t nx = vol->dims[0], ny = vol->dims[1];
  sw__gctx g;
  sw__gctx_init(&g, vol, pt->src, pt->c->qscale, pt->grads);
  int32_t *zt = zbuf, *zb = zbuf + nx;
  for (size_t k = pt->k0; k < pt->k1; k++) {
    const size_t sk = k * nx * ny;
    for (size_t x = 0; x < nx; x++)
      zb[x] = zr[sw__code_at(pt->src, sk + x, kind)];
    for (size_t j = 0; j < ny; j++) {
      const size_t jb = j + 1 < ny ? j + 1 : j;
      int32_t *tmp = zt;
      zt = zb;
      zb = tmp;
      for (size_t x = 0; x < nx; x++)
        zb[x] = zr[sw__code_at(pt->src, sk + jb * nx + x, kind)];
      const int32_t *zr2[2] = { zt, zt }, *zb2[2] = { zb, zb };
      sw__skip_bits(zr2, zb2, 1, nx, skip);
      /* A stretch of stored cells [x, xe) has columns x .. xe (the last
       * cell doubles column nx - 1). */
      for (size_t x = sw__bit_find(skip, 0, nx, 0); x < nx;) {
        const size_t xe = sw__bit_find(skip, x, nx, 1), xl = xe < nx ? xe : nx - 1;
        sw__grad_xrow(&g, j, k, x, xl);
        if (jb != j)
          sw__grad_xrow(&g, jb, k, x, xl);
        x = sw__bit_find(skip, xe, nx, 0);
      }
    }
  }
}

static void *
sw__fill_part(void *arg)
{
  sw__enc_part *pt = arg;
  const size_t nx = pt->vol->dims[0];
  /* Only a head start: without memory for it the encodings do it all. */
  int32_t *zbuf = malloc(2 * nx * sizeof *zbuf);
  uint64_t *skip = malloc((nx + 63) / 64 * sizeof *skip);
  if (zbuf != NULL && skip != NULL) {
    switch (pt->src->kind) {
    case 0: sw__fill_kind(pt, zbuf, skip, 0); break;
    case 1: sw__fill_kind(pt, zbuf, skip, 1); break;
    case 2: sw__fill_kind(pt, zbuf, skip, 2); break;
    default: sw__fill_kind(pt, zbuf, skip, 3); break;
    }
  }
  free(zbuf);
  free(skip);
  return NULL;
}

/* Runs fn over parts[0 .. n), parts 1.. on threads of their own (in this
 * thread when one cannot start). */
static void
sw__run_parts(void *(*fn)(void *), sw__enc_part *parts, int n)
{
  pthread_t tids[SW__ENC_MAX_THREADS];
  int started = 0;
  for (int t = 1; t < n; t++) {
    if (pthread_create(&tids[t], NULL, fn, &parts[t]) != 0)
      break;
    started = t;
  }
  fn(&parts[0]);
  for (int t = 1; t <= started; t++)
    pthread_join(tids[t], NULL);
  for (int t = started + 1; t < n; t++)
    fn(&parts[t]);
}

static void *
sw__encode_part(void *arg)
{
  sw__enc_part *pt = arg;
  const sw_encoding *e = pt->e;
  const sw_classifier *c = pt->c;
  const int depth = e->depth;
  const size_t ni = e->n[0], nj = e->n[1], plane_n = ni * nj;
  const size_t cw = 2 * (size_t)depth;
  sw__gctx gctx;
  sw__gctx_init(&gctx, pt->vol, pt->src, c->qscale, pt->grads);
  sw__ztab ztab;
  sw__ztab_init(&ztab, c);

  /* The slices, gathered along the volume's contiguous axis. */
  sw__slices sl;
  memset(&sl, 0, sizeof sl);
  sl.src = pt->src;
  sl.ni = ni;
  sl.nj = nj;
  const size_t st[3] = { 1, pt->vol->dims[0], pt->vol->dims[0] * pt->vol->dims[1] };
  for (int a = 0; a < 3; a++)
    sl.sr[a] = pt->vol->dims[e->perm[a]] > 1 ? st[e->perm[a]] : 0;
  sl.blk = 1;
  if (sl.sr[2] == 1 && sl.sr[0] != 1 && sl.sr[1] != 1) {
    /* The x-axis encoding: a block of slices per pass over the volume. */
    const size_t plane_bytes = plane_n * sizeof(uint16_t);
    size_t b = SW__BLK_BYTES / plane_bytes;
    if (b < 8 && plane_bytes <= SW__BLK_BYTES / 2)
      b = 8;   /* one tile of slices */
    sl.blk = b < 1 ? 1 : (b > SW__BLK ? SW__BLK : b);
  }
  sl.kend = pt->k1 + (size_t)depth - 1;
  uint16_t *slbuf = NULL;
  /* Two rows of zero runs a plane of each layer held (sw__slices). */
  int32_t *zbuf = malloc((sl.blk + 1) * 2 * (size_t)depth * ni * sizeof *zbuf);
  uint64_t *skip = malloc((ni + 63) / 64 * sizeof *skip);
  int ok = zbuf != NULL && skip != NULL;
  if (ok && plane_n > SIZE_MAX / sizeof(uint16_t) / (sl.blk + 1))
    ok = 0;
  /* A block of slices (4 MiB for an x axis) in huge pages: fresh 4 KiB
   * pages of a malloc'd block were a sixth of an x-axis build. */
  const size_t slbytes = (sl.blk + 1) * plane_n * sizeof *slbuf;
  if (ok) {
    slbuf = slbytes >= SW__MAP_MIN ? sw_huge_map(slbytes) : malloc(slbytes);
    ok = slbuf != NULL;
  }
  if (!ok)
    goto fail;
  for (size_t b = 0; b <= sl.blk; b++)
    sl.pl[b] = slbuf + b * plane_n;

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
  size_t k = pt->k0;
  while (k < pt->k1) {
    if (depth == 1 && (k < clo[2] || k > chi[2])) {
      k++;
      continue;   /* a slice no kept sample reaches: its rows stay empty */
    }
    /* Slice k+1 first: gathering it keeps slice k.  Then every layer whose
     * slices are held, row j of each in turn: the x-axis encoding's rows j
     * of a block read the same cache lines of the gradient volume (a line
     * holds 16 consecutive slices' voxels), once a block, not once a
     * slice.  Other axes hold one slice, so one layer. */
    if (depth == 2)
      sw__slice(&sl, k + 1);
    sw__slice(&sl, k);
    size_t kn = sl.k0 + sl.n - (size_t)(depth - 1);
    kn = (kn < pt->k1 ? kn : pt->k1) - k;
    const uint16_t *pls[SW__BLK + 1][2];
    int32_t *zt[SW__BLK + 1][2], *zb[SW__BLK + 1][2];
    int32_t ut[SW__BLK + 1][2], ub[SW__BLK + 1][2];   /* their sw__zrow values */
    for (size_t l = 0; l < kn; l++) {
      for (int d = 0; d < depth; d++) {
        pls[l][d] = sl.pl[k + l + (size_t)d - sl.k0];
        zt[l][d] = zbuf + ((l * (size_t)depth + (size_t)d) * 2) * ni;
        zb[l][d] = zt[l][d] + ni;
        /* Each sample's zero run once: row j's bottom is row j+1's top. */
        ub[l][d] = sw__zrow(c, &ztab, pls[l][d], ni, zb[l][d]);
      }
      if (depth == 1)
        pls[l][1] = pls[l][0];
    }
    /* Each layer's previous cell row: its runs read voxel row j as their
     * bottom, so their bottom offsets are set with row j's. */
    sw__vrow_runs prv[SW__BLK + 1];
    for (size_t j = 0; j < nj; j++) {
      size_t jb = j + 1 < nj ? j + 1 : j;
      for (size_t l = 0; l < kn; l++) {
        const size_t kk = k + l;
        for (int d = 0; d < depth; d++) {
          int32_t *tmp = zt[l][d];
          zt[l][d] = zb[l][d];
          zb[l][d] = tmp;
          ut[l][d] = ub[l][d];
          if (jb != j)
            ub[l][d] = sw__zrow(c, &ztab, pls[l][d] + jb * ni, ni, zb[l][d]);
          else
            memcpy(zb[l][d], zt[l][d], ni * sizeof *zb[l][d]);
        }
        if (j == 0)
          prv[l] = (sw__vrow_runs){ NULL, NULL, 0, 1 };
        /* A row has at most ni runs, and a voxel row ni + 1 columns. */
        int err = 0;
        if (sw__vec_room(&pt->runs, ni) || sw__vec_room(&pt->offs, cw * ni) ||
            (err = sw__arena_room(&pt->ar, (pt->ar.grad ? 1 : cw) * (size_t)depth * (ni + 1))) != 0) {
          pt->err = err ? err : SW_ENOMEM;
          goto out;
        }
        sw_enc_row *er = &pt->rows[kk * nj + j];
        sw__vrow_runs cur = { sw__vec_next(&pt->runs), NULL, 0, 0 };
        size_t rlo = clo[0], rhi = chi[0], ncols = 0;
        const int kept = !(kk < clo[2] || kk > chi[2] || j < clo[1] || j > chi[1] ||
                           (ncp > 0 && !sw_clip_row_cells((const double (*)[4])cp, ncp, j, kk,
                                                          depth, &rlo, &rhi)));
        if (kept && sw__zrun_rows(ut[l], ub[l], depth) < 0) {
          sw__skip_bits((const int32_t *const *)zt[l], (const int32_t *const *)zb[l], depth, ni, skip);
          size_t i = rlo;
          const size_t iend = rhi + 1 < ni ? rhi + 1 : ni;
          while (i < iend) {
            const size_t start = sw__bit_find(skip, i, iend, 0);
            i = sw__bit_find(skip, start, iend, 1);
            if (i > start) {
              sw_run *run = sw__vec_take(&pt->runs, 1);
              *run = (sw_run){ (uint32_t)start, (uint32_t)(i - start) };
              ncols += i - start + 1;
              pt->active_cells += i - start;
            }
          }
        }
        cur.n = (uint32_t)((const sw_run *)sw__vec_next(&pt->runs) - cur.runs);
        if (!pt->ar.grad) {
          /* Unshaded: the row's sides whole, from voxel rows j and jb of
           * each plane (a row's columns are disjoint: ncols <= ni + 1). */
          if (cur.n > 0) {
            const uint16_t *vr[4];
            for (int d = 0; d < depth; d++) {
              vr[2 * d] = pls[l][d] + j * ni;
              vr[2 * d + 1] = pls[l][d] + jb * ni;
            }
            pt->rowix[(kk - pt->k0) * nj + j] =
                (uint32_t)sw__vrow_sides(&pt->ar, cur.runs, cur.n, ncols, ni, depth, vr);
            *er = (sw_enc_row){ .runs = cur.runs, .nruns = cur.n, .ncols = (uint32_t)ncols };
            pt->ncols += ncols;
          }
          continue;
        }
        if (cur.n > 0) {
          cur.off = sw__vec_take(&pt->offs, cw * cur.n);
          er->runs = cur.runs;
          er->off = cur.off;
          er->nruns = cur.n;
          er->ncols = (uint32_t)ncols;
          pt->ncols += ncols;
        }
        /* Voxel row j of each plane: the bottom of the row before, the top
         * of this one. */
        for (int d = 0; d < depth; d++) {
          prv[l].slot = 2 * d + 1;
          cur.slot = 2 * d;
          sw__vrow_put(&pt->ar, e, pt->vol->dims, &gctx, kk + (size_t)d, j, pls[l][d] + j * ni,
                       &prv[l], &cur);
        }
        /* The last row is its own bottom (the doubled last row). */
        if (jb == j)
          for (size_t r = 0; r < cw * cur.n; r += 2)
            cur.off[r + 1] = cur.off[r];
        prv[l] = cur;
      }
    }
    k += kn;
  }
  goto out;
fail:
  pt->err = SW_ENOMEM;
out:
  free(zbuf);
  free(skip);
  if (slbytes >= SW__MAP_MIN)
    sw_huge_unmap(slbuf, slbytes);
  else
    free(slbuf);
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
                     int threads, sw_encode_cache *cache, sw_diag *diag)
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

  sw__enc_part parts[SW__ENC_MAX_THREADS], fill[SW__ENC_MAX_THREADS];
  memset(parts, 0, sizeof parts);
  int err = 0, fresh_grads = 0;
  /* The caller's cache when it keeps one across axes, else one of ours for
   * this build. */
  sw_encode_cache own = { 0 };
  if (cache == NULL)
    cache = &own;
  cache->nvoxels = vol->nvoxels;
  if (cache->codes == NULL && !sw_classifier_direct(vol, c) &&
      (cache->codes = sw__code_volume(vol, c)) == NULL)
    err = SW_ENOMEM;
  if (!err && with_grad && cache->grads == NULL) {
    if (vol->nvoxels > SIZE_MAX / sizeof(uint32_t) ||
        (cache->grads = sw_huge_map(vol->nvoxels * sizeof(uint32_t))) == NULL)
      err = SW_ENOMEM;
    fresh_grads = 1;
  }
  sw__src src = { cache->codes, vol->data, vol->type, (long)c->vmin, 0 };
  if (src.q == NULL)
    src.kind = vol->type == SW_TYPE_UINT8 ? 1 : (vol->type == SW_TYPE_INT16 ? 2 : 3);
  sw__store *st = calloc(1, sizeof *st);
  size_t rows_bytes = e->nrows * sizeof *e->rows;
  if (st != NULL && e->nrows <= SIZE_MAX / sizeof *e->rows) {
    if (rows_bytes >= SW__MAP_MIN) {
      e->rows = sw_huge_map(rows_bytes);
      st->rows_mapped = e->rows != NULL ? rows_bytes : 0;
    } else {
      e->rows = calloc(e->nrows ? e->nrows : 1, sizeof *e->rows);
    }
  }
  e->store = st;
  if (err || st == NULL || e->rows == NULL) {
    err = SW_ENOMEM;
    goto done;
  }
  for (int t = 0; t < threads; t++) {
    sw__enc_part *pt = &parts[t];
    pt->vol = vol;
    pt->c = c;
    pt->src = &src;
    pt->e = e;
    pt->grads = with_grad ? cache->grads : NULL;
    pt->k0 = e->layers * (size_t)t / (size_t)threads;
    pt->k1 = e->layers * (size_t)(t + 1) / (size_t)threads;
    pt->rows = e->rows;
    /* First chunks sized for an eighth of the part's cells stored: a large
     * volume's encoding then starts in huge pages (4 KiB pages of the
     * doubling chunks below 2 MiB were a tenth of a shaded build). */
    const size_t cells = (pt->k1 - pt->k0) * e->n[0] * e->n[1] / 8;
    pt->runs = sw__vec_make(sizeof(sw_run), cells / 4);
    pt->offs = sw__vec_make(cw * sizeof(uint32_t), cells / 4);
    pt->ar.grad = with_grad;
    pt->ar.expect = cells * (size_t)depth * (with_grad ? 1 : 2);
    if (!with_grad && (pt->rowix = calloc((pt->k1 - pt->k0) * e->n[1] + 1, sizeof *pt->rowix)) == NULL)
      err = SW_ENOMEM;
  }
  if (err)
    goto done;
  /* The head start is the z-axis encoding's own order: a first build along
   * z makes the same codes in the same order itself. */
  if (fresh_grads && axis != 2 && vol->dims[0] > 1 && vol->dims[1] > 1 && vol->dims[2] > 1) {
    int ft = (size_t)threads < vol->dims[2] ? threads : (int)vol->dims[2];
    for (int t = 0; t < ft; t++) {
      sw__enc_part fp = parts[t];
      fp.k0 = vol->dims[2] * (size_t)t / (size_t)ft;
      fp.k1 = vol->dims[2] * (size_t)(t + 1) / (size_t)ft;
      fill[t] = fp;
    }
    sw__run_parts(sw__fill_part, fill, ft);
  }
  sw__run_parts(sw__encode_part, parts, threads);

  /* The rows point into the parts' chunks and arenas, which the encoding
   * keeps; their sides take the arenas' final addresses. */
  for (int t = 0; t < threads; t++) {
    sw__enc_part *pt = &parts[t];
    if (pt->err)
      err = pt->err;
    for (size_t r = pt->k0 * e->n[1]; r < pt->k1 * e->n[1]; r++) {
      sw_enc_row *er = &e->rows[r];
      if (er->nruns == 0)
        continue;
      er->codes = pt->ar.codes + (pt->rowix != NULL ? pt->rowix[r - pt->k0 * e->n[1]] : 0);
      er->norm = pt->ar.norm;
      er->glen = pt->ar.glen;
    }
    e->nruns += pt->runs.n;
    e->ncols += pt->ncols;
    e->vcols += pt->ar.n;
    e->active_cells += pt->active_cells;
    st->v[st->n++] = pt->runs;
    st->v[st->n++] = pt->offs;
    st->ar[t] = pt->ar;
    memset(&pt->runs, 0, sizeof pt->runs);
    memset(&pt->offs, 0, sizeof pt->offs);
    memset(&pt->ar, 0, sizeof pt->ar);
  }
  e->grad = with_grad;

done:
  sw_encode_cache_free(&own);
  for (int t = 0; t < threads; t++) {
    sw__vec_free(&parts[t].runs);
    sw__vec_free(&parts[t].offs);
    sw__arena_free(&parts[t].ar);
    free(parts[t].rowix);
  }
  if (err) {
    sw_encoding_free(e);
    if (err == SW_ERANGE)
      return sw_diag_set(diag, err, "encode: the axis-%d encoding needs more than 2^32 columns "
                         "a thread; use more threads", axis);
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
  sw__store *st = e->store;
  if (st != NULL && st->rows_mapped)
    sw_huge_unmap(e->rows, st->rows_mapped);
  else
    free(e->rows);
  if (st != NULL) {
    for (int i = 0; i < st->n; i++)
      sw__vec_free(&st->v[i]);
    for (int i = 0; i < SW__ENC_MAX_THREADS; i++)
      sw__arena_free(&st->ar[i]);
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
  if (e->store == NULL) {
    for (size_t k = 0; k < e->nrows; k++)
      n += sw_encoding_row_bytes(&e->rows[k], e->depth);
    return n;
  }
  /* Runs, and shaded their offsets and each voxel row once (5 bytes a
   * column), unshaded each row's sides (2 bytes a side's column). */
  const size_t cw = 2 * (size_t)e->depth;
  return n + e->nruns * (sizeof(sw_run) + (e->grad ? cw * sizeof(uint32_t) : 0)) +
         e->vcols * (sizeof(uint16_t) + (e->grad ? sizeof(uint16_t) + 1 : 0));
}
