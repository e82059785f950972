/* sw_cost.h: what a strip costs to render, in samples, from the terms its
 * render time is linear in (issue 11).
 *
 * A sample costs 1.5-2.7x more in a sparse strip than in a dense one: the
 * compositor also walks each non-empty row a scanline meets (its set-up),
 * each run of it, and each scanline (its pixels cleared and copied, its
 * loop over the planes).  So a strip's cost is
 *   samples + rows * q[ROWS] + runs * q[RUNS] + scanlines * q[LINES]
 * (sw_partition_cost_terms names the terms), the coefficients in
 * sample-equivalents, fitted by least squares on the thread CPU time of a
 * frame's blocks of scanlines (sw_cost_fit); sw_cengine measures them on
 * its own renderer (cengine_cost.c).  They are held in whole sixteenths of
 * a sample, so that every cost is an exact sum however it is taken: the
 * planner's prefix sums (sw_planes.h) and the per-scanline costs
 * sw_partition_weighted is checked against give the same strips, bit for
 * bit.  Nothing here allocates.
 */
#ifndef SW_COST_H
#define SW_COST_H

#include <stddef.h>
#include <stdint.h>

#include "sw_error.h"
#include "sw_partition.h"

#define SW_COST_ONE 16                 /* a coefficient's unit: 1/16 of a sample */
#define SW_COST_Q_MAX (1 << 20)        /* a coefficient's largest value (65536 samples) */

/* q[t]: term t's cost in 1/SW_COST_ONE samples; q[SW_COST_SAMPLES] is
 * SW_COST_ONE. */
typedef struct sw_cost_model {
  int64_t q[SW_COST_TERMS];
} sw_cost_model;

/* Samples only (every other coefficient 0): the cost before a fit. */
void sw_cost_model_samples(sw_cost_model *m);
/* Whether m counts samples only. */
int sw_cost_model_is_samples(const sw_cost_model *m);
/* The cost, in samples, of terms x[SW_COST_TERMS]. */
double sw_cost_model_eval(const sw_cost_model *m, const double *x);
/* The cost of per-scanline terms (sw_partition_cost_terms, height
 * scanlines) into cost[height]: exact multiples of 1/SW_COST_ONE. */
void sw_cost_model_apply(const sw_cost_model *m, const double *terms, int height, double *cost);

/* Fits ms[b] ~ sum_t c[t] * x[b * SW_COST_TERMS + t] over n blocks by least
 * squares, every c[t] >= 0 and c[SAMPLES] > 0 (the best of the subsets of
 * terms whose fit has no negative coefficient); m gets c[t] / c[SAMPLES],
 * rounded to 1/SW_COST_ONE, and *ms_per_sample c[SAMPLES] (NULL: not
 * wanted).  SW_EINVAL when no fit has a positive cost per sample (too few
 * blocks, no samples, times that are not finite). */
int sw_cost_fit(sw_cost_model *m, const double *x, const double *ms, size_t n,
                double *ms_per_sample, sw_diag *diag);

#endif
