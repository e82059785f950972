/* bench_report.c: bench's report of a serial orbit: the table, the JSON
 * lines and the CSV files (README, `coordinator bench`, for every field),
 * and the JSON and PSNR formatting the sweep and the cluster bench use too.
 */
#include <math.h>
#include <stdio.h>

#include "bench_int.h"

/* ---- formatting ---- */

void
sw_bench_report_json_str(FILE *f, const char *s)
{
  fputc('"', f);
  for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
    if (*p == '"' || *p == '\\')
      fprintf(f, "\\%c", *p);
    else if (*p < 0x20)
      fprintf(f, "\\u%04x", *p);
    else
      fputc(*p, f);
  }
  fputc('"', f);
}

void
sw_bench_report_json_num(FILE *f, const char *key, double v, const char *fmt)
{
  fprintf(f, ",\"%s\":", key);
  if (isfinite(v))
    fprintf(f, fmt, v);
  else
    fputs("null", f);
}

/* ---- the report of one orbit ---- */

/* The built encodings' bytes a stored column (every byte they hold:
 * rows, runs, offsets and the voxel rows), 0 when none holds a column. */
static double
sw__bytes_per_col(const sw_bench_run *run)
{
  double b = 0.0, n = 0.0;
  for (int ax = 0; ax < 3; ax++) {
    b += (double)run->encode_bytes[ax];
    n += (double)run->encode_cols[ax];
  }
  return n > 0.0 ? b / n : 0.0;
}

void
sw_bench_report_json(const sw_bench_ctx *c, const sw_bench_run *run, const sw_refcache *rc,
                     double load_ms, double ref_ms_median)
{
  const sw_bench_args *a = c->a;
  for (int i = 0; i < c->n; i++) {
    const sw_bench_frame *f = &run->frames[i];
    double secs = f->ms * 1e-3;
    printf("{\"type\":\"frame\",\"view\":%d,\"azimuth\":%.6g,\"elevation\":%.6g,"
           "\"width\":%d,\"height\":%d,\"axis\":%d,\"ms\":%.3f,"
           "\"run_pixels\":%llu,\"samples\":%llu,\"composited\":%llu",
           i, f->view.azimuth, f->view.elevation, f->view.width, f->view.height, f->axis,
           f->ms, (unsigned long long)f->comp.run_pixels,
           (unsigned long long)f->comp.samples, (unsigned long long)f->comp.composited);
    sw_bench_report_json_num(stdout, "samples_per_s",
                             secs > 0 ? (double)f->comp.samples / secs : NAN, "%.6g");
    sw_bench_report_json_num(stdout, "run_pixels_per_s",
                 secs > 0 ? (double)f->comp.run_pixels / secs : NAN, "%.6g");
    sw_bench_report_json_num(stdout, "ert_skipped",
                 f->comp.run_pixels ? 1.0 - (double)f->comp.samples / (double)f->comp.run_pixels
                                    : 0.0, "%.6f");
    if (c->refs != NULL) {
      sw_bench_report_json_num(stdout, "psnr", f->err.psnr, "%.4f");
      sw_bench_report_json_num(stdout, "rmse", f->err.rmse, "%.6g");
      sw_bench_report_json_num(stdout, "maxdiff", f->err.maxdiff, "%.6g");
    }
    if (c->have_vp) {
      sw_bench_report_json_num(stdout, "vp_ms", f->vp_ms, "%.3f");
      sw_bench_report_json_num(stdout, "ratio_ms", f->ms / f->vp_ms, "%.4f");
      if (c->refs != NULL) {
        sw_bench_report_json_num(stdout, "vp_psnr", f->vp_err.psnr, "%.4f");
        sw_bench_report_json_num(stdout, "vp_maxdiff", f->vp_err.maxdiff, "%.6g");
      }
    }
    printf("}\n");
  }
  printf("{\"type\":\"summary\",\"volume\":");
  sw_bench_report_json_str(stdout, a->s.vol.spec);
  printf(",\"dims\":[%zu,%zu,%zu],\"scalar\":\"%s\",\"spacing\":[%.6g,%.6g,%.6g],\"tf\":",
         c->vol->dims[0], c->vol->dims[1], c->vol->dims[2], sw_scalar_name(c->vol->type),
         c->vol->spacing[0], c->vol->spacing[1], c->vol->spacing[2]);
  sw_bench_report_json_str(stdout, a->s.tf);
  printf(",\"channels\":%d,\"width\":%d,\"height\":%d,\"zoom\":%.6g,\"views\":%d,"
         "\"threads\":%d,\"shade\":%s,\"supersample\":%.6g,\"substeps\":%d,"
         "\"stop_alpha\":%.6g,\"tf_bins\":%ld,\"load_ms\":%.3f,\"classify_ms\":%.3f,"
         "\"encode_ms\":[%.3f,%.3f,%.3f],\"encode_bytes\":[%zu,%zu,%zu],\"preprocess_ms\":%.3f,"
         "\"frames_per_axis\":[%d,%d,%d],\"ms_min\":%.3f,\"ms_median\":%.3f,\"ms_max\":%.3f",
         c->tf->channels, a->s.view.width, a->s.view.height, a->s.view.zoom, c->n, run->threads,
         a->s.shade ? "true" : "false", run->knobs.supersample, run->knobs.substeps,
         run->knobs.stop_alpha, run->knobs.tf_bins, load_ms, run->classify_ms,
         run->encode_ms[0], run->encode_ms[1], run->encode_ms[2], run->encode_bytes[0],
         run->encode_bytes[1], run->encode_bytes[2], run->preprocess_ms, run->per_axis[0],
         run->per_axis[1], run->per_axis[2], run->ms.min, run->ms.median, run->ms.max);
  printf(",\"preprocess_cpu_ms\":%.3f,\"cpu_ms_median\":%.3f", run->preprocess_cpu_ms,
         run->cpu_ms.median);
  printf(",\"encode_columns\":[%zu,%zu,%zu],\"encode_bytes_per_column\":%.3f",
         run->encode_cols[0], run->encode_cols[1], run->encode_cols[2],
         sw__bytes_per_col(run));
  printf(",\"preprocess_view_axis\":%d,\"preprocess_view_ms\":%.3f,"
         "\"preprocess_view_cpu_ms\":%.3f",
         run->view_axis, run->preprocess_view_ms, run->preprocess_view_cpu_ms);
  printf(",\"samples_per_s\":%.6g,\"run_pixels_per_s\":%.6g,\"ert_skipped\":%.6f,"
         "\"peak_rss_bytes\":%.0f",
         run->samples_per_s, run->run_pixels_per_s, run->ert_skipped, sw_bench_peak_rss());
  if (c->refs != NULL) {
    sw_bench_report_json_num(stdout, "psnr_min", run->psnr.min, "%.4f");
    sw_bench_report_json_num(stdout, "psnr_median", run->psnr.median, "%.4f");
    sw_bench_report_json_num(stdout, "psnr_max", run->psnr.max, "%.4f");
    sw_bench_report_json_num(stdout, "maxdiff_median", run->maxdiff.median, "%.6g");
    sw_bench_report_json_num(stdout, "maxdiff_max", run->maxdiff.max, "%.6g");
    printf(",\"ref_cached\":%d,\"ref_computed\":%d,\"ref_compute_s\":%.3f",
           rc->cached, rc->computed, rc->compute_ms * 1e-3);
    sw_bench_report_json_num(stdout, "ref_ms_median", ref_ms_median, "%.3f");
  }
  if (c->have_vp) {
    printf(",\"vp_preprocess_ms\":%.3f,\"vp_encoding_bytes\":%zu,\"vp_ms_min\":%.3f,"
           "\"vp_ms_median\":%.3f,\"vp_ms_max\":%.3f",
           c->vp_preprocess_ms, c->vp_bytes, run->vp_ms.min, run->vp_ms.median, run->vp_ms.max);
    sw_bench_report_json_num(stdout, "ratio_ms_median", run->ms.median / run->vp_ms.median, "%.4f");
    sw_bench_report_json_num(stdout, "ratio_preprocess", run->preprocess_ms / c->vp_preprocess_ms,
                             "%.4f");
    printf(",\"vp_preprocess_cpu_ms\":%.3f,\"vp_cpu_ms_median\":%.3f", c->vp_preprocess_cpu_ms,
           run->vp_cpu_ms.median);
    sw_bench_report_json_num(stdout, "ratio_cpu_ms_median",
                             run->cpu_ms.median / run->vp_cpu_ms.median, "%.4f");
    sw_bench_report_json_num(stdout, "ratio_preprocess_cpu",
                             run->preprocess_cpu_ms / c->vp_preprocess_cpu_ms, "%.4f");
    sw_bench_report_json_num(stdout, "ratio_preprocess_view",
                             run->preprocess_view_ms / c->vp_preprocess_ms, "%.4f");
    sw_bench_report_json_num(stdout, "ratio_preprocess_view_cpu",
                             run->preprocess_view_cpu_ms / c->vp_preprocess_cpu_ms, "%.4f");
    if (c->refs != NULL) {
      sw_bench_report_json_num(stdout, "vp_psnr_min", run->vp_psnr.min, "%.4f");
      sw_bench_report_json_num(stdout, "vp_psnr_median", run->vp_psnr.median, "%.4f");
      sw_bench_report_json_num(stdout, "vp_maxdiff_median", run->vp_maxdiff.median, "%.6g");
    }
  }
  printf("}\n");
}

void
sw_bench_report_db(char *buf, size_t len, double db)
{
  if (isnan(db))
    snprintf(buf, len, "-");
  else if (isinf(db))
    snprintf(buf, len, "inf");
  else
    snprintf(buf, len, "%.2f", db);
}

void
sw_bench_report_table(const sw_bench_ctx *c, const sw_bench_run *run, const sw_refcache *rc,
                      double load_ms, double ref_ms_median, int ref_threads)
{
  const sw_bench_args *a = c->a;
  char db[32], db2[32];
  printf("bench: %s, %zux%zux%zu %s, spacing %g:%g:%g; tf %s (%s)%s\n", a->s.vol.spec,
         c->vol->dims[0], c->vol->dims[1], c->vol->dims[2], sw_scalar_name(c->vol->type),
         c->vol->spacing[0], c->vol->spacing[1], c->vol->spacing[2], a->s.tf,
         c->tf->channels == 1 ? "gray" : "rgb", a->s.shade ? ", shaded" : "");
  printf("       %dx%d, %d views, %d thread%s; supersample %g, substeps %d, stop alpha %g, "
         "tf bins %ld; loaded in %.0f ms\n",
         a->s.view.width, a->s.view.height, c->n, run->threads, run->threads == 1 ? "" : "s",
         run->knobs.supersample, run->knobs.substeps, run->knobs.stop_alpha,
         run->knobs.tf_bins, load_ms);
  printf("\n view  azimuth  elev  axis      ms   Msamples/s  ERT skip   PSNR dB  max err");
  if (c->have_vp)
    printf("   VolPack ms  ratio  VP PSNR  VP max");
  printf("\n");
  for (int i = 0; i < c->n; i++) {
    const sw_bench_frame *f = &run->frames[i];
    double skip = f->comp.run_pixels ? 1.0 - (double)f->comp.samples / (double)f->comp.run_pixels : 0.0;
    sw_bench_report_db(db, sizeof db, f->err.psnr);
    printf("%5d  %7.1f %5.1f     %c %7.2f %12.1f %8.1f%% %9s", i, f->view.azimuth,
           f->view.elevation, f->axis >= 0 && f->axis < 3 ? "xyz"[f->axis] : '?', f->ms,
           f->ms > 0 ? (double)f->comp.samples / (f->ms * 1e3) : 0.0, 100.0 * skip, db);
    if (isnan(f->err.maxdiff))
      printf("  %7s", "-");
    else
      printf("  %7.3f", f->err.maxdiff);
    if (c->have_vp) {
      sw_bench_report_db(db2, sizeof db2, f->vp_err.psnr);
      printf("   %10.2f %5.2fx  %7s  %6.3f", f->vp_ms, f->ms / f->vp_ms, db2, f->vp_err.maxdiff);
    }
    printf("\n");
  }
  printf("\nframe time:     min %.2f  median %.2f  max %.2f ms (frames on x/y/z: %d/%d/%d)\n",
         run->ms.min, run->ms.median, run->ms.max, run->per_axis[0], run->per_axis[1],
         run->per_axis[2]);
  printf("throughput:     %.1f M samples/s taken, %.1f M/s in non-transparent runs; "
         "early termination skipped %.1f%%\n",
         run->samples_per_s * 1e-6, run->run_pixels_per_s * 1e-6, 100.0 * run->ert_skipped);
  printf("preprocessing:  %.1f ms (classification %.1f ms", run->preprocess_ms, run->classify_ms);
  for (int ax = 0; ax < 3; ax++)
    if (run->encode_bytes[ax])
      printf("; axis %c %.1f ms", "xyz"[ax], run->encode_ms[ax]);
  printf(")\n");
  printf("first view:     %.1f ms (CPU %.1f ms): creation and the axis-%c encoding only, "
         "what the first image waits for\n",
         run->preprocess_view_ms, run->preprocess_view_cpu_ms, "xyz"[run->view_axis]);
  double total = 0;
  printf("memory:         peak RSS %.1f MiB; encodings", sw_bench_mib(sw_bench_peak_rss()));
  for (int ax = 0; ax < 3; ax++) {
    total += (double)run->encode_bytes[ax];
    if (run->encode_bytes[ax])
      printf(" %c %.1f MiB", "xyz"[ax], sw_bench_mib((double)run->encode_bytes[ax]));
    else
      printf(" %c -", "xyz"[ax]);
    printf(ax < 2 ? "," : "");
  }
  printf(" (total %.1f MiB, %.2f bytes a stored column)\n", sw_bench_mib(total),
         sw__bytes_per_col(run));
  if (c->refs != NULL) {
    sw_bench_report_db(db, sizeof db, run->psnr.min);
    sw_bench_report_db(db2, sizeof db2, run->psnr.median);
    printf("error:          PSNR min %s  median %s", db, db2);
    sw_bench_report_db(db, sizeof db, run->psnr.max);
    printf("  max %s dB; largest error median %.3f, max %.3f\n", db, run->maxdiff.median,
           run->maxdiff.max);
    printf("reference:      %d cached, %d computed (%.1f s)", rc->cached, rc->computed,
           rc->compute_ms * 1e-3);
    if (isfinite(ref_ms_median))
      printf("; median %.0f ms/frame with %d thread%s", ref_ms_median, ref_threads,
             ref_threads == 1 ? "" : "s");
    printf("\n");
  }
  if (c->have_vp) {
    printf("VolPack:        preprocessing %.1f ms; frame min %.2f  median %.2f  max %.2f ms "
           "(1 thread)\n",
           c->vp_preprocess_ms, run->vp_ms.min, run->vp_ms.median, run->vp_ms.max);
    if (c->refs != NULL) {
      sw_bench_report_db(db, sizeof db, run->vp_psnr.min);
      sw_bench_report_db(db2, sizeof db2, run->vp_psnr.median);
      printf("                PSNR min %s  median %s dB; largest error median %.3f\n", db, db2,
             run->vp_maxdiff.median);
    }
    printf("ours/VolPack:   frame median %.3fx, preprocessing %.3fx (all axes), %.3fx "
           "(first view's axis); CPU %.3fx, %.3fx\n",
           run->ms.median / run->vp_ms.median, run->preprocess_ms / c->vp_preprocess_ms,
           run->preprocess_view_ms / c->vp_preprocess_ms,
           run->preprocess_cpu_ms / c->vp_preprocess_cpu_ms,
           run->preprocess_view_cpu_ms / c->vp_preprocess_cpu_ms);
  }
  if (run->lazy_axes)
    printf("note: %d encoding(s) were built during timed frames\n", run->lazy_axes);
  for (int ax = 0; ax < 3; ax++)
    if (run->per_axis[ax] == 0)
      printf("note: no view of this orbit has principal axis %c; change --views or "
             "--elevations to cover it\n", "xyz"[ax]);
}

int
sw_bench_report_csv(const sw_bench_ctx *c, const sw_bench_run *run, const char *path,
                    sw_diag *d)
{
  FILE *f = fopen(path, "w");
  if (f == NULL)
    return sw_diag_set(d, SW_EIO, "cannot write %s", path);
  fprintf(f, "view,azimuth,elevation,axis,ms,run_pixels,samples,psnr,maxdiff,vp_ms,vp_psnr,vp_maxdiff\n");
  for (int i = 0; i < c->n; i++) {
    const sw_bench_frame *fr = &run->frames[i];
    fprintf(f, "%d,%.6g,%.6g,%d,%.4f,%llu,%llu,%.4f,%.6g,%.4f,%.4f,%.6g\n", i,
            fr->view.azimuth, fr->view.elevation, fr->axis, fr->ms,
            (unsigned long long)fr->comp.run_pixels, (unsigned long long)fr->comp.samples,
            fr->err.psnr, fr->err.maxdiff, fr->vp_ms, fr->vp_err.psnr, fr->vp_err.maxdiff);
  }
  if (fclose(f) != 0)
    return sw_diag_set(d, SW_EIO, "cannot write %s", path);
  return 0;
}


int
sw_bench_report_sweep_csv(const sw_bench_ctx *c, const sw_bench_run *runs, int nruns,
                          int threads, double ref_ms_median, const char *path, sw_diag *d)
{
  FILE *csv = fopen(path, "w");
  if (csv == NULL)
    return sw_diag_set(d, SW_EIO, "cannot write %s", path);
  fprintf(csv, "renderer,setting,supersample,substeps,stop_alpha,tf_bins,threads,ms_median,"
               "psnr_median,psnr_min,maxdiff_median\n");
  for (int s = 0; s < nruns; s++) {
    const sw_bench_run *r = &runs[s];
    if (r->status != 0)
      continue;
    fprintf(csv, "shearwarp,%s,%g,%d,%g,%ld,%d,%.4f,%.4f,%.4f,%.6g\n", r->knobs.name,
            r->knobs.supersample, r->knobs.substeps, r->knobs.stop_alpha, r->knobs.tf_bins,
            r->threads, r->ms.median, r->psnr.median, r->psnr.min, r->maxdiff.median);
  }
  if (c->have_vp && runs[0].status == 0)
    fprintf(csv, "volpack,volpack,,,,,1,%.4f,%.4f,%.4f,%.6g\n", runs[0].vp_ms.median,
            runs[0].vp_psnr.median, runs[0].vp_psnr.min, runs[0].vp_maxdiff.median);
  if (isfinite(ref_ms_median))
    fprintf(csv, "reference,reference,,,,,%d,%.4f,,,\n", threads, ref_ms_median);
  if (fclose(csv) != 0)
    return sw_diag_set(d, SW_EIO, "cannot write %s", path);
  return 0;
}
