/* m4_paper.h: the paper's m4 formulas and the exact equal-area sizes they
 * are compared with (m4_paper.c), a helper of test_partition.c.  They are a
 * study of the paper, not part of the renderer: the cluster's m4 partition
 * is sw_partition_footprint and sw_partition_weighted (sw_partition.h).
 *
 * m4 and the paper's formulas (Yang, Lin & Chung, section 4.1, (1)-(7)).
 * Their figure 5 is the side view of the sheared volume: n slices of width n,
 * slice k shifted by k tan(theta), a parallelogram of base n and total shift
 * s = n t (t = tan theta).  Along the image axis x its cross-section h(x)
 * (the number of slices over x) ramps up over [0, min(n, s)], is flat, and
 * ramps down; under uniform density the work of a strip is its area.  The
 * equal-area partition is computed here exactly (sw_m4_exact_sizes, by
 * inverting the closed-form cumulative area) and, on a real view, from the
 * factorization itself (sw_partition_footprint, SW_FOOTPRINT_DENSITY: the
 * samples the compositor would take if every cell of the box were stored).
 * The printed formulas (sw_m4_paper_sizes evaluates them as printed) do not
 * describe that partition:
 *  - The case split.  The end strip is exactly the corner triangle when the
 *    triangle's area n^2 t / 2 is one strip's n^2 / p, i.e. at t = 2/p; more
 *    strips fit into each ramp at t = 4/p, 6/p, ...  The printed threshold
 *    cbrt(2/p) has no such meaning (at p = 8 it is 0.63, where the exact
 *    partition already has two strips inside each ramp).
 *  - (6)-(7), printed for "case 3, tan theta > cbrt(2/p)", are the small-shear
 *    case t <= 2/p: there (6) n (t/2 + 1/p) is exact, and the middle
 *    rectangles are n/p, whereas (7) prints n (1 + 2/p - 3t) / (p - 2).  The
 *    printed sizes sum to n (1 + 4/p - 2t), not to the footprint n (1 + t),
 *    agreeing with the exact partition only at t = 4/(3p) (outside the range
 *    the paper gives them), and (7) is negative for t > (1 + 2/p) / 3.
 *  - (4) n t is the corner triangle exactly at t = 2/p, not at cbrt(2/p).
 *    (5), for the p - 2 middle rectangles of case 2, repeats (3) and divides
 *    by p - 4: undefined at p = 4, of the wrong sign for p < 4, and negative
 *    for every t < 2 + 8/p; the exact size is n/p.
 *  - (3), case 1's p - 4 middle rectangles, has the same problems: division
 *    by p - 4 (undefined at p = 4) and negative for t < 2 + 8/p, which under
 *    shear-warp (|t| <= 1 for a cube) is every view; exact: n/p.
 *  - (1) uses p' = n / tan theta, a length over a slope where a count (of
 *    strips inside the ramp) belongs: it makes (1) grow like n^(3/2), larger
 *    than the whole footprint for n >= 16 or so.  The exact end strip of
 *    case 1 (2/p <= t <= 4/p) is n sqrt(2t/p); (2) prints
 *    n (2/p - t/2 + 1 - sqrt(2/(p t))) where the exact trapezoid is
 *    n (2/p + t/2 - sqrt(2t/p)): t and 1/t exchanged under the root.
 *  - Case 1 and case 2 do not meet: at t -> cbrt(2/p) case 1's end sizes do
 *    not tend to (4), so the sizes jump at the threshold.
 *  - No case covers t > 4/p (two or more strips inside each ramp), the usual
 *    case for the paper's p = 16 or 32, nor t > 1 (ramps longer than the
 *    plateau: anisotropic or non-cubic volumes).
 * The test test_m4_formulas prints the comparison table.
 */
#ifndef M4_PAPER_H
#define M4_PAPER_H

#include "sw_factor.h"

/* The paper's parameters for a view: n the slice width along v in pixels,
 * t = tan theta the total shift along v over the slices, in units of n. */
void sw_m4_params(const sw_factor *f, double *n, double *t);
/* Exact equal-area strip sizes (p of them, along the image axis, summing to
 * n (1 + |t|)) for the paper's parallelogram. */
void sw_m4_exact_sizes(double *size, int p, double n, double t);
/* The paper's case for (p, t): 1, 2 (t within 1e-9 of cbrt(2/p)) or 3. */
int sw_m4_paper_case(int p, double t);
/* Sizes from formulas (1)-(7) as printed, in strip order: case 1
 * [(1), (2), (3) x (p-4), (2), (1)], case 2 [(4), (5) x (p-2), (4)], case 3
 * [(6), (7) x (p-2), (6)]; p = 1 is the whole footprint.  Returns SW_ERANGE
 * where they are undefined (a division by zero, or fewer strips than the
 * case's parts), SW_EINVAL for p < 1. */
int sw_m4_paper_sizes(double *size, int p, double n, double t);

#endif
