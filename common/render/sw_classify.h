/* sw_classify.h: classification tables and run-length-encoded volumes.
 *
 * A classifier ties a volume's value range to a transfer function: volume
 * samples are quantised to 16-bit codes q = (v - vmin) * qscale (exact for
 * integer data whose range fits 16 bits) and the transfer function is
 * tabulated at `bins` evenly spaced codes.  The renderer interpolates q
 * bilinearly in a slice and looks the result up (post-classification), so the
 * table holds the exact transfer function at the bin centres.
 *
 * An encoding holds, for one principal axis, the volume's slices (or the
 * slabs between them) as rows of cells; a cell is stored only if the transfer function is non-zero
 * somewhere on the range of its corner samples, so every sample the renderer
 * can draw from it is non-transparent or at least could be, and everything
 * skipped is exactly transparent.  Runs of stored cells carry their columns
 * of codes, and when shading the gradient code of each of those samples
 * (sw_grad_code: the world-space gradient's direction and length, in three
 * bytes).
 * Encodings depend only on the volume and the transfer function; they are
 * built once per axis and reused by every view along that axis.
 */
#ifndef SW_CLASSIFY_H
#define SW_CLASSIFY_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "sw_error.h"
#include "sw_tf.h"
#include "sw_volume.h"

#define SW_CLASSIFY_DEFAULT_BINS 4096
#define SW_CLASSIFY_MAX_BINS 65536

typedef struct sw_classifier {
  int channels;        /* 1 gray, 3 rgb */
  size_t bins;         /* table entries, >= 1 */
  double vmin;         /* value of code 0 */
  double qscale;       /* codes per value unit */
  uint32_t qmax;       /* largest code */
  float tscale;        /* bins per code: bin = (int)(q * tscale + 0.5) */
  double *alpha;       /* bins: transfer-function alpha at each bin */
  float *color;        /* bins * channels */
  uint32_t *nz_prefix; /* bins + 1: count of bins with alpha > 0 below b */
  uint32_t *nz_lo;     /* qmax + 1: nz_prefix[bin(q)] */
  uint32_t *nz_hi;     /* qmax + 1: nz_prefix[bin(q) + 1] */
  int32_t *zrun;       /* qmax + 1: the zero-alpha run holding bin(q), or -1 */
} sw_classifier;

int sw_classifier_init(sw_classifier *c, const sw_volume *vol, const sw_tf *tf,
                       size_t bins, sw_diag *diag);
/* Given channels, bins, vmin, qscale, qmax, tscale, alpha and color (owned
 * by c), builds the derived tables (nz_prefix, nz_lo, nz_hi, zrun): used by
 * sw_classifier_init and by a cluster worker rebuilding the coordinator's
 * classifier from the wire. */
int sw_classifier_finish(sw_classifier *c, sw_diag *diag);
void sw_classifier_destroy(sw_classifier *c);   /* accepts a zeroed struct */
/* Opacity-corrected, premultiplied tables for samples delta world units
 * apart: full[b] = (alpha_D, alpha_D * colour...) with alpha_D = 1 - (1 -
 * alpha)^delta, and half[b] the same for delta / 2 (the ray's end samples:
 * the trapezoid rule).  Each holds bins * (1 + channels) floats. */
void sw_classifier_tables(const sw_classifier *c, double delta, float *full,
                          float *half);
/* Code of a volume value (rounded, clamped). */
uint16_t sw_classifier_code(const sw_classifier *c, double v);
/* True if some bin in [bin(qlo), bin(qhi)] has alpha > 0. */
static inline int
sw_classifier_any(const sw_classifier *c, unsigned qlo, unsigned qhi)
{
  return c->nz_hi[qhi] != c->nz_lo[qlo];
}

/* Gradient codes.  When shading, each sample's gradient g (SCENE.md:
 * central differences, value units per world unit) is kept in three bytes:
 * its direction as a 16-bit octahedral code (g / |g|_1 folded onto the
 * square [-1, 1]^2, 256 x 256 points) and its L1 length as an 8-bit log code
 * (SW_GRAD_STEPS codes per octave, of the length in classifier codes per
 * world unit times the smallest spacing, 2^-11.9 to 2^19.9; 0 is a zero
 * gradient).  Every 16-bit direction and every 8-bit
 * length is a valid code.  The compositor decodes the corners' gradients
 * (sw_grad_decode, sw_grad_len), interpolates them as SCENE.md does
 * and normalises with a reciprocal square root made of multiplications, so
 * shading takes no square root and no division.  The gradient's scale is
 * common to all samples and cancels in n = g / |g|. */
#define SW_GRAD_STEPS 8     /* length codes per octave (about 4.4% apart at worst) */
#define SW_GRAD_BIAS 96     /* length code of 1 code per world unit */

/* Codes of gradient (gx, gy, gz), its length measured as |g|_1 * scale
 * (lengths outside the codes' range are clamped to it). */
void sw_grad_code(float gx, float gy, float gz, double scale, uint16_t *dir,
                  uint8_t *len);
/* The same for four gradients (g[axis][lane]), packed dir | len << 16:
 * bit for bit sw_grad_code's (SSE2 where the build has it). */
void sw_grad_code4(const float g[3][4], double scale, uint32_t out[4]);
/* Eight at once, the same codes (AVX2 where the CPU has it, which halves
 * the instructions a code; else two sw_grad_code4). */
void sw_grad_code8(const float g[3][8], double scale, uint32_t out[8]);
/* sw_grad_len[c] = the L1 length of length code c, on the codes' scale,
 * 2^((c - SW_GRAD_BIAS) / SW_GRAD_STEPS); 0 for c = 0. */
extern const float sw_grad_len[256];
/* The unit-L1 direction of direction code c. */
static inline void
sw_grad_decode(unsigned c, float v[3])
{
  float u = (float)(c & 255u) * (1.0f / 127.5f) - 1.0f;
  float w = (float)(c >> 8) * (1.0f / 127.5f) - 1.0f;
  float au = fabsf(u), aw = fabsf(w);
  float z = 1.0f - au - aw;
  float t = -z > 0.0f ? -z : 0.0f;   /* the lower half is folded over the corners */
  v[0] = copysignf(au - t, u);
  v[1] = copysignf(aw - t, w);
  v[2] = z;
}

typedef struct sw_run {
  uint32_t start, len; /* cells start .. start+len-1; columns start .. start+len */
} sw_run;

/* Depth 1 encodes slices: cell row (k, j) holds 2x2 cells of slice k, and a
 * column reads the codes of voxel rows j (its top) and j+1 (its bottom).
 * Depth 2 encodes slabs between slices k and k+1 (2x2x2 cells), for renders
 * that sample between slices; a column reads top and bottom of slice k, then
 * of slice k+1, so that any point of the slab is one trilinear lookup.
 *
 * A row reads each of its 2 * depth sides (side s = 2 * plane + bottom: top
 * and bottom of slice k, then of slice k+1) from arrays of codes, gradient
 * directions and lengths at the same indices: run r's column start + x of
 * side s is at index sw_enc_side(row, r, colx, s) + x.  A locally built
 * shaded encoding stores each voxel row once, holding the union of the
 * columns of the two cell rows that read it (the bottom of row j-1 and the
 * top of row j), so that a row's off[] points both of its sides into shared
 * arrays: 5 bytes a shaded voxel where two interleaved copies took 10.  An
 * unshaded row, and a row from the wire (a cluster worker's), has off NULL:
 * its sides lie one after another, ncols each, run r's columns at colx, the
 * sum of (len + 1) over the runs before it (no offset to load a run).  Every array starts 4-byte aligned and is a whole number of
 * 32-bit words long, so that a vector kernel may load the words that hold
 * a run's columns. */
typedef struct sw_enc_row {
  const sw_run *runs;      /* nruns */
  const uint32_t *off;     /* nruns * 2*depth: run r's side s at off[2*depth*r + s], or NULL */
  const uint16_t *codes;   /* the sides' codes */
  const uint16_t *norm;    /* gradient direction codes at the same indices, or NULL */
  const uint8_t *glen;     /* gradient length codes at the same indices, with norm */
  uint32_t nruns, ncols;   /* ncols = sum of (len + 1) over the runs */
} sw_enc_row;

/* Where run r (its first column colx of the row's, sw_enc_row) begins in
 * side s's arrays, for a row of depth `depth`. */
static inline size_t
sw_enc_side(const sw_enc_row *row, uint32_t r, size_t colx, int side, int depth)
{
  return row->off != NULL ? row->off[2 * (size_t)depth * r + (size_t)side]
                          : (size_t)side * row->ncols + colx;
}

typedef struct sw_encoding {
  int axis;            /* principal axis this encodes */
  int depth;           /* 1: slices; 2: slabs */
  int perm[3];         /* world axes of (i, j, k) */
  size_t n[3];         /* render-grid sizes (sw_factor.h) */
  size_t layers;       /* n[2] slices, or n[2] - 1 slabs */
  size_t nrows;        /* layers * n[1] */
  sw_enc_row *rows;    /* row = layer * n[1] + j; the compositor reads only these */
  /* Storage of a locally built encoding, which the rows point into (opaque,
   * released by sw_encoding_free); a cluster worker's partial encoding
   * leaves it NULL and owns its rows' memory. */
  void *store;
  int grad;            /* rows carry gradient codes (shading) */
  size_t nruns, ncols;
  size_t vcols;        /* columns the voxel rows' arrays hold (locally built) */
  size_t active_cells;
} sw_encoding;

/* The shape of an encoding of a volume of these sizes: axis, depth, perm,
 * n, layers and nrows (rows and storage untouched).  The renderer's
 * encodings and a cluster worker's partial ones share it. */
void sw_encoding_shape(sw_encoding *e, const size_t dims[3], int axis, int depth);
/* Builds the encoding of vol for principal axis `axis` at depth 1 or 2,
 * with gradients when with_grad is set. */
int sw_encoding_build(sw_encoding **out, const sw_volume *vol,
                      const sw_classifier *c, int axis, int depth,
                      int with_grad, sw_diag *diag);
/* What a caller that builds several axes of one volume keeps between the
 * builds, so that each voxel is converted and its gradient coded once for
 * all three (VolPack's rule: it shades a voxel once for its three copies).
 * Zeroed before the first build; the builds fill it as they need (codes
 * only when the samples are not their own codes, grads only when shading);
 * released by sw_encode_cache_free once the caller builds no more axes.
 * grads holds a voxel's gradient codes (direction | length << 16 | 1 << 24)
 * once some build stored the voxel, 0 before: 4 bytes a voxel for as long
 * as the cache lives. */
typedef struct sw_encode_cache {
  uint16_t *codes;    /* nvoxels codes, i + nx*(j + ny*k), or NULL */
  uint32_t *grads;    /* nvoxels packed gradient codes, or NULL */
  size_t nvoxels;
} sw_encode_cache;
void sw_encode_cache_free(sw_encode_cache *c);   /* accepts NULL and a zeroed cache */
/* The same, splitting the layers over `threads` threads (same result),
 * with the caller's cache (NULL: one of its own, for this build only). */
int sw_encoding_build_mt(sw_encoding **out, const sw_volume *vol,
                         const sw_classifier *c, int axis, int depth,
                         int with_grad, int threads, sw_encode_cache *cache,
                         sw_diag *diag);
/* True when every code is the sample less vmin exactly (integer samples
 * whose range fits the codes): the encodings then read the samples and need
 * no code volume. */
int sw_classifier_direct(const sw_volume *vol, const sw_classifier *c);
void sw_encoding_free(sw_encoding *e);   /* accepts NULL */
/* Bytes the encoding holds: its struct, rows, runs, offsets and the voxel
 * rows' arrays (a locally built one), or the rows' own (a worker's). */
size_t sw_encoding_bytes(const sw_encoding *e);
/* Bytes of one row's runs, codes and gradient codes in the form a cluster
 * worker holds it (each side its own copy, the length codes padded to a
 * multiple of 4 bytes): a worker's memory for it, and the coordinator's
 * measure of what a worker holds. */
size_t sw_encoding_row_bytes(const sw_enc_row *r, int depth);

#endif
