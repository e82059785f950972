/* encode_vrow.c: the voxel rows of a locally built encoding (encode_int.h).
 *
 * Each voxel row is stored once, in a part's arena, holding the union of
 * the columns of the two cell rows that read it: the bottom of row j-1 and
 * the top of row j (sw_classify.h).  A run's columns are contiguous in the
 * union, so each run keeps one offset a side.  The arena grows by copying
 * into a mapping twice as large; the rows hold indices into it, and take
 * its final addresses when the part is done.  Unshaded rows are stored
 * whole instead, each with its sides one after another (sw__vrow_sides).
 */
#include "encode_int.h"
#include "sw_classify.h"
#include "sw_error.h"
#include "sw_hugemem.h"

#include <stdlib.h>
#include <string.h>

/* Arrays below this many bytes come from calloc, larger ones are mapped:
 * a cthead build's 0.9 MB of length codes in 4 KiB pages took 230 page
 * faults an axis. */
#define SW__ARENA_MAP_MIN ((size_t)256 << 10)

static void *
sw__arena_alloc(size_t bytes)
{
  return bytes >= SW__ARENA_MAP_MIN ? sw_huge_map(bytes) : calloc(1, bytes ? bytes : 1);
}

static void
sw__arena_release(void *p, size_t bytes)
{
  if (bytes >= SW__ARENA_MAP_MIN)
    sw_huge_unmap(p, bytes);
  else
    free(p);
}

void
sw__arena_free(sw__arena *a)
{
  sw__arena_release(a->codes, a->cap * sizeof *a->codes);
  sw__arena_release(a->norm, a->cap * sizeof *a->norm);
  sw__arena_release(a->glen, a->cap * sizeof *a->glen);
  memset(a, 0, sizeof *a);
}

int
sw__arena_room(sw__arena *a, size_t m)
{
  if (a->cap - a->n >= m)
    return 0;
  /* Indices are 32-bit (sw_enc_row.off). */
  if (m > (size_t)UINT32_MAX - 8 - a->n)
    return SW_ERANGE;
  size_t cap = a->cap ? 2 * a->cap : a->expect;
  if (cap < a->n + m)
    cap = a->n + m;
  if (cap > (size_t)UINT32_MAX)
    cap = (size_t)UINT32_MAX;
  /* A whole number of 32-bit words of each array (sw_classify.h). */
  cap = (cap + 3) & ~(size_t)3;
  sw__arena b = *a;
  b.cap = cap;
  b.codes = sw__arena_alloc(cap * sizeof *b.codes);
  b.norm = a->grad ? sw__arena_alloc(cap * sizeof *b.norm) : NULL;
  b.glen = a->grad ? sw__arena_alloc(cap * sizeof *b.glen) : NULL;
  if (b.codes == NULL || (a->grad && (b.norm == NULL || b.glen == NULL))) {
    b.n = 0;
    sw__arena_free(&b);
    return SW_ENOMEM;
  }
  if (a->n > 0) {
    memcpy(b.codes, a->codes, a->n * sizeof *a->codes);
    if (a->grad) {
      memcpy(b.norm, a->norm, a->n * sizeof *a->norm);
      memcpy(b.glen, a->glen, a->n * sizeof *a->glen);
    }
  }
  sw__arena_free(a);
  *a = b;
  return 0;
}

/* Codes of columns s .. t of a voxel row of ni (t = ni: the last again). */
static void
sw__cols_copy(uint16_t *d, const uint16_t *src, size_t s, size_t t, size_t ni)
{
  const size_t te = t < ni ? t : ni - 1;
  memcpy(d, src + s, (te - s + 1) * sizeof *d);
  if (t == ni)
    d[t - s] = src[ni - 1];
}

#define SW__PEND 32
/* Makes the np voxels px (indices pb) that columns pxx lack, into nc and
 * lc (which start at column x0); 0, the voxels pending after. */
static size_t
sw__vrow_made(const sw__gctx *g, size_t np, const size_t (*px)[3], const size_t *pb,
              const size_t *pxx, size_t x0, uint16_t *nc, uint8_t *lc)
{
  uint32_t pv[SW__PEND];
  sw__grad_many(g, np, px, pb, pv);
  for (size_t p = 0; p < np; p++) {
    nc[pxx[p] - x0] = (uint16_t)pv[p];
    lc[pxx[p] - x0] = (uint8_t)(pv[p] >> 16);
  }
  return 0;
}

/* The gradient codes of columns [x0, x1] (x1 may be ni: the last column
 * doubled) of voxel row jr of slice kr, into nc and lc. */
static void
sw__vrow_grads(const sw_encoding *e, const size_t dims[3], const sw__gctx *g, size_t kr,
               size_t jr, size_t x0, size_t x1, uint16_t *nc, uint8_t *lc)
{
  const size_t ni = e->n[0];
  const size_t n0 = dims[e->perm[0]], n1 = dims[e->perm[1]], n2 = dims[e->perm[2]];
  size_t x[3];
  x[e->perm[1]] = jr < n1 ? jr : n1 - 1;   /* single samples are doubled */
  x[e->perm[2]] = kr < n2 ? kr : n2 - 1;
  const size_t rowbase = x[e->perm[1]] * g->st[e->perm[1]] + x[e->perm[2]] * g->st[e->perm[2]];
  const size_t si = g->st[e->perm[0]];
  /* The z-axis encoding's columns are a row of the volume: their codes
   * are made four at a time first, then copied. */
  if (e->perm[0] == 0) {
    sw__grad_xrow(g, x[1], x[2], x0 < n0 ? x0 : n0 - 1, x1 < n0 ? x1 : n0 - 1);
    /* All made now: a plain copy (a third of this function's instructions
     * went to the tests below). */
    const size_t last = (ni < n0 ? ni : n0) - 1;
    for (size_t xx = x0; xx <= x1; xx++) {
      const uint32_t v = __atomic_load_n(&g->grads[rowbase + (xx < last ? xx : last)], __ATOMIC_RELAXED);
      nc[xx - x0] = (uint16_t)v;
      lc[xx - x0] = (uint8_t)(v >> 16);
    }
    return;
  }
  /* The voxels no build made yet, made SW__PEND at a time. */
  size_t px[SW__PEND][3], pb[SW__PEND], pxx[SW__PEND], np = 0;
  /* Columns up to xin are their own voxels (past it, the last again):
   * they walk the volume by a stride, with no clamps (a column took 34
   * instructions with them), asking for the lines 8 columns ahead (the
   * encodings other than z's read a voxel a cache line). */
  const size_t last = (ni < n0 ? ni : n0) - 1, xin = x1 < last ? x1 : last;
  const size_t xpf = xin >= x0 + 8 ? xin - 8 : x0 - 1;   /* prefetching up to here */
  const uint32_t *gp = g->grads + rowbase + x0 * si;
  for (size_t xx = x0; xx <= x1; xx++, gp += si) {
    if (xx > xin)
      gp = g->grads + rowbase + last * si;
    if (xx <= xpf)
      __builtin_prefetch(gp + 8 * si);
    const uint32_t v = __atomic_load_n(gp, __ATOMIC_RELAXED);
    if (__builtin_expect(v & SW__GRAD_MADE, 1)) {
      nc[xx - x0] = (uint16_t)v;
      lc[xx - x0] = (uint8_t)(v >> 16);
      continue;
    }
    x[e->perm[0]] = xx <= xin ? xx : last;
    memcpy(px[np], x, sizeof x);
    pb[np] = (size_t)(gp - g->grads);
    pxx[np++] = xx;
    if (np == SW__PEND)
      np = sw__vrow_made(g, np, (const size_t (*)[3])px, pb, pxx, x0, nc, lc);
  }
  if (np > 0)
    sw__vrow_made(g, np, (const size_t (*)[3])px, pb, pxx, x0, nc, lc);
}

void
sw__vrow_put(sw__arena *a, const sw_encoding *e, const size_t dims[3], const sw__gctx *g,
             size_t kr, size_t jr, const uint16_t *src, const sw__vrow_runs *prev,
             const sw__vrow_runs *cur)
{
  const size_t ni = e->n[0];
  const size_t cw = 2 * (size_t)e->depth;
  uint32_t ia = 0, ib = 0;
  while (ia < prev->n || ib < cur->n) {
    /* The next union interval [s, t] of columns starts at the earlier run
     * of the two rows and takes every run that meets or touches it. */
    const int from_a = ib == cur->n || (ia < prev->n && prev->runs[ia].start <= cur->runs[ib].start);
    const sw_run *r0 = from_a ? &prev->runs[ia] : &cur->runs[ib];
    const size_t s = r0->start, base = a->n;
    size_t t = s;
    for (;;) {
      if (ia < prev->n && prev->runs[ia].start <= t + 1) {
        const sw_run *r = &prev->runs[ia];
        prev->off[cw * ia++ + (size_t)prev->slot] = (uint32_t)(base + r->start - s);
        t = r->start + r->len > t ? r->start + r->len : t;
      } else if (ib < cur->n && cur->runs[ib].start <= t + 1) {
        const sw_run *r = &cur->runs[ib];
        cur->off[cw * ib++ + (size_t)cur->slot] = (uint32_t)(base + r->start - s);
        t = r->start + r->len > t ? r->start + r->len : t;
      } else {
        break;
      }
    }
    sw__cols_copy(a->codes + base, src, s, t, ni);
    if (a->grad)
      sw__vrow_grads(e, dims, g, kr, jr, s, t, a->norm + base, a->glen + base);
    a->n += t - s + 1;
  }
}

size_t
sw__vrow_sides(sw__arena *a, const sw_run *runs, uint32_t n, size_t ncols, size_t ni, int depth,
               const uint16_t *const vrow[4])
{
  const size_t base = a->n;
  for (int side = 0; side < 2 * depth; side++) {
    uint16_t *d = a->codes + base + (size_t)side * ncols;
    for (uint32_t r = 0; r < n; r++) {
      const size_t s = runs[r].start, t = s + runs[r].len;
      sw__cols_copy(d, vrow[side], s, t, ni);
      d += t - s + 1;
    }
  }
  a->n += 2 * (size_t)depth * ncols;
  return base;
}
