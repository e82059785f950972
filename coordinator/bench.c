/* bench.c: `coordinator bench`, speed against error on an orbit.
 *
 * It renders an orbit of views that crosses the three principal axes and the
 * 45-degree switches, after one warm-up frame, and reports preprocessing
 * (classification and the encodings, timed apart from the frames), the
 * frame times, samples per second, what early ray termination saved, memory,
 * and every frame's error against the reference ray caster, whose images
 * come from the on-disk cache (refcache.h) when they can.  With
 * --with-volpack it renders the same views with VolPack, alternating frame by
 * frame so machine noise falls on both; with --sweep it repeats the orbit
 * over the renderer's quality settings and writes a CSV and a plot.  With
 * --workers N or --hosts FILE it renders the orbit on a cluster (cluster.h),
 * alternating frame by frame with the serial renderer in this process, and
 * adds each frame's per-worker figures, load imbalance, traffic and merge
 * time.
 *
 * This file is the command: its options, the orbit, the references, and the
 * run it makes (bench.h names the files that do each).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <unistd.h>

#include "bench_int.h"
#include "commands.h"
#include "sw_file.h"
#include "sw_orient.h"
#include "sw_raycast.h"

static const char sw__bench_help[] =
  "usage: coordinator bench --volume FILE|phantom:N --tf FILE|PRESET [--size WxH] [--views N]\n"
  "                         [--shade] [--threads K] [--json] [--with-volpack] [--sweep] ...\n"
  "\n"
  "Renders an orbit of N views after one warm-up frame and reports preprocessing,\n"
  "frame times, samples per second, early ray termination, memory, and each frame's\n"
  "PSNR and largest error against the reference ray caster (cached on disk).\n"
  "\n"
  "Scene:\n"
  "  --volume SPEC       .nrrd/.nhdr, .mhd/.mha, a raw file (with --dims), or phantom:N\n"
  "  --dims NXxNYxNZ     read --volume as headerless raw with these sizes\n"
  "  --type T            raw scalar type: uint8 (default), int16, uint16, float32\n"
  "  --spacing SX,SY,SZ  raw voxel spacing (default 1,1,1)\n"
  "  --endian E          raw byte order: little (default) or big\n"
  "  --max-voxels N      raise the reader's voxel limit (default 2^30)\n"
  "  --tf SPEC           a .tf file or a preset: ct-bone, ct-skin, mr, ramp\n"
  "  --shade             headlight shading (SCENE.md)\n"
  "  --window W --level L  instead of --tf: a gray ramp from L-W/2 to L+W/2\n"
  "  --mode M            composite (default), mip or minip (not with --shade)\n"
  "  --crop BOX, --clip PLANE  cut the scene as for render (voxels or mm)\n"
  "Orbit:\n"
  "  --size WxH          image size in pixels, default 256x256\n"
  "  --zoom Z            0.001 .. 1000, default 1\n"
  "  --views N           views, azimuth 360*i/N, default 12\n"
  "  --elevations LIST   elevations cycled through view by view, default 0,30,60,-30\n"
  "Renderer:\n"
  "  --threads K         threads, default all cores (the reference uses them too)\n"
  "  --supersample F     intermediate image F times finer, 1..8, default 1\n"
  "  --substeps N        ray samples per slice interval, 1..16, default 1\n"
  "  --stop-alpha A      early ray termination opacity, default 0.995\n"
  "  --tf-bins N         classification table size, default 4096\n"
  "Reference:\n"
  "  --ref-step S        reference step in world units, default 1/8 of the smallest spacing\n"
  "  --cache DIR         reference cache folder (default $SHEARWARP_CACHE, else\n"
  "                      $XDG_CACHE_HOME/shearwarp, else ~/.cache/shearwarp)\n"
  "  --no-reference      no reference images, no errors (timing only)\n"
  "Comparison and sweep:\n"
  "  --with-volpack      also render every view with VolPack, alternating frames\n"
  "                      (needs a binary built by `make bench-volpack`)\n"
  "  --sweep             repeat the orbit over the quality settings\n"
  "  --csv FILE          CSV: one row per frame, or per setting with --sweep\n"
  "                      (default sweep.csv with --sweep)\n"
  "  --plot FILE         with --sweep: ms/frame against PSNR, .png (gnuplot) or .svg\n"
  "                      (default sweep.png)\n"
  "Cluster (frames alternate with the serial renderer, which runs with each\n"
  "worker's thread count):\n"
  "  --workers N         render the orbit with N local worker processes\n"
  "  --hosts FILE        or with the workers of a hosts file, over ssh (needs --listen)\n"
  "  --partition M       m1, m2, m3, m4 or weighted (default weighted)\n"
  "  --listen ADDR:PORT  where workers connect, default 127.0.0.1:0\n"
  "  --worker-path PATH  the local worker binary (default: worker beside coordinator)\n"
  "  --remote-worker P   the worker on the hosts, default: the absolute path of the\n"
  "                      worker beside this coordinator (the same path on the hosts)\n"
  "  --slow-worker I:F   local worker I renders F times slower (heterogeneous tests)\n"
  "  --respawn           start a lost local worker again (long runs, soak tests)\n"
  "  --pipeline D        frames in flight on the cluster (views known ahead), 1-8, default 3\n"
  "  --warp-late         warp each cluster frame whole at its end, not as its strips come\n"
  "  --warp W            who warps a sheared frame (m3, m4, weighted): workers (each its\n"
  "                       band of the final image; the coordinator the seams), coordinator\n"
  "                       (as the strips come) or auto (default: workers when the final\n"
  "                       image has no more pixels than the intermediate one)\n"
  "  --transport T       how local workers' strips come back: shm (a shared-memory\n"
  "                       ring each forked worker writes them to), tcp, or auto\n"
  "                       (default: shm for --workers, tcp for --hosts)\n"
  "  --heartbeat-ms MS   coordinator heartbeat period, default 100\n"
  "  (--threads K is then each worker's threads, default cores / N)\n"
  "Output:\n"
  "  --json              one JSON object per frame and a summary object on stdout\n"
  "  --quiet             no progress or notes on stderr\n"
  "\n"
  "Exit status: 0 success, 1 failure, 2 usage error.\n";

enum {
  OPT_VIEWS = SW_ARGS_OWN, OPT_ELEV, OPT_CACHE, OPT_NOREF, OPT_VOLPACK, OPT_SWEEP, OPT_CSV,
  OPT_PLOT
};

/* bench's own options; the rest are args.h's. */
static const struct option sw__bench_opts[] = {
  { "views", required_argument, NULL, OPT_VIEWS },
  { "elevations", required_argument, NULL, OPT_ELEV },
  { "cache", required_argument, NULL, OPT_CACHE },
  { "no-reference", no_argument, NULL, OPT_NOREF },
  { "with-volpack", no_argument, NULL, OPT_VOLPACK },
  { "sweep", no_argument, NULL, OPT_SWEEP },
  { "csv", required_argument, NULL, OPT_CSV },
  { "plot", required_argument, NULL, OPT_PLOT },
  { NULL, 0, NULL, 0 },
};

/* "E1,E2,..." elevations in [-90, 90]. */
static int
sw__parse_elevations(const sw_args *s, const char *list, double *elev, int *n)
{
  char buf[512];
  if (strlen(list) >= sizeof buf)
    return sw_args_error(s, "--elevations: list too long, got '%s'", list);
  strcpy(buf, list);
  *n = 0;
  char *save = NULL;
  for (char *tok = strtok_r(buf, ",", &save); tok != NULL; tok = strtok_r(NULL, ",", &save)) {
    if (*n == SW_BENCH_MAX_ELEV)
      return sw_args_error(s, "--elevations: at most 16 values, got '%s'", list);
    double e;
    if (sw_cli_double(s->cmd, "--elevations", tok, &e))
      return -1;
    if (e < -90 || e > 90)
      return sw_args_error(s, "--elevations: each must be in [-90, 90], got '%s'", list);
    elev[(*n)++] = e;
  }
  if (*n == 0)
    return sw_args_error(s, "--elevations: expected a comma-separated list, got '%s'", list);
  return 0;
}

static int
sw__bench_option(void *ctx, int id, const char *arg)
{
  sw_bench_args *a = ctx;
  long l;
  switch (id) {
  case OPT_VIEWS:
    if (sw_cli_int(a->s.cmd, "--views", arg, 1, 100000, &l)) return -1;
    a->views = (int)l;
    return 0;
  case OPT_ELEV: return sw__parse_elevations(&a->s, arg, a->elev, &a->nelev);
  case OPT_CACHE:
    if (arg[0] == '\0') return sw_args_error(&a->s, "--cache: expected a folder, got '%s'", arg);
    a->cache = arg;
    return 0;
  case OPT_NOREF: a->no_reference = 1; return 0;
  case OPT_VOLPACK: a->with_volpack = 1; return 0;
  case OPT_SWEEP: a->sweep = 1; return 0;
  case OPT_CSV: a->csv = arg; return 0;
  case OPT_PLOT:
    if (!sw_file_has_ext(arg, ".png") && !sw_file_has_ext(arg, ".svg"))
      return sw_args_error(&a->s, "--plot: expected a .png or .svg path, got '%s'", arg);
    a->plot = arg;
    return 0;
  default: return -1;
  }
}

static int
sw__parse(int argc, char **argv, sw_bench_args *a)
{
  memset(a, 0, sizeof *a);
  sw_args *s = &a->s;
  sw_args_init(s, "bench");
  s->supersample = 1.0;
  s->substeps = 1;
  s->stop_alpha = SW_DEFAULT_STOP_ALPHA;
  s->tf_bins = SW_CLASSIFY_DEFAULT_BINS;
  a->views = 12;
  /* This order crosses all three principal axes for every view count from 3
   up, on isotropic volumes and on CT whose slices are coarser than its
   pixels (cthead at 1:1:2); the summary says when an orbit misses one. */
  static const double elev_default[] = { 0, 30, 60, -30 };
  memcpy(a->elev, elev_default, sizeof elev_default);
  a->nelev = 4;
  int pr = sw_args_parse(s, sw__bench_opts, sw__bench_option, a, argc, argv);
  if (pr != 0)
    return pr;
  a->knobs = (sw_bench_knobs){ "default", s->supersample, s->substeps, s->stop_alpha,
                               s->tf_bins };
  if (s->vol.spec == NULL || (s->tf == NULL && !s->has_window))
    return sw_args_error(s, "--volume and --tf (or --window and --level) are required "
                            "(see --help)");
  if (s->mode != 0 && a->with_volpack)
    return sw_args_error(s, "--with-volpack compares the composite mode only; drop --mode");
  if (a->plot != NULL && !a->sweep)
    return sw_args_error(s, "--plot needs --sweep");
  if (a->sweep && a->no_reference)
    return sw_args_error(s, "--sweep measures error, so it needs the reference "
                            "(drop --no-reference)");
#ifndef SW_WITH_VOLPACK
  if (a->with_volpack)
    return sw_args_error(s, "--with-volpack: this coordinator was built without "
                            "VolPack; run `make bench-volpack` and use the binary it builds");
#endif
  if (sw_args_finish(s) != 0)
    return -1;
  if (s->cluster_on && (a->sweep || a->with_volpack || a->csv != NULL))
    return sw_args_error(s, "--workers/--hosts do not combine with --sweep, "
                            "--with-volpack or --csv");
  if (s->cluster_on) {
    if (s->cluster.method == SW_PARTITION_UNKNOWN)
      s->cluster.method = SW_PARTITION_WEIGHTED;
    if (s->threads == 0 && s->cluster.workers > 0) {
      long cores = sysconf(_SC_NPROCESSORS_ONLN);
      s->threads = cores > s->cluster.workers ? (int)(cores / s->cluster.workers) : 1;
    }
    s->cluster.threads = s->threads;
  }
  if (a->sweep) {
    if (a->csv == NULL) a->csv = "sweep.csv";
    if (a->plot == NULL) a->plot = "sweep.png";
  }
  return 0;
}

/* ---- the command ---- */

int
sw_cmd_bench(int argc, char **argv)
{
  sw_bench_args a;
  int pr = sw__parse(argc, argv, &a);
  if (pr != 0)
    return sw_args_exit(pr, sw__bench_help);

  int status = SW_EXIT_FAIL;
  sw_diag d = { "" };
  sw_bench_ctx c;
  memset(&c, 0, sizeof c);
  c.a = &a;
  c.n = a.views;
  c.progress = !a.s.quiet && isatty(STDERR_FILENO);
  sw_bench_run run;
  memset(&run, 0, sizeof run);
  char cache_dir[4096];
  sw_refcache rc = { NULL, 0, 0, 0.0, 0 };
  double ref_ms_median = NAN;
  int ref_threads = 0;

  double t0 = sw_now_ms();
  if (sw_args_load_volume(&a.s, &c.vol, &d) != 0)
    goto fail;
  double load_ms = sw_now_ms() - t0;
  if (sw_args_tf(&a.s, c.vol, &c.tf, &d) != 0)
    goto fail;

  /* The orbit: azimuths evenly round the circle, elevations cycling, so
   * consecutive views cross the 45-degree switches and every principal axis. */
  c.views = calloc((size_t)c.n, sizeof *c.views);
  if (c.views == NULL) {
    sw_diag_set(&d, SW_ENOMEM, "out of memory");
    goto fail;
  }
  for (int i = 0; i < c.n; i++) {
    c.views[i] = a.s.view;
    c.views[i].azimuth = 360.0 * i / c.n;
    c.views[i].elevation = a.elev[i % a.nelev];
  }

  if (!a.no_reference) {
    sw_raycast_opts rco = { a.s.ref_step, 0.0, a.s.shade, a.s.threads, a.s.mode };
    sw_refhash scene;
    sw_refkey_scene(&scene, c.vol, c.tf, &rco);
    if (a.cache != NULL)
      snprintf(cache_dir, sizeof cache_dir, "%s", a.cache);
    else
      sw_refcache_default_dir(cache_dir, sizeof cache_dir);
    rc.dir = cache_dir;
    c.refs = calloc((size_t)c.n, sizeof *c.refs);
    c.ref_ms = calloc((size_t)c.n, sizeof *c.ref_ms);
    if (c.refs == NULL || c.ref_ms == NULL) {
      sw_diag_set(&d, SW_ENOMEM, "out of memory");
      goto fail;
    }
    for (int i = 0; i < c.n; i++) {
      sw_bench_progress(&c, "reference", i, c.n);
      int cached;
      sw_refcache_meta meta = { NAN, 0 };
      if (sw_refcache_get(&rc, &scene, c.vol, c.tf, &c.views[i], &rco, &c.refs[i], &cached,
                          &meta, &d) != 0)
        goto fail;
      c.ref_ms[i] = meta.ms;
      if (meta.threads > ref_threads)
        ref_threads = meta.threads;
    }
    sw_bench_progress_end(&c);
    sw_bench_spread s;
    if (sw_bench_spread_of(c.ref_ms, c.n, &s) == 0)
      ref_ms_median = s.median;
  }

#ifdef SW_WITH_VOLPACK
  if (a.with_volpack) {
    if (sw_orient_rotated(c.vol)) {
      sw_diag_set(&d, SW_EUNSUPPORTED, "--with-volpack: VolPack sees the volume's index frame "
                  "only; drop --orientation/--up, or use a volume without a patient frame");
      goto fail;
    }
    if (sw_vp_create(&c.vp, c.vol, c.tf, a.s.shade, &d) != 0)
      goto fail;
    c.have_vp = 1;
    c.vp_preprocess_ms = sw_vp_preprocess_ms(c.vp);
    c.vp_preprocess_cpu_ms = sw_vp_preprocess_cpu_ms(c.vp);
    c.vp_bytes = sw_vp_encoding_bytes(c.vp);
  }
#endif

  if (a.s.cluster_on) {
    if (sw_bench_cluster_run(&c, &rc, load_ms, &d) != 0)
      goto fail;
  } else if (a.sweep) {
    if (sw_bench_sweep_run(&c, &rc, ref_ms_median, &d) != 0)
      goto fail;
  } else {
    int err = sw_bench_time_orbit(&c, &a.knobs, c.have_vp, "frame", &run, &d);
    sw_bench_progress_end(&c);
    if (err)
      goto fail;
    if (a.s.json)
      sw_bench_report_json(&c, &run, &rc, load_ms, ref_ms_median);
    else
      sw_bench_report_table(&c, &run, &rc, load_ms, ref_ms_median, ref_threads);
    if (a.csv != NULL && sw_bench_report_csv(&c, &run, a.csv, &d) != 0)
      goto fail;
  }
  status = SW_EXIT_OK;
  goto done;

fail:
  sw_bench_progress_end(&c);
  fprintf(stderr, "coordinator bench: %s\n", d.msg[0] ? d.msg : "failed");
done:
  fflush(stdout);
  free(run.frames);
  if (c.refs != NULL)
    for (int i = 0; i < c.n; i++)
      sw_image_free(c.refs[i]);
  free(c.refs);
  free(c.ref_ms);
  free(c.views);
#ifdef SW_WITH_VOLPACK
  sw_vp_free(c.vp);
#endif
  sw_tf_free(c.tf);
  sw_volume_free(c.vol);
  return status;
}
