/* sw_partition.h: how a frame is split among cluster workers, and how the
 * pieces are put back together.  Socket-free: the coordinator and the workers
 * call these, and cmocka tests them without a transport.
 *
 * Sheared partitions (m3, m4, weighted) split the intermediate image into
 * strips of whole scanlines; scanlines are independent (sw_composite.h), so
 * the strips are only merged, never composited, and the frame is bit for bit
 * the serial one.  What a strip costs and which encoding rows it reads are
 * computed from the run-length encoding with the compositor's own clipping
 * arithmetic (sw_partition_row_at, sw_partition_run_span below).
 *
 * Slice and volume partitions (m1, m2) give each worker a range of layers or
 * of cell rows; their partial images (premultiplied colour C and opacity A)
 * are composited with "over" in depth order: binary swap for m1, overlapping
 * scanline ranges for m2.
 *
 * m4 is the paper's equal-area partition of the sheared footprint (Yang, Lin
 * & Chung, section 4.1), computed from the factorization itself
 * (sw_partition_footprint, SW_FOOTPRINT_DENSITY).  The paper's printed
 * formulas and the exact equal-area sizes they are compared with live with
 * their test (tests/m4_paper.h), since nothing else uses them.
 *
 * m1's binary-swap schedule is sw_bswap.h.
 */
#ifndef SW_PARTITION_H
#define SW_PARTITION_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "sw_classify.h"
#include "sw_factor.h"

/* --partition names; weighted is the default. */
typedef enum {
  SW_PARTITION_UNKNOWN = 0,
  SW_PARTITION_M1,        /* slice partition, binary-swap compositing */
  SW_PARTITION_M2,        /* volume partition, overlapping strips composited */
  SW_PARTITION_M3,        /* sheared, equal scanline counts, merged */
  SW_PARTITION_M4,        /* sheared, equal footprint area, merged */
  SW_PARTITION_WEIGHTED,  /* sheared, measured cost against measured speed, merged */
  SW_PARTITION_LAST
} sw_partition_method;

/* "m1" .. "m4", "weighted"; SW_PARTITION_UNKNOWN for anything else. */
sw_partition_method sw_partition_method_from_name(const char *name);
/* The name of a method; "unknown" when out of range. */
const char *sw_partition_method_name(sw_partition_method m);

/* Scanlines [v0, v1) of the intermediate image (or, for slice partitions,
 * layers [v0, v1)); empty when v0 == v1. */
typedef struct sw_strip {
  int v0, v1;
} sw_strip;

/* ---- The compositor's clipping arithmetic ----
 *
 * These reproduce composite.c's expressions operation for operation;
 * test_partition checks them against sw_composite_stats.run_pixels.  They
 * belong in sw_composite.h, used by composite.c too, so the two cannot drift.
 */

/* Position in the slab of sub-sample m (0 at slice k, 1 at slice k+1), in ray
 * order; 0 for depth-1 encodings. */
static inline double
sw_partition_fk(const sw_factor *f, int depth, int nsub, int m)
{
  return depth == 1 ? 0.0 : (f->k_step > 0 ? (double)m / nsub : 1.0 - (double)m / nsub);
}

/* Samples per layer: substeps for slabs (plus the closing slice on the last
 * layer in ray order), one for slices. */
static inline int
sw_partition_nsamp(int depth, int substeps, int last)
{
  return depth == 1 ? 1 : substeps + (last != 0);
}

/* Cell row that scanline v samples in a plane whose vertical offset is o1
 * (place->o[1] + fk * f->sh[1]) and pixel-to-index step inv1, or -1 when it
 * samples none; row nj-1 is the doubled last row, hit only exactly. */
static inline long
sw_partition_row_at(long v, double inv1, double o1, long nj)
{
  double y = (double)v * inv1 + o1;
  long r = (long)(y + SW_FACTOR_SNAP + 1.0) - 1;
  double wjd = y - (double)r;
  if (r < 0 || r > nj - 1 || (r == nj - 1 && wjd > SW_FACTOR_SNAP))
    return -1;
  return r;
}

/* The horizontal placement of one sample plane: offset o0 (place->o[0] +
 * fk * f->sh[0]) and scale S0 (f->scale[0]); with one pixel per voxel
 * (S0 == 1) every pixel has the same cell offset ubase and weight uw. */
typedef struct sw_partition_span {
  double o0, S0;
  int unit;
  long ubase;
  float uw;
} sw_partition_span;

static inline void
sw_partition_span_init(sw_partition_span *s, double o0, double S0)
{
  s->o0 = o0;
  s->S0 = S0;
  s->unit = S0 == 1.0;
  s->ubase = 0;
  s->uw = 0.0f;
  if (s->unit) {
    s->ubase = (long)(o0 + SW_FACTOR_SNAP + 1e6) - 1000000;
    double wd = o0 - (double)s->ubase;
    s->uw = wd <= 0.0 ? 0.0f : (wd >= 1.0 ? 1.0f : (float)wd);
  }
}

/* Pixels [*ua, *ub] of a W-pixel scanline whose positions fall in cells
 * c0..c1 (c1 clamped to ni-1 first; closed at the last sample); returns the
 * pixel count, 0 (and *ua, *ub untouched) if none. */
static inline uint32_t
sw_partition_run_span(const sw_partition_span *s, long c0, long c1, long ni, uint32_t W,
                      uint32_t *ua, uint32_t *ub)
{
  if (c1 > ni - 1)
    c1 = ni - 1;
  long a, b;
  if (s->unit) {
    a = c0 - s->ubase;
    b = c1 - s->ubase - (c1 == ni - 1 && s->uw > 0.0f);
  } else {
    a = (long)ceil(((double)c0 - SW_FACTOR_SNAP - s->o0) * s->S0);
    b = c1 == ni - 1 ? (long)floor(((double)c1 + SW_FACTOR_SNAP - s->o0) * s->S0)
                     : (long)ceil(((double)c1 + 1.0 - SW_FACTOR_SNAP - s->o0) * s->S0) - 1;
  }
  if (a < 0)
    a = 0;
  if (b > (long)W - 1)
    b = (long)W - 1;
  if (a > b)
    return 0;
  *ua = (uint32_t)a;
  *ub = (uint32_t)b;
  return (uint32_t)(b - a) + 1;
}

/* ---- Cost and data of a strip ---- */

/* cost[v], v < f->height: the samples the compositor takes on scanline v
 * without early termination (sum over layers and sub-samples of the pixels
 * of the runs of the row it hits): sw_composite_stats.run_pixels of that
 * scanline rendered with stop_alpha > 1 (with early termination the
 * compositor estimates the runs of a scanline whose rays have all stopped).  substeps as in sw_composite_job (ignored at depth 1). */
void sw_partition_costs(const sw_encoding *e, const sw_factor *f, const sw_slice_place *place,
                        int substeps, double *cost);

/* The terms a strip's render time is linear in (sw_cost.h), per scanline:
 * terms[t * f->height + v] for term t: SW_COST_SAMPLES as sw_partition_costs,
 * SW_COST_ROWS the planes whose row on v is not empty (a row walked),
 * SW_COST_RUNS the runs of those rows, SW_COST_LINES 1 (the scanline's
 * pixels cleared, its plane loop).  SW_COST_TERMS * f->height entries. */
enum { SW_COST_SAMPLES, SW_COST_ROWS, SW_COST_RUNS, SW_COST_LINES, SW_COST_TERMS };
void sw_partition_cost_terms(const sw_encoding *e, const sw_factor *f,
                             const sw_slice_place *place, int substeps, double *terms);

/* cost[k], k < e->layers, by layer index: the same samples summed per layer. */
void sw_partition_layer_costs(const sw_encoding *e, const sw_factor *f,
                              const sw_slice_place *place, int substeps, double *cost);

/* Sets need[row] (e->nrows entries, row = layer * n[1] + j) to 1 for every
 * non-empty row that scanlines [v0, v1) read and to 0 otherwise; returns the
 * number of rows marked.  An encoding holding the marked rows (others empty)
 * renders [v0, v1) exactly as the full one. */
size_t sw_partition_rows_for_strip(const sw_encoding *e, const sw_factor *f,
                                   const sw_slice_place *place, int substeps, int v0, int v1,
                                   uint8_t *need);

/* missing[i] = need[i] && !has[i] over nrows rows; returns how many.  has is
 * not updated: the caller sets it once the rows are sent. */
size_t sw_partition_rows_missing(uint8_t *missing, const uint8_t *need, const uint8_t *has,
                                 size_t nrows);

/* ---- Strip partitions ---- */

/* m3: p strips of equal scanline counts (within one) over height scanlines. */
int sw_partition_equal(sw_strip *out, int p, int height);

/* Weighted: p contiguous strips over n items (scanlines) in order, worker w's
 * cost sum ~ total * speed[w] / sum(speed).  Each boundary is the prefix
 * nearest its target (so every share is off by at most half an item's cost);
 * in a run of zero-cost items the boundary takes its middle.  A worker of
 * speed 0 gets an empty strip; all-zero costs count every item as 1.  cost
 * NULL means unit costs, speed NULL equal speeds.  Returns SW_EINVAL for
 * p < 1, n < 0, a negative or non-finite cost or speed, or no positive speed. */
int sw_partition_weighted(sw_strip *out, int p, const double *cost, int n, const double *speed);
/* Equal finishing times with a fixed time per strip (issue 11): worker w
 * takes fixed_ms[w] for a strip plus its cost over speed[w], so with a
 * frame time T it does (T - fixed_ms[w]) * speed[w] of the total; T is
 * solved so that these add up to total.  eff[w] is that work, the weights
 * for sw_partition_weighted (which splits by weight alone).  A worker whose
 * fixed time leaves it less than SW_PARTITION_FIXED_FLOOR of what its speed
 * would do in T gets that floor (and T is solved again without it), so
 * that it keeps strips to be measured by.  With no fixed time (fixed_ms
 * NULL or every one 0) or nothing to split (total 0) eff is speed, bit
 * for bit.  Speed 0 stays 0.
 * SW_EINVAL as sw_partition_speeds, or for a negative or non-finite fixed
 * time or total.  eff may be speed. */
#define SW_PARTITION_FIXED_FLOOR 0.1
int sw_partition_fixed_speeds(double *eff, const double *speed, const double *fixed_ms, int p,
                              double total);
/* Checks p speeds (NULL: every one 1): each finite and >= 0, at least one
 * > 0; their sum in *ssum and the last positive one's index in *last.
 * SW_EINVAL otherwise.  What every weighted split checks first. */
int sw_partition_speeds(const double *speed, int p, double *ssum, int *last);

/* 0 if strips out[0..p) are in order, contiguous and cover [0, height)
 * exactly once (empty strips allowed); SW_EINVAL otherwise. */
int sw_partition_strips_check(const sw_strip *s, int p, int height);
/* The same for n strips in any order (e.g. as they arrive). */
int sw_partition_strips_cover_once(const sw_strip *s, size_t n, int height);

/* m4's geometry, per scanline (f->height entries). */
typedef enum {
  SW_FOOTPRINT_UNKNOWN = 0,
  /* The paper's area: samples the compositor would take if every cell of the
   * box were stored (uniform density): slices over the scanline x row width. */
  SW_FOOTPRINT_DENSITY,
  /* The width of the footprint on the intermediate image: extent in pixels
   * of the union of the sample planes' rectangles over the scanline. */
  SW_FOOTPRINT_EXTENT,
  SW_FOOTPRINT_LAST
} sw_footprint_kind;

/* area[v] for the layers and depth of e (its rows are not read).  m4 is
 * sw_partition_weighted(out, p, area, f->height, NULL) on the DENSITY area. */
void sw_partition_footprint(const sw_encoding *e, const sw_factor *f,
                            const sw_slice_place *place, int substeps, sw_footprint_kind kind,
                            double *area);

/* ---- Worker speed ----
 *
 * A speed is samples (sw_partition_costs units) per millisecond of render
 * time; <= 0 means not measured yet.  When a worker joins, the coordinator
 * has it render a calibration frame and passes its speed 0, so the first
 * measurement is taken as is; every later frame's strip moves the estimate by
 * alpha (SW_SPEED_ALPHA unless 0 < alpha <= 1) toward samples / ms.  A strip
 * with no samples or no measurable time carries no information and changes
 * nothing.  Only ratios matter to sw_partition_weighted.
 */
#define SW_SPEED_ALPHA 0.3
void sw_partition_speed_update(double *speed, double samples, double ms, double alpha);

/* ---- Merging strips ---- */

/* Copies strip rows [v0, v1) (contiguous, width * channels floats each) into
 * rows v0 .. v1-1 of inter.  Merge only: the strips do not overlap. */
void sw_partition_merge_strip(float *inter, int width, int channels, int v0, int v1,
                              const float *strip);

/* ---- m1 and m2: partial images and "over" ----
 *
 * A partial image is premultiplied colour C (channels per pixel) and opacity
 * A (one per pixel).  front over back: C = Cf + (1 - Af) Cb, A = Af + (1 - Af) Ab.
 * "over" is associative but not commutative: the front is the partial nearer
 * the eye.  Partials are exact only without early termination (stop_alpha 1).
 */

/* dst = front over back for npix pixels; dst may be front or back. */
void sw_partition_over(float *dst_c, float *dst_a, const float *fc, const float *fa,
                       const float *bc, const float *ba, size_t npix, int channels);
/* The same on rows [v0, v1) of full width-wide images. */
void sw_partition_over_rows(float *dst_c, float *dst_a, const float *fc, const float *fa,
                            const float *bc, const float *ba, int width, int channels, int v0,
                            int v1);

/* m1: p contiguous layer ranges (out[w].v0/v1 are layer indices), out[0]
 * nearest the eye (k_step as in sw_factor), balancing layer_cost (e->layers
 * entries by layer index, NULL for equal layers) against speed (NULL for
 * equal).  Errors as sw_partition_weighted.  Worker w renders its partial
 * with sw_composite_job.layer_lo/hi = out[w] (an empty range renders
 * nothing: skip it, since layer_hi 0 means every layer). */
int sw_partition_slices(sw_strip *out, int p, int nlayers, int k_step, const double *layer_cost,
                        const double *speed);

/* m2: worker w holds cell rows [j0, j1) of every layer.  The scanlines whose
 * rays sample any of those rows (its partial image; neighbours overlap by
 * the shear), or an empty strip. */
void sw_partition_volume_strip(sw_strip *out, const sw_encoding *e, const sw_factor *f,
                               const sw_slice_place *place, int substeps, int j0, int j1);
/* Compositing order of p workers holding ascending j ranges: order[0] is the
 * front.  A ray meets the rows in order of increasing j when
 * sh[1] * k_step > 0, of decreasing j when it is negative. */
void sw_partition_volume_order(int *order, int p, const sw_factor *f);

#endif
