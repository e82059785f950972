/* bench_time.c: bench's timing loop, the serial orbit with one renderer
 * setting.
 *
 * What is timed (README, "What is timed"): renderer creation and every
 * principal-axis encoding the orbit needs, before any frame, as
 * preprocessing (the first view's axis first, timed on its own too); then one warm-up frame (view 0, not counted); then each
 * frame's sw_renderer_render, alone.  Everything else a frame records (the
 * work without early termination, the error against the reference, the
 * VolPack frame that alternates with it) happens outside the timed span.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "bench_int.h"
#include "sw_partition.h"

/* Samples a view takes without early termination: the sum of
 * sw_partition_costs over its intermediate scanlines. */
static int
sw__no_ert_work(sw_renderer *r, const sw_view *v, uint64_t *out, sw_diag *d)
{
  const sw_volume *vol = sw_renderer_volume(r);
  size_t maxdim = vol->dims[0] > vol->dims[1] ? vol->dims[0] : vol->dims[1];
  maxdim = maxdim > vol->dims[2] ? maxdim : vol->dims[2];
  sw_slice_place *place = malloc((maxdim < 2 ? 2 : maxdim) * sizeof *place);
  if (place == NULL)
    return sw_diag_set(d, SW_ENOMEM, "bench: out of memory");
  sw_factor f;
  const sw_encoding *e = NULL;
  int err = sw_renderer_factor(r, v, &f, place, d);
  if (!err)
    err = sw_renderer_encoding(r, f.axis, &e, d);
  double *cost = err ? NULL : malloc((size_t)f.height * sizeof *cost);
  if (!err && cost == NULL)
    err = sw_diag_set(d, SW_ENOMEM, "bench: out of memory");
  if (!err) {
    sw_partition_costs(e, &f, place, sw_renderer_opts(r)->substeps, cost);
    double sum = 0.0;
    for (int i = 0; i < f.height; i++)
      sum += cost[i];
    *out = (uint64_t)(sum + 0.5);
  }
  free(cost);
  free(place);
  return err;
}

#ifdef SW_WITH_VOLPACK
/* sw_vp_render makes a new image each time, so the last one goes first,
 * outside the timed span (the reference ray caster works the same way). */
static int
sw__vp_frame(sw_bench_ctx *c, const sw_view *v, sw_image **img, double *ms, double *cpu_ms,
             sw_diag *d)
{
  sw_image_free(*img);
  *img = NULL;
  double t0 = sw_now_ms(), c0 = sw_cpu_ms();
  int err = sw_vp_render(c->vp, v, img, d);
  *ms = sw_now_ms() - t0;
  *cpu_ms = sw_cpu_ms() - c0;
  return err;
}
#endif

static void
sw__summarise(const sw_bench_ctx *c, sw_bench_run *run)
{
  int n = c->n;
  double *v = malloc((size_t)n * 8 * sizeof *v);
  if (v == NULL)
    return;
  double samples = 0, run_px = 0, secs = 0;
  for (int i = 0; i < n; i++) {
    const sw_bench_frame *f = &run->frames[i];
    v[i] = f->ms;
    v[n + i] = f->err.psnr;
    v[2 * n + i] = f->err.maxdiff;
    v[3 * n + i] = f->vp_ms;
    v[4 * n + i] = f->vp_err.psnr;
    v[5 * n + i] = f->vp_err.maxdiff;
    v[6 * n + i] = f->cpu_ms;
    v[7 * n + i] = f->vp_cpu_ms;
    samples += (double)f->comp.samples;
    run_px += (double)f->comp.run_pixels;
    secs += f->ms * 1e-3;
    if (f->axis >= 0 && f->axis < 3)
      run->per_axis[f->axis]++;
  }
  sw_bench_spread_of(v, n, &run->ms);
  sw_bench_spread_of(v + n, n, &run->psnr);
  sw_bench_spread_of(v + 2 * n, n, &run->maxdiff);
  sw_bench_spread_of(v + 3 * n, n, &run->vp_ms);
  sw_bench_spread_of(v + 4 * n, n, &run->vp_psnr);
  sw_bench_spread_of(v + 5 * n, n, &run->vp_maxdiff);
  sw_bench_spread_of(v + 6 * n, n, &run->cpu_ms);
  sw_bench_spread_of(v + 7 * n, n, &run->vp_cpu_ms);
  free(v);
  run->samples_per_s = secs > 0 ? samples / secs : 0;
  run->run_pixels_per_s = secs > 0 ? run_px / secs : 0;
  run->ert_skipped = run_px > 0 ? 1.0 - samples / run_px : 0.0;
}

/* The orbit with one setting (bench.h): preprocessing, a warm-up frame, the
 * timed frames. */
int
sw_bench_time_orbit(sw_bench_ctx *c, const sw_bench_knobs *k, int with_vp, const char *label,
              sw_bench_run *run, sw_diag *d)
{
  const sw_bench_args *a = c->a;
  sw_renderer *r = NULL;
  sw_image *img = NULL, *vimg = NULL;
  int err;
  memset(run, 0, sizeof *run);
  run->knobs = *k;
  run->frames = calloc((size_t)c->n, sizeof *run->frames);
  if (run->frames == NULL)
    return sw_diag_set(d, SW_ENOMEM, "out of memory");

  sw_render_opts ro = {
    .shade = a->s.shade, .stop_alpha = k->stop_alpha, .tf_bins = (size_t)k->tf_bins,
    .threads = a->s.threads, .supersample = k->supersample, .substeps = k->substeps,
    .mode = a->s.mode,
  };
  double t0 = sw_now_ms(), c0 = sw_cpu_ms();
  if ((err = sw_renderer_create(&r, c->vol, c->tf, &ro, d)) != 0)
    goto done;
  int need[3] = { 0, 0, 0 };
  for (int i = 0; i < c->n; i++) {
    /* As the renderer factors it (a patient frame turns the camera). */
    sw_factor f;
    if ((err = sw_renderer_factor(r, &c->views[i], &f, NULL, d)) != 0)
      goto done;
    need[f.axis] = 1;
    if (i == 0)
      run->view_axis = f.axis;
  }
  /* The first view's axis first: creation and that encoding are what the
   * renderer's lazy path makes a user wait for before the first image. */
  if ((err = sw_renderer_prepare_axis(r, run->view_axis, d)) != 0)
    goto done;
  run->preprocess_view_ms = sw_now_ms() - t0;
  run->preprocess_view_cpu_ms = sw_cpu_ms() - c0;
  for (int ax = 0; ax < 3; ax++)
    if (need[ax] && (err = sw_renderer_prepare_axis(r, ax, d)) != 0)
      goto done;
  run->preprocess_ms = sw_now_ms() - t0;
  run->preprocess_cpu_ms = sw_cpu_ms() - c0;
  run->threads = sw_renderer_threads(r);
  const sw_render_stats *st = sw_renderer_stats(r);
  run->classify_ms = st->classify_ms;
  for (int ax = 0; ax < 3; ax++) {
    run->encode_ms[ax] = st->encode_ms[ax];
    run->encode_bytes[ax] = st->encode_bytes[ax];
    run->encode_cols[ax] = st->encode_cols[ax];
  }

  sw_bench_progress(c, label, 0, c->n);
  if ((err = sw_renderer_render(r, &c->views[0], &img, d)) != 0)
    goto done;
#ifdef SW_WITH_VOLPACK
  double vms, vcpu;
  if (with_vp && (err = sw__vp_frame(c, &c->views[0], &vimg, &vms, &vcpu, d)) != 0)
    goto done;
#else
  (void)with_vp;
#endif
  for (int i = 0; i < c->n; i++) {
    sw_bench_frame *fr = &run->frames[i];
    fr->view = c->views[i];
    double f0 = sw_now_ms(), fc0 = sw_cpu_ms();
    if ((err = sw_renderer_render(r, &c->views[i], &img, d)) != 0)
      goto done;
    fr->ms = sw_now_ms() - f0;
    fr->cpu_ms = sw_cpu_ms() - fc0;
    st = sw_renderer_stats(r);
    fr->axis = st->axis;
    fr->comp = st->comp;
    /* The work without early termination, from the run-length encoding
     * (outside the timed span): the compositor stops counting a block of
     * scanlines once all its rays have terminated. */
    if ((err = sw__no_ert_work(r, &c->views[i], &fr->comp.run_pixels, d)) != 0)
      goto done;
    fr->err = (sw_image_error){ NAN, NAN, NAN };
    fr->vp_err = fr->err;
    fr->vp_ms = NAN;
    fr->vp_cpu_ms = NAN;
    if (c->refs != NULL && (err = sw_image_compare(img, c->refs[i], &fr->err, d)) != 0)
      goto done;
#ifdef SW_WITH_VOLPACK
    if (with_vp) {
      if ((err = sw__vp_frame(c, &c->views[i], &vimg, &fr->vp_ms, &fr->vp_cpu_ms, d)) != 0)
        goto done;
      if (c->refs != NULL && (err = sw_image_compare(vimg, c->refs[i], &fr->vp_err, d)) != 0)
        goto done;
    }
#endif
    sw_bench_progress(c, label, i + 1, c->n);
  }
  st = sw_renderer_stats(r);
  for (int ax = 0; ax < 3; ax++)
    if (st->encode_bytes[ax] != run->encode_bytes[ax]) {
      run->lazy_axes++;
      run->encode_ms[ax] = st->encode_ms[ax];
      run->encode_bytes[ax] = st->encode_bytes[ax];
    }
  sw__summarise(c, run);
done:
  sw_image_free(img);
  sw_image_free(vimg);
  sw_renderer_free(r);
  return err;
}

