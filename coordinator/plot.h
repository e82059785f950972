/* plot.h: the sweep's plot, ms per frame (log scale) against PSNR.
 *
 * A .png is drawn by gnuplot ($SW_GNUPLOT, default "gnuplot", with the
 * pngcairo terminal) from a generated script; when gnuplot is missing or
 * fails, the same plot is written as an SVG of our own, the .png replaced by
 * .svg.  A .svg path always gets that SVG.
 */
#ifndef SW_PLOT_H
#define SW_PLOT_H

#include <stddef.h>

#include "sw_error.h"

#define SW_PLOT_MAX_POINTS 32

typedef struct sw_plot_point {
  double ms, psnr;
  const char *label;
} sw_plot_point;

typedef struct sw_plot {
  const char *title;
  const sw_plot_point *pts;     /* shear-warp settings, at most SW_PLOT_MAX_POINTS */
  int npts;
  char lab[SW_PLOT_MAX_POINTS][64];   /* their labels on the plot (sw_plot_labels) */
  int have_vp;
  sw_plot_point vp;
  int have_ref;
  sw_plot_point ref;            /* psnr is where the plot puts "exact" */
} sw_plot;

/* Fills p->lab from the points' labels.  Labels that would overprint: a
 * point close to an earlier labelled one (in plot coordinates) loses its
 * label, and the earlier one says "(+n)". */
void sw_plot_labels(sw_plot *p);

/* Writes the plot to path (.png or .svg), and the name of the file written
 * (path, or the SVG that stands in for it) to written.  cmd names the
 * command in the notes on stderr ("coordinator CMD: gnuplot not found"), or
 * is NULL for none. */
int sw_plot_write(const sw_plot *p, const char *path, const char *cmd, char *written,
                  size_t len, sw_diag *d);

#endif
