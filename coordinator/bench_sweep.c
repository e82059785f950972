/* bench_sweep.c: `bench --sweep`, the orbit once per renderer setting.
 *
 * The knobs vary one at a time from the setting on the command line, then a
 * few combined presets follow (README, "The sweep"); each setting gets a
 * fresh renderer (sw_bench_time_orbit).  One table row or JSON line per
 * setting, the CSV (bench_report.c), and the plot of ms against PSNR with
 * VolPack and the reference on it (plot.h).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench_int.h"
#include "plot.h"

/* Where the exact reference sits on the plot's PSNR axis, at least. */
#define SW__REF_PLOT_DB 60.0

static int
sw__add_setting(sw_bench_knobs *set, int *n, const sw_bench_knobs *base, const char *name,
                double ss, int sub, double stop, long bins)
{
  if (*n == SW_PLOT_MAX_POINTS)
    return 0;
  sw_bench_knobs k = *base;
  snprintf(k.name, sizeof k.name, "%s", name);
  if (ss > 0) k.supersample = ss;
  if (sub > 0) k.substeps = sub;
  if (stop > 0) k.stop_alpha = stop;
  if (bins > 0) k.tf_bins = bins;
  /* A knob at the base's own value is the base point: measured once. */
  for (int i = 0; i < *n; i++)
    if (set[i].supersample == k.supersample && set[i].substeps == k.substeps &&
        set[i].stop_alpha == k.stop_alpha && set[i].tf_bins == k.tf_bins)
      return 0;
  set[(*n)++] = k;
  return 1;
}

/* The base setting, each knob on its own, then a few combined presets. */
static int
sw__sweep_settings(const sw_bench_knobs *base, sw_bench_knobs *set)
{
  static const double ss[] = { 1, 1.5, 2, 3 };
  static const int sub[] = { 1, 2, 3 };
  static const double stop[] = { 0.95, 0.99, 0.995, 0.999, 1.0 };
  static const long bins[] = { 1024, 4096, 16384 };
  char name[48];
  int n = 0;
  sw__add_setting(set, &n, base, "default", 0, 0, 0, 0);
  for (size_t i = 0; i < sizeof ss / sizeof ss[0]; i++) {
    snprintf(name, sizeof name, "supersample %g", ss[i]);
    sw__add_setting(set, &n, base, name, ss[i], 0, 0, 0);
  }
  for (size_t i = 0; i < sizeof sub / sizeof sub[0]; i++) {
    snprintf(name, sizeof name, "substeps %d", sub[i]);
    sw__add_setting(set, &n, base, name, 0, sub[i], 0, 0);
  }
  for (size_t i = 0; i < sizeof stop / sizeof stop[0]; i++) {
    snprintf(name, sizeof name, "stop %g", stop[i]);
    sw__add_setting(set, &n, base, name, 0, 0, stop[i], 0);
  }
  for (size_t i = 0; i < sizeof bins / sizeof bins[0]; i++) {
    snprintf(name, sizeof name, "bins %ld", bins[i]);
    sw__add_setting(set, &n, base, name, 0, 0, 0, bins[i]);
  }
  sw__add_setting(set, &n, base, "ss 2 + stop 0.999", 2, 0, 0.999, 0);
  sw__add_setting(set, &n, base, "ss 1.5 + sub 2", 1.5, 2, 0, 0);
  sw__add_setting(set, &n, base, "ss 2 + sub 2", 2, 2, 0, 0);
  sw__add_setting(set, &n, base, "ss 3 + sub 3 + stop 0.999", 3, 3, 0.999, 0);
  return n;
}

int
sw_bench_sweep_run(sw_bench_ctx *c, const sw_refcache *rc, double ref_ms_median, sw_diag *d)
{
  const sw_bench_args *a = c->a;
  sw_bench_knobs set[SW_PLOT_MAX_POINTS];
  int nset = sw__sweep_settings(&a->knobs, set);
  sw_bench_run *runs = calloc((size_t)nset, sizeof *runs);
  sw_plot_point *pts = calloc((size_t)nset, sizeof *pts);
  int err = 0, npts = 0, threads = 0;
  if (runs == NULL || pts == NULL) {
    err = sw_diag_set(d, SW_ENOMEM, "out of memory");
    goto done;
  }
  if (!a->s.json)
    printf("sweep: %s, tf %s, %dx%d, %d views; reference: %d cached, %d computed (%.1f s)\n\n"
           "%-28s %5s %4s %7s %6s %9s %9s %9s %9s\n",
           a->s.vol.spec, a->s.tf, a->s.view.width, a->s.view.height, c->n, rc->cached, rc->computed,
           rc->compute_ms * 1e-3, "setting", "ss", "sub", "stop", "bins", "ms med", "PSNR med",
           "PSNR min", "max err");
  for (int s = 0; s < nset; s++) {
    char label[96];
    snprintf(label, sizeof label, "%.47s (%d/%d), frame", set[s].name, s + 1, nset);
    int vp = c->have_vp && s == 0;
    err = sw_bench_time_orbit(c, &set[s], vp, label, &runs[s], d);
    sw_bench_progress_end(c);
    if (err == SW_EUNSUPPORTED) {
      runs[s].status = err;
      err = 0;
      if (!a->s.json)
        printf("%-28s skipped: %s\n", set[s].name, d->msg);
      else
        printf("{\"type\":\"sweep\",\"setting\":\"%s\",\"status\":\"unsupported\"}\n", set[s].name);
      continue;
    }
    if (err)
      goto done;
    const sw_bench_run *r = &runs[s];
    threads = r->threads;
    if (a->s.json) {
      printf("{\"type\":\"sweep\",\"setting\":\"%s\",\"status\":\"ok\",\"supersample\":%.6g,"
             "\"substeps\":%d,\"stop_alpha\":%.6g,\"tf_bins\":%ld,\"ms_median\":%.3f,"
             "\"preprocess_ms\":%.3f",
             r->knobs.name, r->knobs.supersample, r->knobs.substeps, r->knobs.stop_alpha,
             r->knobs.tf_bins, r->ms.median, r->preprocess_ms);
      sw_bench_report_json_num(stdout, "psnr_median", r->psnr.median, "%.4f");
      sw_bench_report_json_num(stdout, "psnr_min", r->psnr.min, "%.4f");
      sw_bench_report_json_num(stdout, "maxdiff_median", r->maxdiff.median, "%.6g");
      printf("}\n");
    } else {
      char db[32], db2[32];
      sw_bench_report_db(db, sizeof db, r->psnr.median);
      sw_bench_report_db(db2, sizeof db2, r->psnr.min);
      printf("%-28s %5g %4d %7g %6ld %9.2f %9s %9s %9.3f\n", r->knobs.name, r->knobs.supersample,
             r->knobs.substeps, r->knobs.stop_alpha, r->knobs.tf_bins, r->ms.median, db, db2,
             r->maxdiff.median);
    }
    fflush(stdout);
    pts[npts++] = (sw_plot_point){ r->ms.median, r->psnr.median, runs[s].knobs.name };
  }

  if ((err = sw_bench_report_sweep_csv(c, runs, nset, threads, ref_ms_median, a->csv, d)) != 0)
    goto done;

  char title[512];
  const char *base = strrchr(a->s.vol.spec, '/');
  snprintf(title, sizeof title, "%s, tf %s%s, %dx%d, %d views, %d thread%s: speed against error",
           base ? base + 1 : a->s.vol.spec, a->s.tf, a->s.shade ? " shaded" : "", a->s.view.width,
           a->s.view.height, c->n, threads, threads == 1 ? "" : "s");
  sw_plot plot = { .title = title, .pts = pts, .npts = npts };
  if (c->have_vp && runs[0].status == 0) {
    plot.have_vp = 1;
    plot.vp = (sw_plot_point){ runs[0].vp_ms.median, runs[0].vp_psnr.median, "VolPack (1 thread)" };
  }
  if (isfinite(ref_ms_median)) {
    double top = SW__REF_PLOT_DB;
    for (int i = 0; i < npts; i++)
      if (isfinite(pts[i].psnr) && pts[i].psnr + 3 > top)
        top = ceil(pts[i].psnr + 3);
    plot.have_ref = 1;
    plot.ref = (sw_plot_point){ ref_ms_median, top, "reference (exact)" };
  }
  sw_plot_labels(&plot);
  char written[4096];
  if ((err = sw_plot_write(&plot, a->plot, a->s.quiet ? NULL : a->s.cmd, written,
                           sizeof written, d)) != 0)
    goto done;
  if (a->s.json) {
    printf("{\"type\":\"summary\",\"settings\":%d,\"skipped\":%d,\"csv\":", nset, nset - npts);
    sw_bench_report_json_str(stdout, a->csv);
    printf(",\"plot\":");
    sw_bench_report_json_str(stdout, written);
    printf(",\"ref_cached\":%d,\"ref_computed\":%d", rc->cached, rc->computed);
    sw_bench_report_json_num(stdout, "ref_ms_median", ref_ms_median, "%.3f");
    if (plot.have_vp) {
      sw_bench_report_json_num(stdout, "vp_ms_median", plot.vp.ms, "%.3f");
      sw_bench_report_json_num(stdout, "vp_psnr_median", plot.vp.psnr, "%.4f");
    }
    printf("}\n");
  } else {
    if (plot.have_vp)
      printf("%-28s %5s %4s %7s %6s %9.2f %9.2f %9.2f %9.3f\n", "VolPack", "", "", "", "",
             plot.vp.ms, plot.vp.psnr, runs[0].vp_psnr.min, runs[0].vp_maxdiff.median);
    if (plot.have_ref)
      printf("%-28s %5s %4s %7s %6s %9.2f %9s\n", "reference", "", "", "", "", plot.ref.ms,
             "exact");
    printf("\nwrote %s (%d settings, %d skipped) and %s\n", a->csv, npts, nset - npts, written);
  }
done:
  if (runs != NULL)
    for (int s = 0; s < nset; s++)
      free(runs[s].frames);
  free(runs);
  free(pts);
  return err;
}

