/* bench_cluster.c: `bench --workers N` / `--hosts FILE`, the orbit on a
 * cluster (cluster.h).
 *
 * Every view is rendered by the serial renderer in this process, then by the
 * cluster; each cluster frame is checked against the serial one (bit for bit,
 * or for m1/m2 within what early termination allows) and counted: identical
 * and matching frames, frames the workers rendered, frames the coordinator
 * rendered alone, workers lost.  The report adds each frame's per-worker
 * figures, load imbalance, traffic and merge time.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench_int.h"
#include "cluster.h"
#include "sw_msgbuf.h"
#include "sw_partition.h"
#include "sw_proto.h"

typedef struct sw__cframe {
  sw_view view;
  int axis, identical;
  int matches;              /* identical, or for m1/m2 within their tolerance */
  int by_workers;           /* some worker rendered scanlines of it */
  double max_diff;          /* largest |cluster - serial| over the pixels */
  double serial_cpu;        /* the serial frame's CPU ms (the process's, every thread) */
  double serial_ms, ms;     /* ms: request to image, as the caller sees it; pipelined,
                             * the time since the previous frame's image */
  double t_end;             /* when its image came (sw_now_ms); it began total_ms before */
  sw_image_error err;
  sw_cluster_frame_stats st;
  double rss;               /* the coordinator's resident memory after the frame */
} sw__cframe;

/* The CPU the cluster's frames cost, process by process (README, issue
 * 12's CPU budget): the coordinator's (every thread) and each local
 * worker's (every thread, from /proc), summed over the spans in which the
 * cluster renders, less bench's own checks of the images meanwhile.  A
 * remote worker's pid is ssh's: only local workers are counted. */
#define SW__CPU_MAX 16
typedef struct {
  int nw;                              /* local workers counted */
  pid_t pid[SW__CPU_MAX];
  double coord, w[SW__CPU_MAX];        /* totals, ms */
  double c0, w0[SW__CPU_MAX];          /* at the span's start */
  int bad;                             /* a worker's figures were lost (it went) */
} sw__cpu;

static void
sw__cpu_init(sw__cpu *u, sw_cluster *cl, int local)
{
  memset(u, 0, sizeof *u);
  u->nw = local < SW__CPU_MAX ? local : SW__CPU_MAX;
  for (int k = 0; k < u->nw; k++)
    u->pid[k] = sw_cluster_pid(cl, k);
}

static void
sw__cpu_start(sw__cpu *u)
{
  u->c0 = sw_cpu_ms();
  for (int k = 0; k < u->nw; k++)
    u->w0[k] = u->pid[k] > 0 ? sw_bench_proc_cpu_ms(u->pid[k]) : NAN;
}

/* less: the coordinator's CPU in the span that was not the cluster's. */
static void
sw__cpu_stop(sw__cpu *u, double less)
{
  u->coord += sw_cpu_ms() - u->c0 - less;
  for (int k = 0; k < u->nw; k++) {
    double x = u->pid[k] > 0 ? sw_bench_proc_cpu_ms(u->pid[k]) - u->w0[k] : NAN;
    if (isfinite(x))
      u->w[k] += x;
    else
      u->bad = 1;
  }
}

/* Bytes of the whole classified volume for an axis as the cluster sends it:
 * every non-empty row of the encoding in one compressed ROWS message. */
static int
sw__volume_bytes(sw_renderer *r, int axis, size_t *out, sw_diag *d)
{
  const sw_encoding *e;
  int err = sw_renderer_encoding(r, axis, &e, d);
  if (err)
    return err;
  uint32_t *index = malloc((e->nrows ? e->nrows : 1) * sizeof *index);
  if (index == NULL)
    return sw_diag_set(d, SW_ENOMEM, "out of memory");
  size_t count = 0;
  for (size_t i = 0; i < e->nrows; i++)
    if (e->rows[i].nruns)
      index[count++] = (uint32_t)i;
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  err = sw_proto_encode_rows(&b, 0, e, index, count, sw_renderer_opts(r)->shade, 1, d);
  *out = b.n;
  sw_msgbuf_free(&b);
  free(index);
  return err;
}


/* Checks cluster frame f (image cimg) against the serial one and counts it. */
static int
sw__check(sw_bench_ctx *c, sw__cframe *f, int i, const sw_image *simg, const sw_image *cimg,
          double tol, sw_diag *d)
{
  f->axis = f->st.axis;
  size_t np = (size_t)simg->width * (size_t)simg->height * (size_t)simg->channels;
  const int same_shape = simg->width == cimg->width && simg->height == cimg->height &&
                         simg->channels == cimg->channels;
  f->identical = same_shape && memcmp(simg->px, cimg->px, np * sizeof(float)) == 0;
  f->max_diff = 0.0;
  for (size_t k = 0; k < np && same_shape && !f->identical; k++) {
    double e = fabs((double)simg->px[k] - (double)cimg->px[k]);
    f->max_diff = e > f->max_diff ? e : f->max_diff;
  }
  f->matches = same_shape && (f->identical || f->max_diff <= tol);
  for (int k = 0; k < f->st.nworkers && k < SW_CLUSTER_REPORT_MAX && !f->st.serial; k++)
    f->by_workers |= f->st.w[k].rows > 0;
  f->rss = sw_bench_rss();
  f->err = (sw_image_error){ NAN, NAN, NAN };
  if (c->refs != NULL)
    return sw_image_compare(cimg, c->refs[i], &f->err, d);
  return 0;
}

/* The serial images a pipelined block keeps: at most this many bytes, and
 * 32 images. */
#define SW__BLOCK_BYTES ((size_t)160 << 20)

/* Pipelined (--pipeline D > 1): in blocks of views, the serial renderer
 * renders the block, then the cluster renders it with D frames in flight,
 * so that neither runs while the other does (machine noise still falls on
 * both, block by block).  A cluster frame's time is from the previous
 * frame's image to its own: the rate an orbit runs at. */
static int
sw__run_pipelined(sw_bench_ctx *c, sw_renderer *serial, sw_cluster *cl, sw__cframe *fr,
                  double tol, sw__cpu *cpu, sw_diag *d)
{
  const int n = c->n, depth = sw_cluster_depth(cl);
  const sw_view *v0 = &c->views[0];
  size_t img_bytes = (size_t)v0->width * (size_t)v0->height * 3 * sizeof(float);
  int block = (int)(SW__BLOCK_BYTES / (img_bytes ? img_bytes : 1));
  block = block > 32 ? 32 : block;   /* a long orbit's memory stays flat */
  block = block < 2 * depth ? 2 * depth : block;
  block = block > n ? n : block;
  sw_image **simg = calloc((size_t)block, sizeof *simg);
  sw_image *cimg = NULL;
  int err = simg == NULL ? sw_diag_set(d, SW_ENOMEM, "out of memory") : 0;
  for (int b0 = 0; b0 < n && !err; b0 += block) {
    int b1 = b0 + block < n ? b0 + block : n;
    for (int i = b0; i < b1 && !err; i++) {
      /* The block keeps its serial images, so the first block's would be
       * fresh memory, and first touching 12 MiB (1024x1024) cost more than
       * the render on this machine: made and touched outside the clock,
       * as the one image the unpipelined run reuses is. */
      const sw_view *sv = &c->views[i];
      int ch = sw_renderer_classifier(serial)->channels;
      if (simg[i - b0] == NULL &&
          (err = sw_image_create(&simg[i - b0], sv->width, sv->height, ch, d)) == 0)
        memset(simg[i - b0]->px, 0,
               (size_t)sv->width * (size_t)sv->height * (size_t)ch * sizeof(float));
      if (err)
        break;
      double t0 = sw_now_ms(), c0 = sw_cpu_ms();
      err = sw_renderer_render(serial, &c->views[i], &simg[i - b0], d);
      fr[i].serial_ms = sw_now_ms() - t0;
      fr[i].serial_cpu = sw_cpu_ms() - c0;
      sw_cluster_poll(cl);   /* heartbeats: a long block must not look like a lost coordinator */
    }
    int next = b0;
    double t_prev = sw_now_ms(), check_cpu = 0;
    sw__cpu_start(cpu);
    for (int i = b0; i < b1 && !err; i++) {
      while (!err && next < b1 && sw_cluster_in_flight(cl) < depth)
        err = sw_cluster_submit(cl, &c->views[next++], d);
      if (err || (err = sw_cluster_collect(cl, &cimg, &fr[i].st, d)) != 0)
        break;
      double now = sw_now_ms();
      fr[i].t_end = now;
      fr[i].ms = now - t_prev;
      t_prev = now;
      fr[i].view = c->views[i];
      /* The next frame goes out before this one is checked. */
      while (!err && next < b1 && sw_cluster_in_flight(cl) < depth)
        err = sw_cluster_submit(cl, &c->views[next++], d);
      double k0 = sw_bench_thread_cpu_ms();
      if (!err)
        err = sw__check(c, &fr[i], i, simg[i - b0], cimg, tol, d);
      sw_bench_progress(c, "frame", i + 1, n);
      check_cpu += sw_bench_thread_cpu_ms() - k0;
    }
    sw__cpu_stop(cpu, check_cpu);
  }
  for (int i = 0; simg != NULL && i < block; i++)
    sw_image_free(simg[i]);
  free(simg);
  sw_image_free(cimg);
  return err;
}

int
sw_bench_cluster_run(sw_bench_ctx *c, const sw_refcache *rc, double load_ms, sw_diag *d)
{
  const sw_bench_args *a = c->a;
  sw_renderer *serial = NULL, *coord = NULL;
  sw_image *simg = NULL, *cimg = NULL;
  sw_cluster *cl = NULL;
  uv_loop_t loop;
  int have_loop = 0, err;
  int n = c->n;
  sw__cframe *fr = calloc((size_t)n, sizeof *fr);
  double *tmp = malloc((size_t)(n + 1) * sizeof *tmp);
  if (fr == NULL || tmp == NULL) {
    err = sw_diag_set(d, SW_ENOMEM, "out of memory");
    goto done;
  }
  sw_render_opts ro = {
    .shade = a->s.shade, .stop_alpha = a->knobs.stop_alpha, .tf_bins = (size_t)a->knobs.tf_bins,
    .threads = a->s.threads, .supersample = a->knobs.supersample, .substeps = a->knobs.substeps,
    .mode = a->s.mode,
  };
  if ((err = sw_renderer_create(&serial, c->vol, c->tf, &ro, d)) != 0)
    goto done;
  ro.threads = 0;   /* the coordinator's encodings, warp and fallback: all cores */
  if ((err = sw_renderer_create(&coord, c->vol, c->tf, &ro, d)) != 0)
    goto done;
  /* Preprocessing, untimed: every axis the orbit needs, on both. */
  size_t vol_bytes[3] = { 0, 0, 0 };
  for (int i = 0; i < n; i++) {
    sw_factor f;
    if ((err = sw_renderer_factor(coord, &c->views[i], &f, NULL, d)) != 0)
      goto done;
    if (vol_bytes[f.axis] == 0) {
      if ((err = sw_renderer_prepare_axis(serial, f.axis, d)) != 0 ||
          (err = sw__volume_bytes(coord, f.axis, &vol_bytes[f.axis], d)) != 0)
        goto done;
    }
  }
  if ((err = uv_loop_init(&loop)) != 0) {
    err = sw_diag_set(d, SW_EIO, "cannot start the event loop: %s", uv_strerror(err));
    goto done;
  }
  have_loop = 1;
  /* The run's clock: the per-frame records' times count from here. */
  double j0 = sw_now_ms(), j0_unix = sw_bench_unix_ms();
  if ((err = sw_cluster_create(&cl, &loop, coord, &a->s.cluster, d)) != 0)
    goto done;
  double join_ms = sw_now_ms() - j0;
  /* Warm-up, not timed: view 0 on both; the workers get their first rows.
   * Its drops and fallback are counted all the same. */
  sw_cluster_frame_stats first;
  if ((err = sw_renderer_render(serial, &c->views[0], &simg, d)) != 0 ||
      (err = sw_cluster_render(cl, &c->views[0], &cimg, &first, d)) != 0)
    goto done;
  /* The sheared methods must be the serial image bit for bit; m1/m2
   * partials cannot be across early ray termination (README): each side
   * may miss up to 1 - stop_alpha of a ray. */
  double sa = sw_renderer_opts(serial)->stop_alpha;
  if (!(sa > 0))
    sa = SW_DEFAULT_STOP_ALPHA;
  int partial = a->s.cluster.method == SW_PARTITION_M1 || a->s.cluster.method == SW_PARTITION_M2;
  double tol = partial ? 2.0 * (1.0 - sa) + 1e-6 : 0.0;
  int identical = 0, matching = 0, by_workers = 0, prev_axis = first.axis;
  const int depth = sw_cluster_depth(cl);
  sw__cpu cpu;
  sw__cpu_init(&cpu, cl, a->s.cluster.hosts_file == NULL ? a->s.cluster.workers : 0);
  if (depth > 1 && (err = sw__run_pipelined(c, serial, cl, fr, tol, &cpu, d)) != 0)
    goto done;
  for (int i = 0; i < n && depth == 1; i++) {
    sw__cframe *f = &fr[i];
    f->view = c->views[i];
    double t0 = sw_now_ms(), c0 = sw_cpu_ms();
    if ((err = sw_renderer_render(serial, &c->views[i], &simg, d)) != 0)
      goto done;
    f->serial_ms = sw_now_ms() - t0;
    f->serial_cpu = sw_cpu_ms() - c0;
    t0 = sw_now_ms();
    sw__cpu_start(&cpu);
    if ((err = sw_cluster_render(cl, &c->views[i], &cimg, &f->st, d)) != 0)
      goto done;
    sw__cpu_stop(&cpu, 0.0);
    f->t_end = sw_now_ms();
    f->ms = f->t_end - t0;
    if ((err = sw__check(c, f, i, simg, cimg, tol, d)) != 0)
      goto done;
    sw_bench_progress(c, "frame", i + 1, n);
  }
  sw_bench_progress_end(c);
  for (int i = 0; i < n; i++) {
    identical += fr[i].identical;
    matching += fr[i].matches;
    by_workers += fr[i].by_workers;
  }

  /* Summaries. */
  for (int i = 0; i < n; i++)
    tmp[i] = fr[i].ms;
  double ms_med = sw_bench_median(tmp, n), ms_min = tmp[0], ms_max = tmp[n - 1];
  for (int i = 0; i < n; i++)
    tmp[i] = fr[i].serial_ms;
  double serial_med = sw_bench_median(tmp, n);
  for (int i = 0; i < n; i++)
    tmp[i] = fr[i].st.imbalance;
  double imb_med = sw_bench_median(tmp, n), imb_max = tmp[n - 1];
  for (int i = 0; i < n; i++)
    tmp[i] = fr[i].st.merge_ms;
  double merge_med = sw_bench_median(tmp, n);
  for (int i = 0; i < n; i++)
    tmp[i] = (double)fr[i].st.bytes_to;
  double to_med = sw_bench_median(tmp, n);
  /* Where a frame's time goes, medians: the coordinator's stages, and the
   * slowest worker's render time (the workers' side of the critical path). */
  double stage[7];
  for (int k = 0; k < 7; k++) {
    for (int i = 0; i < n; i++) {
      const sw_cluster_frame_stats *st = &fr[i].st;
      double wmax = 0;
      for (int w = 0; w < st->nworkers && w < SW_CLUSTER_REPORT_MAX; w++)
        wmax = fmax(wmax, st->w[w].render_ms);
      double x[7] = { st->plan_ms, st->merge_ms, st->warp_ms, st->warp_end_ms, st->wait_ms, wmax,
                      st->band_warp_ms };
      tmp[i] = x[k];
    }
    stage[k] = sw_bench_median(tmp, n);
  }
  for (int i = 0; i < n; i++)
    tmp[i] = fr[i].st.total_ms;
  double latency_med = sw_bench_median(tmp, n);
  double to_sum = 0, from_sum = 0, share_all = 0, share_steady = 0;
  int steady = 0, serial_frames = 0, drops = first.dropped, reissues = 0;
  int by_shm = 0, by_tcp = 0;   /* answers' bodies by the ring, in their messages */
  for (int i = 0; i < n; i++) {
    double share = vol_bytes[fr[i].axis] ? (double)fr[i].st.bytes_to / (double)vol_bytes[fr[i].axis] : 0;
    to_sum += (double)fr[i].st.bytes_to;
    from_sum += (double)fr[i].st.bytes_from;
    share_all += share;
    if (fr[i].axis == prev_axis) {
      share_steady += share;
      steady++;
    }
    prev_axis = fr[i].axis;
    serial_frames += fr[i].st.serial;
    drops += fr[i].st.dropped;
    reissues += fr[i].st.reissued;
    by_shm += fr[i].st.strips_shm;
    by_tcp += fr[i].st.strips_tcp;
  }
  share_all /= n;
  share_steady = steady ? share_steady / steady : NAN;
  double ratio = ms_med / serial_med;
  double serial_cpu = 0, cpu_all = cpu.coord;
  for (int i = 0; i < n; i++)
    serial_cpu += fr[i].serial_cpu / n;
  for (int k = 0; k < cpu.nw; k++)
    cpu_all += cpu.w[k];
  const char *method = sw_partition_method_name(a->s.cluster.method);
  int nw = sw_cluster_workers(cl);

  if (a->s.json) {
    for (int i = 0; i < n; i++) {
      const sw__cframe *f = &fr[i];
      printf("{\"type\":\"frame\",\"view\":%d,\"azimuth\":%.6g,\"elevation\":%.6g,"
             "\"width\":%d,\"height\":%d,\"axis\":%d,\"ms\":%.3f,\"serial_ms\":%.3f,"
             "\"request_ms\":%.3f,\"plan_ms\":%.3f,\"merge_ms\":%.3f,\"warp_ms\":%.3f,"
             "\"warp_end_ms\":%.3f,\"wait_ms\":%.3f,"
             "\"imbalance\":%.4f,\"bytes_to\":%llu,\"bytes_from\":%llu,\"identical\":%s,"
             "\"max_diff\":%.3g,\"matches\":%s,\"dropped\":%d,\"serial_fallback\":%s,"
             "\"by_workers\":%s,\"swapped\":%s,\"rss_bytes\":%.0f",
             i, f->view.azimuth, f->view.elevation, f->view.width, f->view.height, f->axis,
             f->ms, f->serial_ms, f->st.total_ms, f->st.plan_ms, f->st.merge_ms, f->st.warp_ms,
             f->st.warp_end_ms, f->st.wait_ms,
             f->st.imbalance, (unsigned long long)f->st.bytes_to,
             (unsigned long long)f->st.bytes_from, f->identical ? "true" : "false",
             f->max_diff, f->matches ? "true" : "false", f->st.dropped,
             f->st.serial ? "true" : "false", f->by_workers ? "true" : "false",
             f->st.swapped ? "true" : "false", f->rss);
      printf(",\"reissued\":%d", f->st.reissued);   /* stragglers re-issued */
      printf(",\"plan_cpu_ms\":%.3f", f->st.plan_cpu_ms);
      printf(",\"shares_held\":%s", f->st.shares_held ? "true" : "false");
      printf(",\"t_start_ms\":%.3f,\"t_end_ms\":%.3f", f->t_end - f->st.total_ms - j0,
             f->t_end - j0);
      sw_bench_report_json_num(stdout, "volume_share",
                   vol_bytes[f->axis] ? (double)f->st.bytes_to / (double)vol_bytes[f->axis] : NAN,
                   "%.6f");
      if (c->refs != NULL) {
        sw_bench_report_json_num(stdout, "psnr", f->err.psnr, "%.4f");
        sw_bench_report_json_num(stdout, "maxdiff", f->err.maxdiff, "%.6g");
      }
      printf(",\"workers\":[");
      int nrep = f->st.nworkers < SW_CLUSTER_REPORT_MAX ? f->st.nworkers : SW_CLUSTER_REPORT_MAX;
      for (int k = 0; k < nrep; k++) {
        const sw_cluster_worker_stats *w = &f->st.w[k];
        printf("%s{\"name\":", k ? "," : "");
        sw_bench_report_json_str(stdout, w->name);
        printf(",\"strips\":%d,\"rows\":%d,\"render_ms\":%.3f,\"cost\":%.0f,\"bytes_to\":%llu,"
               "\"bytes_from\":%llu,\"dropped\":%s,\"reissued\":%s,\"planned_share\":%.5f,"
               "\"speed\":%.2f,\"rate_cost\":%.0f,\"rate_ms\":%.6f",
               w->strips, w->rows, w->render_ms, w->cost, (unsigned long long)w->bytes_to,
               (unsigned long long)w->bytes_from, w->dropped ? "true" : "false",
               w->reissued ? "true" : "false", w->planned_share, w->speed, w->rate_cost,
               w->rate_ms);
        sw_bench_report_json_num(stdout, "rate", w->rate_ms > 0 ? w->rate_cost / w->rate_ms : NAN,
                                 "%.2f");
        printf(",\"general\":%.2f,\"quota\":%.3f", w->general, w->quota);
        sw_bench_report_json_num(stdout, "link", isinf(w->link) ? -1.0 : w->link, "%.0f");
        printf(",\"raw\":%s}", w->raw ? "true" : "false");
      }
      printf("]}\n");
    }
    printf("{\"type\":\"summary\",\"volume\":");
    sw_bench_report_json_str(stdout, a->s.vol.spec);
    printf(",\"tf\":");
    sw_bench_report_json_str(stdout, a->s.tf);
    printf(",\"width\":%d,\"height\":%d,\"views\":%d,\"shade\":%s,\"partition\":\"%s\","
           "\"workers\":%d,\"threads\":%d,\"load_ms\":%.3f,\"join_ms\":%.3f,"
           "\"ms_min\":%.3f,\"ms_median\":%.3f,\"ms_max\":%.3f,\"serial_ms_median\":%.3f,"
           "\"ratio_median\":%.4f,\"imbalance_median\":%.4f,\"imbalance_max\":%.4f,"
           "\"merge_ms_median\":%.3f,\"bytes_to_first\":%llu,\"bytes_to_median\":%.0f,"
           "\"bytes_to_mean\":%.0f,\"bytes_from_mean\":%.0f,\"volume_bytes\":[%zu,%zu,%zu],"
           "\"volume_share_mean\":%.6f,\"pipeline\":%d,\"latency_ms_median\":%.3f,"
           "\"plan_ms_median\":%.3f,\"warp_ms_median\":%.3f,\"warp_end_ms_median\":%.3f,"
           "\"wait_ms_median\":%.3f,\"worker_render_ms_median\":%.3f,"
           "\"band_warp_ms_median\":%.3f",
           a->s.view.width, a->s.view.height, n, a->s.shade ? "true" : "false", method, nw,
           a->s.threads, load_ms, join_ms, ms_min, ms_med, ms_max, serial_med, ratio, imb_med,
           imb_max, merge_med, (unsigned long long)first.bytes_to, to_med, to_sum / n,
           from_sum / n, vol_bytes[0], vol_bytes[1], vol_bytes[2], share_all, depth, latency_med,
           stage[0], stage[2], stage[3], stage[4], stage[5], stage[6]);
    sw_bench_report_json_num(stdout, "volume_share_same_axis", share_steady, "%.6f");
    /* frame_record_bytes: what this benchmark keeps per frame for its report,
     * which the resident memory grows by over an orbit. */
    /* dropped counts every frame, the warm-up included (warmup_dropped). */
    printf(",\"frames\":%d,\"identical_frames\":%d,\"matching_frames\":%d,"
           "\"serial_fallback_frames\":%d,\"worker_frames\":%d,\"dropped\":%d,"
           "\"warmup_dropped\":%d,\"warmup_serial_fallback\":%s,\"ok\":%s,"
           "\"peak_rss_bytes\":%.0f,\"frame_record_bytes\":%zu",
           n, identical, matching, serial_frames, by_workers, drops, first.dropped,
           first.serial ? "true" : "false", matching == n && by_workers > 0 ? "true" : "false",
           sw_bench_peak_rss(), sizeof(sw__cframe));
    printf(",\"reissued\":%d", reissues);   /* over the timed frames */
    printf(",\"transport\":\"%s\",\"strips_shm\":%d,\"strips_tcp\":%d", sw_cluster_transport(cl),
           by_shm, by_tcp);
    /* CPU ms a frame (means): the coordinator, each local worker, the
     * serial renderer's frame (README, issue 12's CPU budget). */
    printf(",\"cpu_serial_ms\":%.3f,\"cpu_coordinator_ms\":%.3f,\"cpu_workers_ms\":[", serial_cpu,
           cpu.coord / n);
    for (int k = 0; k < cpu.nw; k++)
      printf("%s%.3f", k ? "," : "", cpu.w[k] / n);
    printf("]");
    printf(",\"first_ms\":%.3f", first.total_ms);   /* the warm-up frame, bytes_to_first's */
    /* Where the frames' t_start_ms and t_end_ms count from, on this
     * process's monotonic clock and on the wall clock (to place outside
     * events, a quota change, among the frames). */
    printf(",\"clock_t0_ms\":%.3f,\"clock_t0_unix_ms\":%.3f", j0, j0_unix);
    if (c->refs != NULL) {
      for (int i = 0; i < n; i++)
        tmp[i] = fr[i].err.psnr;
      sw_bench_report_json_num(stdout, "psnr_median", sw_bench_median(tmp, n), "%.4f");
      printf(",\"ref_cached\":%d,\"ref_computed\":%d", rc->cached, rc->computed);
    }
    printf("}\n");
  } else {
    int show = nw < 8 ? nw : 8;
    printf("bench: %s, %zux%zux%zu %s; tf %s%s; %dx%d, %d views\n", a->s.vol.spec, c->vol->dims[0],
           c->vol->dims[1], c->vol->dims[2], sw_scalar_name(c->vol->type), a->s.tf,
           a->s.shade ? ", shaded" : "", a->s.view.width, a->s.view.height, n);
    char each[64], serial_th[64];
    /* No --threads (with --hosts): each worker picks its own. */
    if (a->s.threads > 0) {
      snprintf(each, sizeof each, "%d thread%s each", a->s.threads, a->s.threads == 1 ? "" : "s");
      snprintf(serial_th, sizeof serial_th, "%d thread%s", a->s.threads, a->s.threads == 1 ? "" : "s");
    } else {
      snprintf(each, sizeof each, "threads: as each worker's CPUs allow");
      snprintf(serial_th, sizeof serial_th, "all cores");
    }
    printf("       cluster: %d worker%s (%s), %s, %s; the serial renderer with %s alternates "
           "with it\n",
           nw, nw == 1 ? "" : "s", a->s.cluster.hosts_file ? a->s.cluster.hosts_file : "local", method,
           each, serial_th);
    printf("\n view  azimuth  elev  axis  serial ms  cluster ms  ratio  imbal  merge ms   KiB to  "
           "KiB from  same");
    for (int k = 0; k < show; k++)
      printf("  w%d rows     ms", k);
    printf("\n");
    for (int i = 0; i < n; i++) {
      const sw__cframe *f = &fr[i];
      printf("%5d  %7.1f %5.1f     %c %10.2f %11.2f %6.2f %6.2f %9.2f %8.1f %9.1f  %4s", i,
             f->view.azimuth, f->view.elevation, "xyz"[f->axis], f->serial_ms, f->ms,
             f->ms / f->serial_ms, f->st.imbalance, f->st.merge_ms, f->st.bytes_to / 1024.0,
             f->st.bytes_from / 1024.0, f->identical ? "yes" : f->matches ? "~" : "NO");
      for (int k = 0; k < show && k < f->st.nworkers; k++)
        printf("  %7d %6.2f", f->st.w[k].rows, f->st.w[k].render_ms);
      if (f->st.serial)
        printf("  (rendered by the coordinator)");
      else if (f->st.dropped)
        printf("  (%d worker%s lost)", f->st.dropped, f->st.dropped == 1 ? "" : "s");
      printf("\n");
    }
    printf("\nframe time:     cluster min %.2f  median %.2f  max %.2f ms (request to image); "
           "serial median %.2f ms\n", ms_min, ms_med, ms_max, serial_med);
    printf("ratio:          cluster/serial %.3fx (medians)\n", ratio);
    printf("stages:         %d frame%s in flight; medians: plan %.2f, merge %.2f, warp %.2f ms "
           "(%.2f after the last strip), waiting for the last strip %.2f, slowest worker's "
           "render %.2f ms; request to image %.2f ms\n", depth, depth == 1 ? "" : "s", stage[0],
           stage[1], stage[2], stage[3], stage[4], stage[5], latency_med);
    if (stage[6] > 0)
      printf("                the workers warped their bands: %.2f ms a frame (median, all "
             "workers); the coordinator's warp above is the seams and the pixels reading no "
             "row\n", stage[6]);
    if (cpu.nw > 0 && !cpu.bad) {
      /* On 2 shared cores a frame cannot take less than its CPU over them. */
      printf("cpu:            a frame (means, every thread): coordinator %.2f ms, worker%s",
             cpu.coord / n, cpu.nw == 1 ? "" : "s");
      for (int k = 0; k < cpu.nw; k++)
        printf("%s %.2f", k ? " +" : "", cpu.w[k] / n);
      printf(" ms; all %.2f ms against the serial frame's %.2f ms (%.2fx)\n", cpu_all / n,
             serial_cpu, serial_cpu > 0 ? cpu_all / n / serial_cpu : NAN);
    }
    printf("transport:      %s; of the timed frames' answers %d came through the shared "
           "rings, %d over TCP\n", sw_cluster_transport(cl), by_shm, by_tcp);
    printf("load:           imbalance (max/mean render time) median %.2f, max %.2f; merge "
           "median %.2f ms\n", imb_med, imb_max, merge_med);
    printf("traffic:        first frame %.1f KiB to the workers; then median %.1f KiB, mean "
           "%.1f KiB per frame to them, %.1f KiB back\n",
           first.bytes_to / 1024.0, to_med / 1024.0, to_sum / n / 1024.0, from_sum / n / 1024.0);
    int held = 0;
    for (int i = 0; i < n; i++)
      held += fr[i].st.shares_held;
    printf("                the shares held against the speeds (the dead band) in %d of %d "
           "frames\n", held, n);
    printf("                compressed classified volume");
    for (int ax = 0; ax < 3; ax++)
      if (vol_bytes[ax])
        printf(" %c %.1f KiB", "xyz"[ax], vol_bytes[ax] / 1024.0);
    printf("; sent per frame: %.2f%% of it on average, %.2f%% over the %d frames that kept "
           "the previous frame's axis\n", 100.0 * share_all, 100.0 * share_steady, steady);
    printf("identical:      %d of %d frames bit-identical to the serial renderer", identical, n);
    if (partial)
      printf(", %d within %.3g (m1/m2 partials)", matching, tol);
    printf("\nworkers:        %d of %d frames rendered by the workers, %d by the coordinator "
           "alone; %d worker%s lost (%d in the warm-up frame%s)", by_workers, n, serial_frames,
           drops, drops == 1 ? "" : "s", first.dropped,
           first.serial ? ", which the coordinator rendered" : "");
    printf("\n                joined in %.0f ms; peak RSS of the coordinator %.1f MiB\n", join_ms,
           sw_bench_mib(sw_bench_peak_rss()));
  }
  /* A run that did not measure what it claims fails (exit 1), whatever
   * --quiet says: wrong frames, or a cluster that rendered nothing. */
  if (matching != n)
    err = sw_diag_set(d, SW_EIO, "%d of %d frames differ from the serial renderer", n - matching,
                      n);
  else if (by_workers == 0)
    err = sw_diag_set(d, SW_EIO, "the cluster did not render: all %d frames were rendered by the "
                      "coordinator alone (%d worker%s lost, %d in the warm-up frame)", n, drops,
                      drops == 1 ? "" : "s", first.dropped);
done:
  sw_cluster_free(cl);
  if (have_loop)
    uv_loop_close(&loop);
  sw_image_free(simg);
  sw_image_free(cimg);
  sw_renderer_free(serial);
  sw_renderer_free(coord);
  free(fr);
  free(tmp);
  return err;
}

