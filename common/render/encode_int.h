/* encode_int.h: what encode.c, encode_slices.c, encode_grad.c,
 * encode_vrow.c and encode_zrun.c share (private to the encodings of
 * sw_classify.h): where a build reads the samples' codes, the slices an
 * encoding part gathers, the gradient codes, the voxel rows and the zero
 * runs.  The part owns its sw__slices and the planes pl[] point into;
 * sw__slice fills them.  It owns its sw__arena until the encoding's store
 * takes it.
 */
#ifndef SW_ENCODE_INT_H
#define SW_ENCODE_INT_H

#include <stddef.h>
#include <stdint.h>

#include "sw_classify.h"
#include "sw_volume.h"

/* Where the gathers read codes: a code volume, or, when the codes are the
 * samples less vmin exactly (sw_classifier_direct), the samples themselves,
 * which saves the code volume's two bytes per sample. */
typedef struct {
  const uint16_t *q;    /* the code volume, or NULL */
  const void *raw;      /* else the samples, of type `type` */
  sw_scalar_type type;
  long off;             /* code = sample - off */
  int kind;             /* 0 the code volume, 1 uint8, 2 int16, 3 uint16 */
} sw__src;

/* Sample idx's code, the source's kind a constant where this is inlined, so
 * that each loop below compiles once per kind with no switch inside. */
static inline __attribute__((always_inline)) uint16_t
sw__code_at(const sw__src *s, size_t idx, const int kind)
{
  switch (kind) {
  case 0: return s->q[idx];
  case 1: return (uint16_t)((long)((const uint8_t *)s->raw)[idx] - s->off);
  case 2: return (uint16_t)((long)((const int16_t *)s->raw)[idx] - s->off);
  default: return (uint16_t)((long)((const uint16_t *)s->raw)[idx] - s->off);
  }
}

/* The slices a part has gathered: slices k0 .. k0+n-1 in pl[0 .. n-1], in
 * (i, j) order.  Slices come a block at a time, in the loop order that
 * reads the volume along its contiguous axis: rows when that is i, a plane
 * transposed when it is j, and up to SW__BLK slices at once when it is the
 * encoding's own axis (the x-axis encoding), which would otherwise read one
 * sample of each cache line per slice.  A block holds up to SW__BLK_BYTES
 * of slices: 32 of bonsai's, so that a pass reads half of each 8-bit
 * cache line it touches (at 512 KiB, 4 slices, every line was read 16
 * times, and bonsai's x axis took 1.4-1.6 times as long). */
#define SW__BLK 64
#define SW__BLK_BYTES ((size_t)4 << 20)
typedef struct {
  const sw__src *src;
  size_t ni, nj;
  size_t sr[3];          /* source strides of i, j, k (0: a doubled single sample) */
  size_t blk;            /* slices a block */
  size_t kend;           /* slices from here on are never needed */
  uint16_t *pl[SW__BLK + 1];
  size_t k0, n;
} sw__slices;

/* Slice k (see above): parts ask for their slices in increasing order. */
const uint16_t *sw__slice(sw__slices *sl, size_t k);

/* Gradient codes (encode_grad.c): made from the samples as SCENE.md says,
 * into the caller's gradient volume (sw_encode_cache.grads), where a voxel's
 * packed codes carry SW__GRAD_MADE once made.  Several threads may make
 * the same voxel's: they store the same value. */
#define SW__GRAD_MADE (1u << 24)
/* What a gradient needs of the volume, once per encoding part. */
typedef struct {
  const sw_volume *vol;
  const sw__src *q;
  size_t st[3];         /* world-axis strides */
  double f1[3], f2[3];  /* one-sided and central factors */
  double gscale;        /* the length codes' scale */
  uint32_t *grads;      /* the shared gradient volume (sw_encode_cache) */
} sw__gctx;
void sw__gctx_init(sw__gctx *g, const sw_volume *vol, const sw__src *q, double qscale,
                   uint32_t *grads);
/* The codes of n voxels anywhere (x[i] world coordinates, base[i] index),
 * made and kept; their packed values into v. */
void sw__grad_many(const sw__gctx *g, size_t n, const size_t (*x)[3], const size_t *base,
                   uint32_t *v);
/* Makes the codes of those of voxels xa .. xb of the volume's row (y, z)
 * not made yet. */
void sw__grad_xrow(const sw__gctx *g, size_t y, size_t z, size_t xa, size_t xb);

/* Voxel rows (encode_vrow.c): one part's codes, gradient directions and
 * lengths at the same indices, elements [0, n) in use of cap (a multiple of
 * 4, the rest zero).  Grows by copying, so the rows hold indices until the
 * part is done. */
typedef struct {
  uint16_t *codes, *norm;   /* norm NULL without gradients */
  uint8_t *glen;
  size_t n, cap;
  size_t expect;            /* the first capacity */
  int grad;
} sw__arena;
/* Room for m more elements (SW_ENOMEM, or SW_ERANGE past 32-bit indices). */
int sw__arena_room(sw__arena *a, size_t m);
void sw__arena_free(sw__arena *a);   /* accepts a zeroed arena */
/* A cell row's runs as a voxel row sees them: its n runs and their
 * offsets (off[2 * depth * r + slot], written for the side `slot`). */
typedef struct {
  const sw_run *runs;
  uint32_t *off;
  uint32_t n;
  int slot;
} sw__vrow_runs;
/* Appends voxel row jr of slice kr (src: its codes, ni of them) to a: the
 * union of the columns of runs `prev` (the cell row that reads it as its
 * bottom) and `cur` (as its top), setting their offsets into it, with the
 * gradient codes when a has them.  Room for ni + 1 elements first. */
void sw__vrow_put(sw__arena *a, const sw_encoding *e, const size_t dims[3], const sw__gctx *g,
                  size_t kr, size_t jr, const uint16_t *src, const sw__vrow_runs *prev,
                  const sw__vrow_runs *cur);
/* Appends a cell row's 2 * depth sides one after another, ncols columns
 * each (sw_classify.h's form with off NULL): side s reads voxel row vrow[s]
 * (ni codes; column ni is the last again) at the columns of the n runs.
 * Unshaded rows take this form: a run reaches its sides with no offsets to
 * load (cthead ct-bone's short runs paid 1.19 -> 1.43x VolPack for them).
 * Returns the first side's index; room for 2 * depth * ncols first. */
size_t sw__vrow_sides(sw__arena *a, const sw_run *runs, uint32_t n, size_t ncols, size_t ni,
                      int depth, const uint16_t *const vrow[4]);

/* sw_classifier.zrun as a few intervals of codes, when it is: interval r
 * starts at code start[r] and holds zero run val[r] (or -1).  Transfer
 * functions are a handful of ramps, so a code's run is then found by
 * comparing it with the starts, eight codes at a time, instead of a table
 * read per sample (a third of the build's own time in the profile). */
#define SW__ZIV 8
typedef struct {
  int n;                    /* intervals; 0: read the table */
  uint16_t start[SW__ZIV];
  int16_t val[SW__ZIV];
} sw__ztab;
void sw__ztab_init(sw__ztab *t, const sw_classifier *c);
/* The zero runs of one row of n codes q into z; returns the row's one zero
 * run when every code is in it, else -1. */
int32_t sw__zrow(const sw_classifier *c, const sw__ztab *t, const uint16_t *q, size_t n,
                 int32_t *z);
/* Which cells of a cell row are skipped (its rows' zero runs zt, zb, and
 * planes at depth 2): bit x of sk, (n + 63) / 64 words. */
void sw__skip_bits(const int32_t *const zt[2], const int32_t *const zb[2], int depth, size_t n,
                   uint64_t *sk);

/* A cell row's one zero run (its rows' zrow values, planes at depth 2),
 * or -1 when it may store cells. */
static inline int32_t
sw__zrun_rows(const int32_t ut[2], const int32_t ub[2], int depth)
{
  int same = ut[0] == ub[0];
  if (depth == 2)
    same &= (ut[1] == ut[0]) & (ub[1] == ut[0]);
  return same ? ut[0] : -1;
}

/* The first x in [i, end) whose bit in w is `one`, else end. */
static inline size_t
sw__bit_find(const uint64_t *w, size_t i, size_t end, int one)
{
  while (i < end) {
    uint64_t v = (one ? w[i >> 6] : ~w[i >> 6]) >> (i & 63);
    if (v != 0) {
      i += (size_t)__builtin_ctzll(v);
      return i < end ? i : end;
    }
    i = (i | 63) + 1;
  }
  return end;
}

#endif
