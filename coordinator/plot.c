/* plot.c: the sweep's plot (plot.h): the gnuplot driver and the SVG writer,
 * which share the axes' ranges and the labels. */
#include "plot.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "sw_file.h"

static void
sw__xml_text(FILE *f, const char *s)
{
  for (; *s; s++) {
    if (*s == '&') fputs("&amp;", f);
    else if (*s == '<') fputs("&lt;", f);
    else if (*s == '>') fputs("&gt;", f);
    else fputc(*s, f);
  }
}

/* A "nice" tick step (1, 2 or 5 times a power of ten) for about `want` ticks. */
static double
sw__nice_step(double range, int want)
{
  double raw = range / want, p = pow(10.0, floor(log10(raw)));
  double m = raw / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}

/* Point i of the plot's npts + 2 (the settings, VolPack, the reference), or
 * NULL when it is absent or cannot be drawn (no time, no finite PSNR). */
static const sw_plot_point *
sw__plot_nth(const sw_plot *p, int i)
{
  const sw_plot_point *q = i < p->npts ? &p->pts[i] : i == p->npts ? (p->have_vp ? &p->vp : NULL)
                                                               : (p->have_ref ? &p->ref : NULL);
  if (q == NULL || !isfinite(q->ms) || !isfinite(q->psnr) || !(q->ms > 0))
    return NULL;
  return q;
}

static void
sw__plot_range(const sw_plot *p, double *xlo, double *xhi, double *ylo, double *yhi)
{
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (int i = 0; i < p->npts + 2; i++) {
    const sw_plot_point *q = sw__plot_nth(p, i);
    if (q == NULL)
      continue;
    x0 = fmin(x0, q->ms);
    x1 = fmax(x1, q->ms);
    y0 = fmin(y0, q->psnr);
    y1 = fmax(y1, q->psnr);
  }
  if (!isfinite(x0)) {
    x0 = 1;
    x1 = 10;
    y0 = 20;
    y1 = 60;
  }
  *xlo = x0 / 1.6;
  *xhi = x1 * 1.6;
  *ylo = floor(y0 - 2);
  *yhi = ceil(y1 + 2);
}

/* (plot.h.)  The table and the CSV name every point. */
void
sw_plot_labels(sw_plot *p)
{
  double xlo, xhi, ylo, yhi;
  sw__plot_range(p, &xlo, &xhi, &ylo, &yhi);
  double fx[SW_PLOT_MAX_POINTS], fy[SW_PLOT_MAX_POINTS];
  int near[SW_PLOT_MAX_POINTS], owner[SW_PLOT_MAX_POINTS];
  for (int i = 0; i < p->npts; i++) {
    fx[i] = (log10(p->pts[i].ms) - log10(xlo)) / (log10(xhi) - log10(xlo));
    fy[i] = (p->pts[i].psnr - ylo) / (yhi - ylo);
    near[i] = 0;
    owner[i] = -1;
    for (int j = 0; j < i; j++)
      if (owner[j] < 0 && fabs(fx[i] - fx[j]) < 0.10 && fabs(fy[i] - fy[j]) < 0.03) {
        owner[i] = j;
        near[j]++;
        break;
      }
  }
  for (int i = 0; i < p->npts; i++) {
    if (owner[i] >= 0)
      p->lab[i][0] = '\0';
    else if (near[i])
      snprintf(p->lab[i], sizeof p->lab[i], "%.40s (+%d)", p->pts[i].label, near[i]);
    else
      snprintf(p->lab[i], sizeof p->lab[i], "%.40s", p->pts[i].label);
  }
}

/* The plot as an SVG of our own: log-scale ms axis, PSNR axis, labelled points. */
static int
sw__plot_svg(const sw_plot *p, const char *path, sw_diag *d)
{
  FILE *f = fopen(path, "w");
  if (f == NULL)
    return sw_diag_set(d, SW_EIO, "cannot write %s", path);
  const double W = 800, H = 520, L = 80, R = 760, T = 50, B = 460;
  double xlo, xhi, ylo, yhi;
  sw__plot_range(p, &xlo, &xhi, &ylo, &yhi);
  double lx0 = log10(xlo), lx1 = log10(xhi);
#define SW__PX(ms) (L + (log10(ms) - lx0) / (lx1 - lx0) * (R - L))
#define SW__PY(db) (B - ((db) - ylo) / (yhi - ylo) * (B - T))
  fprintf(f, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
             "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" "
             "viewBox=\"0 0 %.0f %.0f\" font-family=\"sans-serif\" font-size=\"12\">\n"
             "<rect width=\"100%%\" height=\"100%%\" fill=\"white\"/>\n",
          W, H, W, H);
  fprintf(f, "<text x=\"%.0f\" y=\"28\" text-anchor=\"middle\" font-size=\"14\">", W / 2);
  sw__xml_text(f, p->title);
  fprintf(f, "</text>\n");
  /* Ticks: decades and their 2 and 5 multiples along x, nice steps along y. */
  for (int e = (int)floor(lx0); e <= (int)ceil(lx1); e++)
    for (int m = 1; m <= 5; m += m == 1 ? 1 : 3) {
      double v = m * pow(10.0, e);
      if (v < xlo || v > xhi)
        continue;
      double x = SW__PX(v);
      fprintf(f, "<line x1=\"%.1f\" y1=\"%.0f\" x2=\"%.1f\" y2=\"%.0f\" stroke=\"#ddd\"/>\n"
                 "<text x=\"%.1f\" y=\"%.0f\" text-anchor=\"middle\">%g</text>\n",
              x, T, x, B, x, B + 18, v);
    }
  double ys = sw__nice_step(yhi - ylo, 8);
  for (double v = ceil(ylo / ys) * ys; v <= yhi + 1e-9; v += ys) {
    double y = SW__PY(v);
    fprintf(f, "<line x1=\"%.0f\" y1=\"%.1f\" x2=\"%.0f\" y2=\"%.1f\" stroke=\"#ddd\"/>\n"
               "<text x=\"%.0f\" y=\"%.1f\" text-anchor=\"end\">%g</text>\n",
            L, y, R, y, L - 6, y + 4, v);
  }
  fprintf(f, "<rect x=\"%.0f\" y=\"%.0f\" width=\"%.0f\" height=\"%.0f\" fill=\"none\" "
             "stroke=\"black\"/>\n", L, T, R - L, B - T);
  fprintf(f, "<text x=\"%.0f\" y=\"%.0f\" text-anchor=\"middle\">ms per frame (median over the "
             "orbit, log scale)</text>\n", (L + R) / 2, B + 40);
  fprintf(f, "<text transform=\"translate(24 %.0f) rotate(-90)\" text-anchor=\"middle\">median "
             "PSNR against the reference (dB)</text>\n", (T + B) / 2);
  for (int i = 0; i < p->npts + 2; i++) {
    const sw_plot_point *q = sw__plot_nth(p, i);
    if (q == NULL)
      continue;
    double x = SW__PX(q->ms), y = SW__PY(q->psnr);
    if (i < p->npts)
      fprintf(f, "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"4\" fill=\"#1f77b4\"/>\n", x, y);
    else if (i == p->npts)
      fprintf(f, "<rect x=\"%.1f\" y=\"%.1f\" width=\"9\" height=\"9\" fill=\"#d62728\"/>\n",
              x - 4.5, y - 4.5);
    else
      fprintf(f, "<path d=\"M%.1f %.1f l6 6 l-6 6 l-6 -6 z\" fill=\"#2ca02c\"/>\n", x, y - 6);
    fprintf(f, "<text x=\"%.1f\" y=\"%.1f\" font-size=\"11\">", x + 7, y - 6);
    sw__xml_text(f, i < p->npts ? p->lab[i] : q->label);
    fprintf(f, "</text>\n");
  }
#undef SW__PX
#undef SW__PY
  fprintf(f, "</svg>\n");
  if (fclose(f) != 0)
    return sw_diag_set(d, SW_EIO, "cannot write %s", path);
  return 0;
}

/* gnuplot's single-quoted string: a quote is doubled. */
static void
sw__gp_str(FILE *f, const char *s)
{
  fputc('\'', f);
  for (; *s; s++) {
    if (*s == '\'')
      fputc('\'', f);
    fputc(*s, f);
  }
  fputc('\'', f);
}

static void
sw__gp_point(FILE *f, const sw_plot_point *q, const char *label)
{
  fprintf(f, "%.6g %.6g \"", q->ms, q->psnr);
  for (const char *s = label; *s; s++)
    if (*s != '"' && *s != '\\')
      fputc(*s, f);
  fprintf(f, "\"\n");
}

/* Runs gnuplot ($SW_GNUPLOT, default "gnuplot") on a generated script;
 * returns 0 when it wrote the PNG, -1 when it is missing or failed. */
static int
sw__plot_gnuplot(const sw_plot *p, const char *path, const char *cmd)
{
  char script[] = "/tmp/sw-plot-XXXXXX";
  int fd = mkstemp(script);
  if (fd < 0)
    return -1;
  FILE *f = fdopen(fd, "w");
  if (f == NULL) {
    close(fd);
    remove(script);
    return -1;
  }
  double xlo, xhi, ylo, yhi;
  sw__plot_range(p, &xlo, &xhi, &ylo, &yhi);
  fprintf(f, "set terminal pngcairo size 900,600 font 'sans,10'\nset output ");
  sw__gp_str(f, path);
  fprintf(f, "\nset title ");
  sw__gp_str(f, p->title);
  fprintf(f, "\nset logscale x\nset xrange [%.6g:%.6g]\nset yrange [%.6g:%.6g]\n"
             "set xlabel 'ms per frame (median over the orbit, log scale)'\n"
             "set ylabel 'median PSNR against the reference (dB)'\n"
             "set grid\nset key bottom right\n", xlo, xhi, ylo, yhi);
  fprintf(f, "$sw << EOD\n");
  for (int i = 0; i < p->npts; i++)
    if (isfinite(p->pts[i].psnr))
      sw__gp_point(f, &p->pts[i], p->lab[i]);
  fprintf(f, "EOD\n$vp << EOD\n");
  if (p->have_vp)
    sw__gp_point(f, &p->vp, p->vp.label);
  fprintf(f, "EOD\n$ref << EOD\n");
  if (p->have_ref)
    sw__gp_point(f, &p->ref, p->ref.label);
  fprintf(f, "EOD\n");
  fprintf(f, "plot $sw using 1:2 with points pt 7 ps 1.2 lc rgb '#1f77b4' title 'shear-warp settings', \\\n"
             "     $sw using 1:2:3 with labels left offset 0.8,0.6 font ',8' notitle");
  if (p->have_vp)
    fprintf(f, ", \\\n     $vp using 1:2 with points pt 5 ps 1.4 lc rgb '#d62728' title 'VolPack', \\\n"
               "     $vp using 1:2:3 with labels left offset 0.8,0.6 font ',8' notitle");
  if (p->have_ref)
    fprintf(f, ", \\\n     $ref using 1:2 with points pt 13 ps 1.6 lc rgb '#2ca02c' title 'reference ray caster', \\\n"
               "     $ref using 1:2:3 with labels left offset 0.8,0.6 font ',8' notitle");
  fprintf(f, "\n");
  if (fclose(f) != 0) {
    remove(script);
    return -1;
  }
  const char *gp = getenv("SW_GNUPLOT");
  if (gp == NULL || gp[0] == '\0')
    gp = "gnuplot";
  fflush(NULL);
  remove(path);   /* so that an old plot is not taken for this one */
  pid_t pid = fork();
  if (pid < 0) {
    remove(script);
    return -1;
  }
  if (pid == 0) {
    execlp(gp, gp, script, (char *)NULL);
    _exit(127);
  }
  int wst = 0;
  while (waitpid(pid, &wst, 0) < 0)
    ;
  remove(script);
  if (!WIFEXITED(wst) || WEXITSTATUS(wst) != 0) {
    if (cmd != NULL)
      fprintf(stderr, "coordinator %s: %s %s\n", cmd, gp,
              WIFEXITED(wst) && WEXITSTATUS(wst) == 127 ? "not found" : "failed");
    return -1;
  }
  /* A gnuplot without the pngcairo terminal says so and exits 0. */
  struct stat sb;
  if (stat(path, &sb) != 0 || sb.st_size == 0) {
    if (cmd != NULL)
      fprintf(stderr, "coordinator %s: %s wrote no %s (no pngcairo terminal?)\n", cmd, gp,
              path);
    return -1;
  }
  return 0;
}

int
sw_plot_write(const sw_plot *p, const char *path, const char *cmd, char *written, size_t len,
              sw_diag *d)
{
  snprintf(written, len, "%s", path);
  if (sw_file_has_ext(path, ".png")) {
    if (sw__plot_gnuplot(p, path, cmd) == 0)
      return 0;
    snprintf(written, len, "%.*s.svg", (int)(strlen(path) - 4), path);
    if (cmd != NULL)
      fprintf(stderr, "coordinator %s: writing the plot as SVG instead: %s\n", cmd, written);
  }
  return sw__plot_svg(p, written, d);
}
