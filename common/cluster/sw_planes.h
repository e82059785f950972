/* sw_planes.h: a frame's sample planes as row intervals, so that planing a
 * frame costs what changes, not the volume.
 *
 * Every sample plane (a layer, or a sub-sample of a slab, in ray order, as
 * composite.c walks them) maps scanline v to row floor(v * inv1 + o1) of
 * its layer, a monotone map with steps of at most one row (scale >= 1).  So
 * the scanlines that sample a plane are one range [va, vb), and the rows a
 * strip [v0, v1) reads on it are one interval, found from the range's ends:
 * O(layers) a strip, not O(layers * scanlines) (sw_planes_strip_rows).
 *
 * Costs: where the intermediate image has a whole number of pixels per
 * voxel (1 for bonsai, 1 or 2 for cthead's 1:1:2) and each layer's runs lie
 * inside the scanline, a plane maps scanline v = s1 * q + rho to row
 * q + c[rho], and each row's pixels are the same at every scanline
 * (sw_partition.h's clipping: s0 per cell, less a constant where the runs
 * reach the last cell), so the cost of scanlines [v0, v1) is a difference
 * of per-layer prefix sums over rows, built once per encoding
 * (sw_planes_axis), shifted by each plane's c: O(planes) a query, exact
 * integers, the very sums of sw_partition_costs.  Elsewhere (a fractional
 * supersample, or m4's footprint) the frame keeps the per-scanline costs
 * and their prefix.
 * sw_planes_weighted is sw_partition_weighted on those costs, by binary
 * search on the prefix: the same strips, bit for bit (test_partition).
 *
 * The caller (cengine.c) owns both structures; the axis table borrows its
 * encoding, which must outlive it.
 */
#ifndef SW_PLANES_H
#define SW_PLANES_H

#include <stddef.h>
#include <stdint.h>

#include "sw_classify.h"
#include "sw_cost.h"
#include "sw_error.h"
#include "sw_factor.h"
#include "sw_partition.h"

/* Rows [lo, hi) of one layer; empty when lo >= hi. */
typedef struct sw_rowspan {
  int32_t lo, hi;
} sw_rowspan;

/* Per encoding, built once: per layer, prefix sums over its rows j (n[1] + 1
 * entries a layer) of the pixels of the row's runs in a unit plane
 * (ncols - nruns), of the rows whose runs reach the last cell, of the
 * non-empty rows and of their runs (sw_cost.h's terms), and of the bytes
 * of non-empty rows (sw_encoding_row_bytes); and per layer the cells its
 * runs span, for the check that a plane holds them all. */
typedef struct sw_planes_axis {
  const sw_encoding *enc;
  int64_t *pix, *last, *rows, *runs;
  uint64_t *bytes;
  long *cmin, *cmax;   /* per layer: first cell of any run, last cell (may pass n[0]-1) */
} sw_planes_axis;

int sw_planes_axis_build(sw_planes_axis *ax, const sw_encoding *e, sw_diag *diag);
void sw_planes_axis_free(sw_planes_axis *ax);   /* accepts a zeroed table */
/* Bytes of the non-empty rows [lo, hi) of layer k. */
uint64_t sw_planes_bytes(const sw_planes_axis *ax, size_t k, long lo, long hi);

/* The largest whole pixel scale planned by prefix sums (cthead's 1:1:2 is
 * 2); finer scales go the per-scanline way. */
#define SW_PLANES_MAX_SCALE 4

/* One sample plane of a frame. */
typedef struct sw_planes_one {
  int32_t k;        /* its layer */
  int32_t va, vb;   /* the scanlines that sample it */
  double inv1, o1;  /* scanline v reads row sw_partition_row_at(v, inv1, o1, nj) */
  /* Frames by prefix sums: s1 scanlines a row and s0 pixels a cell (whole
   * numbers); scanline v = s1 * q + rho reads row q + c[rho] on [va, vb);
   * a row's pixels are s0 * (ncols - nruns), less dlast when its runs
   * reach the last cell. */
  int s0, s1;
  long c[SW_PLANES_MAX_SCALE];
  long dlast;
} sw_planes_one;

/* A frame's planes and its costs (reused frame after frame). */
/* Where a frame's counted samples are really composited: early ray
 * termination and the opaque pixels skipped leave 10-20% of cthead
 * `ct-bone`'s (the counts are of every run's pixels), and how many varies
 * across the image, so that the fitted cost (whose samples term prices
 * the frame's mean share) misses a strip's time by up to 20%.  Measured on
 * an earlier frame of the axis: for each of its strips [v0, v1), the share
 * of its counted samples its worker reported composited, over the frame's
 * whole share, in 1/SW_PLANES_TAU_ONE (1 is the mean); `rest` elsewhere.
 * n == 0 and rest == 0: none, the samples as counted. */
#define SW_PLANES_TAU_ONE 1024
#define SW_PLANES_TAU_MAX (16 * SW_PLANES_TAU_ONE)
#define SW_PLANES_TAU_SEGS 32
typedef struct sw_planes_tau {
  int n;
  int32_t v0[SW_PLANES_TAU_SEGS], v1[SW_PLANES_TAU_SEGS];
  int32_t tau[SW_PLANES_TAU_SEGS];   /* 1..SW_PLANES_TAU_MAX */
  int32_t rest;                      /* 0 (SW_PLANES_TAU_ONE) or 1..SW_PLANES_TAU_MAX */
} sw_planes_tau;

typedef struct sw_planes_frame {
  const sw_planes_axis *ax;
  int height;
  sw_planes_one *pl;
  size_t npl, pl_cap;
  sw_cost_model model;   /* what a sample, a row, a run and a scanline cost */
  sw_planes_tau tau;     /* the samples' factor (prefix-sum frames only) */
  int unit;           /* costs from the axis's prefix sums */
  double *cost;       /* otherwise: per scanline (height), and */
  double *prefix;     /* its prefix (height + 1) */
  size_t cost_cap, prefix_cap;
  /* and, when those are the model's (not given), the samples counted per
   * scanline and their prefix (height + 1), for the factor */
  double *samp, *sprefix;
  size_t samp_cap, sprefix_cap;
  int has_samp;
} sw_planes_frame;

/* Sets the frame up for factorization f (place: its slices) on ax's
 * encoding.  cost NULL: model's cost (sw_cost.h; model NULL: samples
 * only) of sw_partition_cost_terms, by prefix sums where the frame allows
 * (above), else computed per scanline; otherwise cost[v] (height entries,
 * copied: m4's footprint). */
int sw_planes_frame_set(sw_planes_frame *fr, const sw_planes_axis *ax, const sw_factor *f,
                        const sw_slice_place *place, int substeps, const double *cost,
                        const sw_cost_model *model, sw_diag *diag);
void sw_planes_frame_free(sw_planes_frame *fr);   /* accepts a zeroed frame */
/* Cost of scanlines [v0, v1) (clamped to the image). */
double sw_planes_cost(const sw_planes_frame *fr, int v0, int v1);
/* The samples counted on scanlines [v0, v1) (the cost model's samples
 * term, before any factor), or -1 where the frame's costs were given
 * (m4's footprint). */
double sw_planes_samples(const sw_planes_frame *fr, int v0, int v1);
/* The factor of the frame's samples from now on (sw_planes_frame_set
 * clears it; call it once after): its segments sorted, within the image,
 * not overlapping, each factor in 1..SW_PLANES_TAU_MAX, else SW_EINVAL and
 * the frame keeps none; so too a frame whose costs were given. */
int sw_planes_frame_tau(sw_planes_frame *fr, const sw_planes_tau *tau);
/* The samples of scanlines [v0, v1) as the frame's costs weigh them (its
 * factor applied; sw_planes_samples without one), -1 as there. */
double sw_planes_samples_weighed(const sw_planes_frame *fr, int v0, int v1);
/* span[k] (one per layer) = the rows of layer k that scanlines [v0, v1)
 * read, empty rows included; their non-empty rows are exactly those of
 * sw_partition_rows_for_strip. */
void sw_planes_strip_rows(const sw_planes_frame *fr, int v0, int v1, sw_rowspan *span);
/* sw_partition_weighted over scanlines [v0, v1) with this frame's costs;
 * out's ranges are relative to v0, as sw_partition_weighted's. */
int sw_planes_weighted(sw_strip *out, int p, const sw_planes_frame *fr, int v0, int v1,
                       const double *speed);

#endif
