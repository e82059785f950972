/* cmd_bench.c: `coordinator bench`, speed against error on an orbit.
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
 */
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "cli.h"
#include "cluster.h"
#include "commands.h"
#include "refcache.h"
#include "sw_image.h"
#include "sw_now.h"
#include "sw_raycast.h"
#include "sw_partition.h"
#include "sw_renderer.h"
#include "sw_tf.h"
#include "sw_volume.h"
#ifdef SW_WITH_VOLPACK
#include "sw_volpack.h"
#endif

#define SW__MAX_ELEV 16
#define SW__MAX_SETTINGS 32
/* Where the exact reference sits on the sweep plot's PSNR axis, at least. */
#define SW__REF_PLOT_DB 60.0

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
  "  --remote-worker P   the worker on the hosts, default " SW_CLUSTER_DEFAULT_REMOTE_WORKER "\n"
  "  --slow-worker I:F   local worker I renders F times slower (heterogeneous tests)\n"
  "  --respawn           start a lost local worker again (long runs, soak tests)\n"
  "  --heartbeat-ms MS   coordinator heartbeat period, default 100\n"
  "  (--threads K is then each worker's threads, default cores / N)\n"
  "Output:\n"
  "  --json              one JSON object per frame and a summary object on stdout\n"
  "  --quiet             no progress or notes on stderr\n"
  "\n"
  "Exit status: 0 success, 1 failure, 2 usage error.\n";

enum {
  OPT_VOLUME = 256, OPT_TF, OPT_SIZE, OPT_ZOOM, OPT_VIEWS, OPT_ELEV, OPT_SHADE,
  OPT_DIMS, OPT_TYPE, OPT_SPACING, OPT_ENDIAN, OPT_MAXVOX, OPT_THREADS, OPT_SUPER,
  OPT_SUBSTEPS, OPT_STOP, OPT_BINS, OPT_REFSTEP, OPT_CACHE, OPT_NOREF, OPT_VOLPACK,
  OPT_SWEEP, OPT_CSV, OPT_PLOT, OPT_JSON, OPT_QUIET, OPT_WORKERS, OPT_HOSTS, OPT_PARTITION,
  OPT_LISTEN, OPT_WORKER_PATH, OPT_REMOTE_WORKER, OPT_SLOW_WORKER, OPT_RESPAWN, OPT_HEARTBEAT, OPT_HELP
};

static const struct option sw__bench_opts[] = {
  { "volume", required_argument, NULL, OPT_VOLUME },
  { "tf", required_argument, NULL, OPT_TF },
  { "size", required_argument, NULL, OPT_SIZE },
  { "zoom", required_argument, NULL, OPT_ZOOM },
  { "views", required_argument, NULL, OPT_VIEWS },
  { "elevations", required_argument, NULL, OPT_ELEV },
  { "shade", no_argument, NULL, OPT_SHADE },
  { "dims", required_argument, NULL, OPT_DIMS },
  { "type", required_argument, NULL, OPT_TYPE },
  { "spacing", required_argument, NULL, OPT_SPACING },
  { "endian", required_argument, NULL, OPT_ENDIAN },
  { "max-voxels", required_argument, NULL, OPT_MAXVOX },
  { "threads", required_argument, NULL, OPT_THREADS },
  { "supersample", required_argument, NULL, OPT_SUPER },
  { "substeps", required_argument, NULL, OPT_SUBSTEPS },
  { "stop-alpha", required_argument, NULL, OPT_STOP },
  { "tf-bins", required_argument, NULL, OPT_BINS },
  { "ref-step", required_argument, NULL, OPT_REFSTEP },
  { "cache", required_argument, NULL, OPT_CACHE },
  { "no-reference", no_argument, NULL, OPT_NOREF },
  { "with-volpack", no_argument, NULL, OPT_VOLPACK },
  { "sweep", no_argument, NULL, OPT_SWEEP },
  { "csv", required_argument, NULL, OPT_CSV },
  { "plot", required_argument, NULL, OPT_PLOT },
  { "json", no_argument, NULL, OPT_JSON },
  { "quiet", no_argument, NULL, OPT_QUIET },
  { "workers", required_argument, NULL, OPT_WORKERS },
  { "hosts", required_argument, NULL, OPT_HOSTS },
  { "partition", required_argument, NULL, OPT_PARTITION },
  { "listen", required_argument, NULL, OPT_LISTEN },
  { "worker-path", required_argument, NULL, OPT_WORKER_PATH },
  { "remote-worker", required_argument, NULL, OPT_REMOTE_WORKER },
  { "slow-worker", required_argument, NULL, OPT_SLOW_WORKER },
  { "respawn", no_argument, NULL, OPT_RESPAWN },
  { "heartbeat-ms", required_argument, NULL, OPT_HEARTBEAT },
  { "help", no_argument, NULL, OPT_HELP },
  { NULL, 0, NULL, 0 },
};

/* One point of the renderer's quality settings. */
typedef struct sw__knobs {
  char name[48];
  double supersample;
  int substeps;
  double stop_alpha;
  long tf_bins;
} sw__knobs;

typedef struct {
  sw_cli_volume vol;
  const char *tf, *cache, *csv, *plot;
  sw_view view;
  int views, shade, threads, json, quiet, with_volpack, sweep, no_reference;
  double elev[SW__MAX_ELEV];
  int nelev;
  sw__knobs knobs;
  double ref_step;
  sw_cluster_opts cluster;
  int cluster_on, have_partition;
} sw__bench_args;

static int
sw__usage_error(const char *fmt, const char *arg)
{
  fputs("coordinator bench: ", stderr);
  fprintf(stderr, fmt, arg);
  fputc('\n', stderr);
  return -1;
}

/* "E1,E2,..." elevations in [-90, 90]. */
static int
sw__parse_elevations(const char *s, double *elev, int *n)
{
  char buf[512];
  if (strlen(s) >= sizeof buf)
    return sw__usage_error("--elevations: list too long, got '%s'", s);
  strcpy(buf, s);
  *n = 0;
  char *save = NULL;
  for (char *tok = strtok_r(buf, ",", &save); tok != NULL; tok = strtok_r(NULL, ",", &save)) {
    if (*n == SW__MAX_ELEV)
      return sw__usage_error("--elevations: at most 16 values, got '%s'", s);
    double e;
    if (sw_cli_double("bench", "--elevations", tok, &e))
      return -1;
    if (e < -90 || e > 90)
      return sw__usage_error("--elevations: each must be in [-90, 90], got '%s'", s);
    elev[(*n)++] = e;
  }
  if (*n == 0)
    return sw__usage_error("--elevations: expected a comma-separated list, got '%s'", s);
  return 0;
}

static int
sw__has_ext(const char *path, const char *ext)
{
  size_t n = strlen(path), e = strlen(ext);
  return n > e && strcmp(path + n - e, ext) == 0;
}

static int
sw__parse(int argc, char **argv, sw__bench_args *a)
{
  const char *cmd = "bench";
  memset(a, 0, sizeof *a);
  a->view = (sw_view){ 0.0, 0.0, 256, 256, 1.0 };
  a->views = 12;
  /* This order crosses all three principal axes for every view count from 3
   up, on isotropic volumes and on CT whose slices are coarser than its
   pixels (cthead at 1:1:2); the summary says when an orbit misses one. */
  static const double elev_default[] = { 0, 30, 60, -30 };
  memcpy(a->elev, elev_default, sizeof elev_default);
  a->nelev = 4;
  a->knobs = (sw__knobs){ "default", 1.0, 1, SW_DEFAULT_STOP_ALPHA, SW_CLASSIFY_DEFAULT_BINS };
  optind = 1;
  opterr = 0;
  int c;
  long l;
  int idx = 0;
  while ((c = getopt_long(argc, argv, "h", sw__bench_opts, &idx)) != -1) {
    const char *arg = optarg;
    switch (c) {
    case OPT_VOLUME: a->vol.spec = arg; break;
    case OPT_TF: a->tf = arg; break;
    case OPT_SIZE:
      if (sw_cli_size2(cmd, "--size", arg, &a->view.width, &a->view.height)) return -1;
      break;
    case OPT_ZOOM:
      if (sw_cli_zoom(cmd, "--zoom", arg, &a->view.zoom)) return -1;
      break;
    case OPT_VIEWS: if (sw_cli_int(cmd, "--views", arg, 1, 100000, &l)) return -1; a->views = (int)l; break;
    case OPT_ELEV: if (sw__parse_elevations(arg, a->elev, &a->nelev)) return -1; break;
    case OPT_SHADE: a->shade = 1; break;
    case OPT_DIMS: case OPT_TYPE: case OPT_SPACING: case OPT_ENDIAN: case OPT_MAXVOX: {
      const char *name = sw__bench_opts[c - OPT_VOLUME].name;
      if (sw_cli_volume_option(cmd, &a->vol, name, arg) < 0) return -1;
      break;
    }
    case OPT_THREADS: if (sw_cli_int(cmd, "--threads", arg, 1, 64, &l)) return -1; a->threads = (int)l; break;
    case OPT_SUPER:
      if (sw_cli_double(cmd, "--supersample", arg, &a->knobs.supersample)) return -1;
      if (!(a->knobs.supersample >= 1 && a->knobs.supersample <= 8))
        return sw__usage_error("--supersample: must be in [1, 8], got '%s'", arg);
      break;
    case OPT_SUBSTEPS: if (sw_cli_int(cmd, "--substeps", arg, 1, 16, &l)) return -1; a->knobs.substeps = (int)l; break;
    case OPT_STOP:
      if (sw_cli_double(cmd, "--stop-alpha", arg, &a->knobs.stop_alpha)) return -1;
      if (!(a->knobs.stop_alpha > 0 && a->knobs.stop_alpha <= 1))
        return sw__usage_error("--stop-alpha: must be in (0, 1], got '%s'", arg);
      break;
    case OPT_BINS:
      if (sw_cli_int(cmd, "--tf-bins", arg, 2, SW_CLASSIFY_MAX_BINS, &a->knobs.tf_bins)) return -1;
      break;
    case OPT_REFSTEP:
      if (sw_cli_double(cmd, "--ref-step", arg, &a->ref_step)) return -1;
      if (!(a->ref_step > 0)) return sw__usage_error("--ref-step: must be positive, got '%s'", arg);
      break;
    case OPT_CACHE:
      if (arg[0] == '\0') return sw__usage_error("--cache: expected a folder, got '%s'", arg);
      a->cache = arg;
      break;
    case OPT_NOREF: a->no_reference = 1; break;
    case OPT_VOLPACK: a->with_volpack = 1; break;
    case OPT_SWEEP: a->sweep = 1; break;
    case OPT_CSV: a->csv = arg; break;
    case OPT_PLOT:
      if (!sw__has_ext(arg, ".png") && !sw__has_ext(arg, ".svg"))
        return sw__usage_error("--plot: expected a .png or .svg path, got '%s'", arg);
      a->plot = arg;
      break;
    case OPT_JSON: a->json = 1; break;
    case OPT_QUIET: a->quiet = 1; break;
    case OPT_WORKERS: case OPT_HOSTS: case OPT_PARTITION: case OPT_LISTEN:
    case OPT_WORKER_PATH: case OPT_REMOTE_WORKER: case OPT_RESPAWN: case OPT_HEARTBEAT:
    case OPT_SLOW_WORKER:
      if (sw_cluster_cli_option(cmd, &a->cluster, &a->have_partition, sw__bench_opts[idx].name, arg) < 0)
        return -1;
      break;
    case OPT_HELP: case 'h': return 1;
    default:
      if (optopt != 0 || c == '?') {
        const char *bad = argv[optind - 1];
        fprintf(stderr, "coordinator bench: unknown or incomplete option '%s' (see --help)\n", bad);
      }
      return -1;
    }
  }
  if (optind < argc) {
    fprintf(stderr, "coordinator bench: unexpected argument '%s' (see --help)\n", argv[optind]);
    return -1;
  }
  if (a->vol.spec == NULL || a->tf == NULL) {
    fprintf(stderr, "coordinator bench: --volume and --tf are required (see --help)\n");
    return -1;
  }
  if (a->plot != NULL && !a->sweep) {
    fprintf(stderr, "coordinator bench: --plot needs --sweep\n");
    return -1;
  }
  if (a->sweep && a->no_reference) {
    fprintf(stderr, "coordinator bench: --sweep measures error, so it needs the reference "
                    "(drop --no-reference)\n");
    return -1;
  }
#ifndef SW_WITH_VOLPACK
  if (a->with_volpack) {
    fprintf(stderr, "coordinator bench: --with-volpack: this coordinator was built without "
                    "VolPack; run `make bench-volpack` and use the binary it builds\n");
    return -1;
  }
#endif
  if (sw_cluster_cli_check(cmd, &a->cluster, a->have_partition) != 0)
    return -1;
  a->cluster_on = a->cluster.workers > 0 || a->cluster.hosts_file != NULL;
  if (a->cluster_on && (a->sweep || a->with_volpack || a->csv != NULL)) {
    fprintf(stderr, "coordinator bench: --workers/--hosts do not combine with --sweep, "
                    "--with-volpack or --csv\n");
    return -1;
  }
  if (a->cluster_on) {
    if (a->cluster.method == SW_PARTITION_UNKNOWN)
      a->cluster.method = SW_PARTITION_WEIGHTED;
    if (a->threads == 0 && a->cluster.workers > 0) {
      long cores = sysconf(_SC_NPROCESSORS_ONLN);
      a->threads = cores > a->cluster.workers ? (int)(cores / a->cluster.workers) : 1;
    }
    a->cluster.threads = a->threads;
    a->cluster.quiet = a->quiet;
  }
  if (a->sweep) {
    if (a->csv == NULL) a->csv = "sweep.csv";
    if (a->plot == NULL) a->plot = "sweep.png";
  }
  if (a->vol.have_raw && a->vol.opts.raw_type == SW_TYPE_UNKNOWN)
    a->vol.opts.raw_type = SW_TYPE_UINT8;
  return 0;
}

/* ---- statistics and output helpers ---- */

static int
sw__cmp_double(const void *pa, const void *pb)
{
  double a = *(const double *)pa, b = *(const double *)pb;
  return a < b ? -1 : a > b ? 1 : 0;
}

typedef struct sw__spread {
  double min, median, max;
} sw__spread;

/* Min, median and max of v[0..n) (n >= 1), through a sorted copy. */
static int
sw__stats(const double *v, int n, sw__spread *s)
{
  double *t = malloc((size_t)n * sizeof *t);
  if (t == NULL)
    return SW_ENOMEM;
  memcpy(t, v, (size_t)n * sizeof *t);
  qsort(t, (size_t)n, sizeof *t, sw__cmp_double);
  s->min = t[0];
  s->max = t[n - 1];
  s->median = n % 2 ? t[n / 2] : 0.5 * (t[n / 2 - 1] + t[n / 2]);
  free(t);
  return 0;
}

static void
sw__json_str(FILE *f, const char *s)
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

/* ,"key":v with JSON's null for infinities (an exact match has infinite PSNR). */
static void
sw__json_num(FILE *f, const char *key, double v, const char *fmt)
{
  fprintf(f, ",\"%s\":", key);
  if (isfinite(v))
    fprintf(f, fmt, v);
  else
    fputs("null", f);
}

static double
sw__peak_rss_bytes(void)
{
  struct rusage ru;
  if (getrusage(RUSAGE_SELF, &ru) != 0)
    return 0.0;
  return (double)ru.ru_maxrss * 1024.0;   /* Linux reports KiB */
}

/* Resident memory now (not the peak): flat over a long run, or a leak. */
static double
sw__rss_bytes(void)
{
  FILE *f = fopen("/proc/self/statm", "r");
  long pages = 0, resident = 0;
  if (f == NULL)
    return 0.0;
  int n = fscanf(f, "%ld %ld", &pages, &resident);
  fclose(f);
  return n == 2 ? (double)resident * (double)sysconf(_SC_PAGESIZE) : 0.0;
}

static double
sw__mib(double bytes)
{
  return bytes / 1048576.0;
}

/* ---- running an orbit ---- */

typedef struct sw__frame {
  sw_view view;
  int axis;
  double ms;
  sw_composite_stats comp;
  sw_image_error err;
  double vp_ms;
  sw_image_error vp_err;
} sw__frame;

typedef struct sw__run {
  sw__knobs knobs;
  int status;               /* 0, or SW_EUNSUPPORTED when the setting was skipped */
  int threads;
  double preprocess_ms;     /* wall: renderer creation and the encodings */
  double classify_ms, encode_ms[3];
  size_t encode_bytes[3];
  int lazy_axes;            /* encodings built during timed frames (should be 0) */
  sw__frame *frames;
  /* Summaries over the frames. */
  sw__spread ms, psnr, maxdiff, vp_ms, vp_psnr, vp_maxdiff;
  double samples_per_s, run_pixels_per_s, ert_skipped;
  int per_axis[3];
} sw__run;

typedef struct sw__ctx {
  const sw__bench_args *a;
  sw_volume *vol;
  sw_tf *tf;
  int n;                    /* views */
  sw_view *views;
  sw_image **refs;          /* n, or NULL with --no-reference */
  double *ref_ms;           /* n recorded reference times */
  int progress;
#ifdef SW_WITH_VOLPACK
  sw_vp *vp;
#endif
  int have_vp;
  double vp_preprocess_ms;
  size_t vp_bytes;
} sw__ctx;

static void
sw__progress(const sw__ctx *c, const char *what, int i, int n)
{
  if (c->progress)
    fprintf(stderr, "\rbench: %s %d/%d   ", what, i, n);
}

static void
sw__progress_end(const sw__ctx *c)
{
  if (c->progress)
    fputs("\r                                                              \r", stderr);
}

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
sw__vp_frame(sw__ctx *c, const sw_view *v, sw_image **img, double *ms, sw_diag *d)
{
  sw_image_free(*img);
  *img = NULL;
  double t0 = sw_now_ms();
  int err = sw_vp_render(c->vp, v, img, d);
  *ms = sw_now_ms() - t0;
  return err;
}
#endif

static void
sw__summarise(const sw__ctx *c, sw__run *run)
{
  int n = c->n;
  double *v = malloc((size_t)n * 6 * sizeof *v);
  if (v == NULL)
    return;
  double samples = 0, run_px = 0, secs = 0;
  for (int i = 0; i < n; i++) {
    const sw__frame *f = &run->frames[i];
    v[i] = f->ms;
    v[n + i] = f->err.psnr;
    v[2 * n + i] = f->err.maxdiff;
    v[3 * n + i] = f->vp_ms;
    v[4 * n + i] = f->vp_err.psnr;
    v[5 * n + i] = f->vp_err.maxdiff;
    samples += (double)f->comp.samples;
    run_px += (double)f->comp.run_pixels;
    secs += f->ms * 1e-3;
    if (f->axis >= 0 && f->axis < 3)
      run->per_axis[f->axis]++;
  }
  sw__stats(v, n, &run->ms);
  sw__stats(v + n, n, &run->psnr);
  sw__stats(v + 2 * n, n, &run->maxdiff);
  sw__stats(v + 3 * n, n, &run->vp_ms);
  sw__stats(v + 4 * n, n, &run->vp_psnr);
  sw__stats(v + 5 * n, n, &run->vp_maxdiff);
  free(v);
  run->samples_per_s = secs > 0 ? samples / secs : 0;
  run->run_pixels_per_s = secs > 0 ? run_px / secs : 0;
  run->ert_skipped = run_px > 0 ? 1.0 - samples / run_px : 0.0;
}

/* Renders the orbit with one setting: creation and every axis the orbit
 * needs first (preprocessing), one warm-up frame, then the timed frames,
 * alternating with VolPack when with_vp is set. */
static int
sw__run_orbit(sw__ctx *c, const sw__knobs *k, int with_vp, const char *label,
              sw__run *run, sw_diag *d)
{
  const sw__bench_args *a = c->a;
  sw_renderer *r = NULL;
  sw_image *img = NULL, *vimg = NULL;
  int err;
  memset(run, 0, sizeof *run);
  run->knobs = *k;
  run->frames = calloc((size_t)c->n, sizeof *run->frames);
  if (run->frames == NULL)
    return sw_diag_set(d, SW_ENOMEM, "out of memory");

  sw_render_opts ro = {
    .shade = a->shade, .stop_alpha = k->stop_alpha, .tf_bins = (size_t)k->tf_bins,
    .threads = a->threads, .supersample = k->supersample, .substeps = k->substeps,
  };
  double t0 = sw_now_ms();
  if ((err = sw_renderer_create(&r, c->vol, c->tf, &ro, d)) != 0)
    goto done;
  int need[3] = { 0, 0, 0 };
  for (int i = 0; i < c->n; i++) {
    sw_camera cam;
    sw_factor f;
    if ((err = sw_camera_setup(&cam, &c->views[i], c->vol->dims, c->vol->spacing, d)) != 0)
      goto done;
    if ((err = sw_factor_view(&f, &cam, c->vol->dims, c->vol->spacing, k->supersample, d)) != 0)
      goto done;
    need[f.axis] = 1;
  }
  for (int ax = 0; ax < 3; ax++)
    if (need[ax] && (err = sw_renderer_prepare_axis(r, ax, d)) != 0)
      goto done;
  run->preprocess_ms = sw_now_ms() - t0;
  run->threads = sw_renderer_threads(r);
  const sw_render_stats *st = sw_renderer_stats(r);
  run->classify_ms = st->classify_ms;
  for (int ax = 0; ax < 3; ax++) {
    run->encode_ms[ax] = st->encode_ms[ax];
    run->encode_bytes[ax] = st->encode_bytes[ax];
  }

  sw__progress(c, label, 0, c->n);
  if ((err = sw_renderer_render(r, &c->views[0], &img, d)) != 0)
    goto done;
#ifdef SW_WITH_VOLPACK
  double vms;
  if (with_vp && (err = sw__vp_frame(c, &c->views[0], &vimg, &vms, d)) != 0)
    goto done;
#else
  (void)with_vp;
#endif
  for (int i = 0; i < c->n; i++) {
    sw__frame *fr = &run->frames[i];
    fr->view = c->views[i];
    double f0 = sw_now_ms();
    if ((err = sw_renderer_render(r, &c->views[i], &img, d)) != 0)
      goto done;
    fr->ms = sw_now_ms() - f0;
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
    if (c->refs != NULL && (err = sw_image_compare(img, c->refs[i], &fr->err, d)) != 0)
      goto done;
#ifdef SW_WITH_VOLPACK
    if (with_vp) {
      if ((err = sw__vp_frame(c, &c->views[i], &vimg, &fr->vp_ms, d)) != 0)
        goto done;
      if (c->refs != NULL && (err = sw_image_compare(vimg, c->refs[i], &fr->vp_err, d)) != 0)
        goto done;
    }
#endif
    sw__progress(c, label, i + 1, c->n);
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

/* ---- the report of one orbit ---- */

static void
sw__print_json(const sw__ctx *c, const sw__run *run, const sw_refcache *rc, double load_ms,
               double ref_ms_median)
{
  const sw__bench_args *a = c->a;
  for (int i = 0; i < c->n; i++) {
    const sw__frame *f = &run->frames[i];
    double secs = f->ms * 1e-3;
    printf("{\"type\":\"frame\",\"view\":%d,\"azimuth\":%.6g,\"elevation\":%.6g,"
           "\"width\":%d,\"height\":%d,\"axis\":%d,\"ms\":%.3f,"
           "\"run_pixels\":%llu,\"samples\":%llu,\"composited\":%llu",
           i, f->view.azimuth, f->view.elevation, f->view.width, f->view.height, f->axis,
           f->ms, (unsigned long long)f->comp.run_pixels,
           (unsigned long long)f->comp.samples, (unsigned long long)f->comp.composited);
    sw__json_num(stdout, "samples_per_s", secs > 0 ? (double)f->comp.samples / secs : NAN, "%.6g");
    sw__json_num(stdout, "run_pixels_per_s",
                 secs > 0 ? (double)f->comp.run_pixels / secs : NAN, "%.6g");
    sw__json_num(stdout, "ert_skipped",
                 f->comp.run_pixels ? 1.0 - (double)f->comp.samples / (double)f->comp.run_pixels
                                    : 0.0, "%.6f");
    if (c->refs != NULL) {
      sw__json_num(stdout, "psnr", f->err.psnr, "%.4f");
      sw__json_num(stdout, "rmse", f->err.rmse, "%.6g");
      sw__json_num(stdout, "maxdiff", f->err.maxdiff, "%.6g");
    }
    if (c->have_vp) {
      sw__json_num(stdout, "vp_ms", f->vp_ms, "%.3f");
      sw__json_num(stdout, "ratio_ms", f->ms / f->vp_ms, "%.4f");
      if (c->refs != NULL) {
        sw__json_num(stdout, "vp_psnr", f->vp_err.psnr, "%.4f");
        sw__json_num(stdout, "vp_maxdiff", f->vp_err.maxdiff, "%.6g");
      }
    }
    printf("}\n");
  }
  printf("{\"type\":\"summary\",\"volume\":");
  sw__json_str(stdout, a->vol.spec);
  printf(",\"dims\":[%zu,%zu,%zu],\"scalar\":\"%s\",\"spacing\":[%.6g,%.6g,%.6g],\"tf\":",
         c->vol->dims[0], c->vol->dims[1], c->vol->dims[2], sw_scalar_name(c->vol->type),
         c->vol->spacing[0], c->vol->spacing[1], c->vol->spacing[2]);
  sw__json_str(stdout, a->tf);
  printf(",\"channels\":%d,\"width\":%d,\"height\":%d,\"zoom\":%.6g,\"views\":%d,"
         "\"threads\":%d,\"shade\":%s,\"supersample\":%.6g,\"substeps\":%d,"
         "\"stop_alpha\":%.6g,\"tf_bins\":%ld,\"load_ms\":%.3f,\"classify_ms\":%.3f,"
         "\"encode_ms\":[%.3f,%.3f,%.3f],\"encode_bytes\":[%zu,%zu,%zu],\"preprocess_ms\":%.3f,"
         "\"frames_per_axis\":[%d,%d,%d],\"ms_min\":%.3f,\"ms_median\":%.3f,\"ms_max\":%.3f",
         c->tf->channels, a->view.width, a->view.height, a->view.zoom, c->n, run->threads,
         a->shade ? "true" : "false", run->knobs.supersample, run->knobs.substeps,
         run->knobs.stop_alpha, run->knobs.tf_bins, load_ms, run->classify_ms,
         run->encode_ms[0], run->encode_ms[1], run->encode_ms[2], run->encode_bytes[0],
         run->encode_bytes[1], run->encode_bytes[2], run->preprocess_ms, run->per_axis[0],
         run->per_axis[1], run->per_axis[2], run->ms.min, run->ms.median, run->ms.max);
  printf(",\"samples_per_s\":%.6g,\"run_pixels_per_s\":%.6g,\"ert_skipped\":%.6f,"
         "\"peak_rss_bytes\":%.0f",
         run->samples_per_s, run->run_pixels_per_s, run->ert_skipped, sw__peak_rss_bytes());
  if (c->refs != NULL) {
    sw__json_num(stdout, "psnr_min", run->psnr.min, "%.4f");
    sw__json_num(stdout, "psnr_median", run->psnr.median, "%.4f");
    sw__json_num(stdout, "psnr_max", run->psnr.max, "%.4f");
    sw__json_num(stdout, "maxdiff_median", run->maxdiff.median, "%.6g");
    sw__json_num(stdout, "maxdiff_max", run->maxdiff.max, "%.6g");
    printf(",\"ref_cached\":%d,\"ref_computed\":%d,\"ref_compute_s\":%.3f",
           rc->cached, rc->computed, rc->compute_ms * 1e-3);
    sw__json_num(stdout, "ref_ms_median", ref_ms_median, "%.3f");
  }
  if (c->have_vp) {
    printf(",\"vp_preprocess_ms\":%.3f,\"vp_encoding_bytes\":%zu,\"vp_ms_min\":%.3f,"
           "\"vp_ms_median\":%.3f,\"vp_ms_max\":%.3f",
           c->vp_preprocess_ms, c->vp_bytes, run->vp_ms.min, run->vp_ms.median, run->vp_ms.max);
    sw__json_num(stdout, "ratio_ms_median", run->ms.median / run->vp_ms.median, "%.4f");
    sw__json_num(stdout, "ratio_preprocess", run->preprocess_ms / c->vp_preprocess_ms, "%.4f");
    if (c->refs != NULL) {
      sw__json_num(stdout, "vp_psnr_min", run->vp_psnr.min, "%.4f");
      sw__json_num(stdout, "vp_psnr_median", run->vp_psnr.median, "%.4f");
      sw__json_num(stdout, "vp_maxdiff_median", run->vp_maxdiff.median, "%.6g");
    }
  }
  printf("}\n");
}

static void
sw__fmt_db(char *buf, size_t len, double db)
{
  if (isnan(db))
    snprintf(buf, len, "-");
  else if (isinf(db))
    snprintf(buf, len, "inf");
  else
    snprintf(buf, len, "%.2f", db);
}

static void
sw__print_table(const sw__ctx *c, const sw__run *run, const sw_refcache *rc, double load_ms,
                double ref_ms_median, int ref_threads)
{
  const sw__bench_args *a = c->a;
  char db[32], db2[32];
  printf("bench: %s, %zux%zux%zu %s, spacing %g:%g:%g; tf %s (%s)%s\n", a->vol.spec,
         c->vol->dims[0], c->vol->dims[1], c->vol->dims[2], sw_scalar_name(c->vol->type),
         c->vol->spacing[0], c->vol->spacing[1], c->vol->spacing[2], a->tf,
         c->tf->channels == 1 ? "gray" : "rgb", a->shade ? ", shaded" : "");
  printf("       %dx%d, %d views, %d thread%s; supersample %g, substeps %d, stop alpha %g, "
         "tf bins %ld; loaded in %.0f ms\n",
         a->view.width, a->view.height, c->n, run->threads, run->threads == 1 ? "" : "s",
         run->knobs.supersample, run->knobs.substeps, run->knobs.stop_alpha,
         run->knobs.tf_bins, load_ms);
  printf("\n view  azimuth  elev  axis      ms   Msamples/s  ERT skip   PSNR dB  max err");
  if (c->have_vp)
    printf("   VolPack ms  ratio  VP PSNR  VP max");
  printf("\n");
  for (int i = 0; i < c->n; i++) {
    const sw__frame *f = &run->frames[i];
    double skip = f->comp.run_pixels ? 1.0 - (double)f->comp.samples / (double)f->comp.run_pixels : 0.0;
    sw__fmt_db(db, sizeof db, f->err.psnr);
    printf("%5d  %7.1f %5.1f     %c %7.2f %12.1f %8.1f%% %9s", i, f->view.azimuth,
           f->view.elevation, f->axis >= 0 && f->axis < 3 ? "xyz"[f->axis] : '?', f->ms,
           f->ms > 0 ? (double)f->comp.samples / (f->ms * 1e3) : 0.0, 100.0 * skip, db);
    if (isnan(f->err.maxdiff))
      printf("  %7s", "-");
    else
      printf("  %7.3f", f->err.maxdiff);
    if (c->have_vp) {
      sw__fmt_db(db2, sizeof db2, f->vp_err.psnr);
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
  double total = 0;
  printf("memory:         peak RSS %.1f MiB; encodings", sw__mib(sw__peak_rss_bytes()));
  for (int ax = 0; ax < 3; ax++) {
    total += (double)run->encode_bytes[ax];
    if (run->encode_bytes[ax])
      printf(" %c %.1f MiB", "xyz"[ax], sw__mib((double)run->encode_bytes[ax]));
    else
      printf(" %c -", "xyz"[ax]);
    printf(ax < 2 ? "," : "");
  }
  printf(" (total %.1f MiB)\n", sw__mib(total));
  if (c->refs != NULL) {
    sw__fmt_db(db, sizeof db, run->psnr.min);
    sw__fmt_db(db2, sizeof db2, run->psnr.median);
    printf("error:          PSNR min %s  median %s", db, db2);
    sw__fmt_db(db, sizeof db, run->psnr.max);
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
      sw__fmt_db(db, sizeof db, run->vp_psnr.min);
      sw__fmt_db(db2, sizeof db2, run->vp_psnr.median);
      printf("                PSNR min %s  median %s dB; largest error median %.3f\n", db, db2,
             run->vp_maxdiff.median);
    }
    printf("ours/VolPack:   frame median %.3fx, preprocessing %.3fx\n",
           run->ms.median / run->vp_ms.median, run->preprocess_ms / c->vp_preprocess_ms);
  }
  if (run->lazy_axes)
    printf("note: %d encoding(s) were built during timed frames\n", run->lazy_axes);
  for (int ax = 0; ax < 3; ax++)
    if (run->per_axis[ax] == 0)
      printf("note: no view of this orbit has principal axis %c; change --views or "
             "--elevations to cover it\n", "xyz"[ax]);
}

static int
sw__write_frames_csv(const sw__ctx *c, const sw__run *run, const char *path, sw_diag *d)
{
  FILE *f = fopen(path, "w");
  if (f == NULL)
    return sw_diag_set(d, SW_EIO, "cannot write %s", path);
  fprintf(f, "view,azimuth,elevation,axis,ms,run_pixels,samples,psnr,maxdiff,vp_ms,vp_psnr,vp_maxdiff\n");
  for (int i = 0; i < c->n; i++) {
    const sw__frame *fr = &run->frames[i];
    fprintf(f, "%d,%.6g,%.6g,%d,%.4f,%llu,%llu,%.4f,%.6g,%.4f,%.4f,%.6g\n", i,
            fr->view.azimuth, fr->view.elevation, fr->axis, fr->ms,
            (unsigned long long)fr->comp.run_pixels, (unsigned long long)fr->comp.samples,
            fr->err.psnr, fr->err.maxdiff, fr->vp_ms, fr->vp_err.psnr, fr->vp_err.maxdiff);
  }
  if (fclose(f) != 0)
    return sw_diag_set(d, SW_EIO, "cannot write %s", path);
  return 0;
}

/* ---- the sweep ---- */

typedef struct sw__point {
  double ms, psnr;
  const char *label;
} sw__point;

typedef struct sw__plot {
  const char *title;
  const sw__point *pts;     /* shear-warp settings */
  int npts;
  char lab[SW__MAX_SETTINGS][64];   /* their labels on the plot (sw__plot_labels) */
  int have_vp;
  sw__point vp;
  int have_ref;
  sw__point ref;            /* psnr is where the plot puts "exact" */
} sw__plot;

static int
sw__add_setting(sw__knobs *set, int *n, const sw__knobs *base, const char *name, double ss,
                int sub, double stop, long bins)
{
  if (*n == SW__MAX_SETTINGS)
    return 0;
  sw__knobs k = *base;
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
sw__sweep_settings(const sw__knobs *base, sw__knobs *set)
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

static void
sw__plot_range(const sw__plot *p, double *xlo, double *xhi, double *ylo, double *yhi)
{
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (int i = 0; i < p->npts + 2; i++) {
    const sw__point *q = i < p->npts ? &p->pts[i] : i == p->npts ? (p->have_vp ? &p->vp : NULL)
                                                                 : (p->have_ref ? &p->ref : NULL);
    if (q == NULL || !isfinite(q->ms) || !isfinite(q->psnr) || !(q->ms > 0))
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

/* Labels that would overprint: a point close to an earlier labelled one
 * (in plot coordinates) loses its label, and the earlier one says "(+n)".
 * The table and the CSV name every point. */
static void
sw__plot_labels(sw__plot *p)
{
  double xlo, xhi, ylo, yhi;
  sw__plot_range(p, &xlo, &xhi, &ylo, &yhi);
  double fx[SW__MAX_SETTINGS], fy[SW__MAX_SETTINGS];
  int near[SW__MAX_SETTINGS], owner[SW__MAX_SETTINGS];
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
sw__plot_svg(const sw__plot *p, const char *path, sw_diag *d)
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
    const sw__point *q = i < p->npts ? &p->pts[i] : i == p->npts ? (p->have_vp ? &p->vp : NULL)
                                                                 : (p->have_ref ? &p->ref : NULL);
    if (q == NULL || !isfinite(q->ms) || !isfinite(q->psnr) || !(q->ms > 0))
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
sw__gp_point(FILE *f, const sw__point *q, const char *label)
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
sw__plot_gnuplot(const sw__plot *p, const char *path, int quiet)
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
    if (!quiet)
      fprintf(stderr, "coordinator bench: %s %s\n", gp,
              WIFEXITED(wst) && WEXITSTATUS(wst) == 127 ? "not found" : "failed");
    return -1;
  }
  /* A gnuplot without the pngcairo terminal says so and exits 0. */
  struct stat sb;
  if (stat(path, &sb) != 0 || sb.st_size == 0) {
    if (!quiet)
      fprintf(stderr, "coordinator bench: %s wrote no %s (no pngcairo terminal?)\n", gp, path);
    return -1;
  }
  return 0;
}

/* Writes the plot to path: PNG through gnuplot, else (or for .svg) our SVG,
 * named *written. */
static int
sw__write_plot(const sw__plot *p, const char *path, int quiet, char *written, size_t len,
               sw_diag *d)
{
  snprintf(written, len, "%s", path);
  if (sw__has_ext(path, ".png")) {
    if (sw__plot_gnuplot(p, path, quiet) == 0)
      return 0;
    snprintf(written, len, "%.*s.svg", (int)(strlen(path) - 4), path);
    if (!quiet)
      fprintf(stderr, "coordinator bench: writing the plot as SVG instead: %s\n", written);
  }
  return sw__plot_svg(p, written, d);
}

static int
sw__sweep(sw__ctx *c, const sw_refcache *rc, double ref_ms_median, sw_diag *d)
{
  const sw__bench_args *a = c->a;
  sw__knobs set[SW__MAX_SETTINGS];
  int nset = sw__sweep_settings(&a->knobs, set);
  sw__run *runs = calloc((size_t)nset, sizeof *runs);
  sw__point *pts = calloc((size_t)nset, sizeof *pts);
  int err = 0, npts = 0, threads = 0;
  FILE *csv = NULL;
  if (runs == NULL || pts == NULL) {
    err = sw_diag_set(d, SW_ENOMEM, "out of memory");
    goto done;
  }
  if (!a->json)
    printf("sweep: %s, tf %s, %dx%d, %d views; reference: %d cached, %d computed (%.1f s)\n\n"
           "%-28s %5s %4s %7s %6s %9s %9s %9s %9s\n",
           a->vol.spec, a->tf, a->view.width, a->view.height, c->n, rc->cached, rc->computed,
           rc->compute_ms * 1e-3, "setting", "ss", "sub", "stop", "bins", "ms med", "PSNR med",
           "PSNR min", "max err");
  for (int s = 0; s < nset; s++) {
    char label[96];
    snprintf(label, sizeof label, "%.47s (%d/%d), frame", set[s].name, s + 1, nset);
    int vp = c->have_vp && s == 0;
    err = sw__run_orbit(c, &set[s], vp, label, &runs[s], d);
    sw__progress_end(c);
    if (err == SW_EUNSUPPORTED) {
      runs[s].status = err;
      err = 0;
      if (!a->json)
        printf("%-28s skipped: %s\n", set[s].name, d->msg);
      else
        printf("{\"type\":\"sweep\",\"setting\":\"%s\",\"status\":\"unsupported\"}\n", set[s].name);
      continue;
    }
    if (err)
      goto done;
    const sw__run *r = &runs[s];
    threads = r->threads;
    if (a->json) {
      printf("{\"type\":\"sweep\",\"setting\":\"%s\",\"status\":\"ok\",\"supersample\":%.6g,"
             "\"substeps\":%d,\"stop_alpha\":%.6g,\"tf_bins\":%ld,\"ms_median\":%.3f,"
             "\"preprocess_ms\":%.3f",
             r->knobs.name, r->knobs.supersample, r->knobs.substeps, r->knobs.stop_alpha,
             r->knobs.tf_bins, r->ms.median, r->preprocess_ms);
      sw__json_num(stdout, "psnr_median", r->psnr.median, "%.4f");
      sw__json_num(stdout, "psnr_min", r->psnr.min, "%.4f");
      sw__json_num(stdout, "maxdiff_median", r->maxdiff.median, "%.6g");
      printf("}\n");
    } else {
      char db[32], db2[32];
      sw__fmt_db(db, sizeof db, r->psnr.median);
      sw__fmt_db(db2, sizeof db2, r->psnr.min);
      printf("%-28s %5g %4d %7g %6ld %9.2f %9s %9s %9.3f\n", r->knobs.name, r->knobs.supersample,
             r->knobs.substeps, r->knobs.stop_alpha, r->knobs.tf_bins, r->ms.median, db, db2,
             r->maxdiff.median);
    }
    fflush(stdout);
    pts[npts++] = (sw__point){ r->ms.median, r->psnr.median, runs[s].knobs.name };
  }

  csv = fopen(a->csv, "w");
  if (csv == NULL) {
    err = sw_diag_set(d, SW_EIO, "cannot write %s", a->csv);
    goto done;
  }
  fprintf(csv, "renderer,setting,supersample,substeps,stop_alpha,tf_bins,threads,ms_median,"
               "psnr_median,psnr_min,maxdiff_median\n");
  for (int s = 0; s < nset; s++) {
    const sw__run *r = &runs[s];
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
  if (fclose(csv) != 0) {
    csv = NULL;
    err = sw_diag_set(d, SW_EIO, "cannot write %s", a->csv);
    goto done;
  }
  csv = NULL;

  char title[512];
  const char *base = strrchr(a->vol.spec, '/');
  snprintf(title, sizeof title, "%s, tf %s%s, %dx%d, %d views, %d thread%s: speed against error",
           base ? base + 1 : a->vol.spec, a->tf, a->shade ? " shaded" : "", a->view.width,
           a->view.height, c->n, threads, threads == 1 ? "" : "s");
  sw__plot plot = { .title = title, .pts = pts, .npts = npts };
  if (c->have_vp && runs[0].status == 0) {
    plot.have_vp = 1;
    plot.vp = (sw__point){ runs[0].vp_ms.median, runs[0].vp_psnr.median, "VolPack (1 thread)" };
  }
  if (isfinite(ref_ms_median)) {
    double top = SW__REF_PLOT_DB;
    for (int i = 0; i < npts; i++)
      if (isfinite(pts[i].psnr) && pts[i].psnr + 3 > top)
        top = ceil(pts[i].psnr + 3);
    plot.have_ref = 1;
    plot.ref = (sw__point){ ref_ms_median, top, "reference (exact)" };
  }
  sw__plot_labels(&plot);
  char written[4096];
  if ((err = sw__write_plot(&plot, a->plot, a->quiet, written, sizeof written, d)) != 0)
    goto done;
  if (a->json) {
    printf("{\"type\":\"summary\",\"settings\":%d,\"skipped\":%d,\"csv\":", nset, nset - npts);
    sw__json_str(stdout, a->csv);
    printf(",\"plot\":");
    sw__json_str(stdout, written);
    printf(",\"ref_cached\":%d,\"ref_computed\":%d", rc->cached, rc->computed);
    sw__json_num(stdout, "ref_ms_median", ref_ms_median, "%.3f");
    if (plot.have_vp) {
      sw__json_num(stdout, "vp_ms_median", plot.vp.ms, "%.3f");
      sw__json_num(stdout, "vp_psnr_median", plot.vp.psnr, "%.4f");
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
  if (csv != NULL)
    fclose(csv);
  if (runs != NULL)
    for (int s = 0; s < nset; s++)
      free(runs[s].frames);
  free(runs);
  free(pts);
  return err;
}

/* ---- the orbit on a cluster ---- */

typedef struct sw__cframe {
  sw_view view;
  int axis, identical;
  int matches;              /* identical, or for m1/m2 within their tolerance */
  int by_workers;           /* some worker rendered scanlines of it */
  double max_diff;          /* largest |cluster - serial| over the pixels */
  double serial_ms, ms;     /* ms: request to image, as the caller sees it */
  sw_image_error err;
  sw_cluster_frame_stats st;
  double rss;               /* the coordinator's resident memory after the frame */
} sw__cframe;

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

static int
sw__cmp_frames_ms(const void *pa, const void *pb)
{
  double a = *(const double *)pa, b = *(const double *)pb;
  return a < b ? -1 : a > b ? 1 : 0;
}

static double
sw__median(double *v, int n)
{
  if (n <= 0)
    return NAN;
  qsort(v, (size_t)n, sizeof *v, sw__cmp_frames_ms);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static int
sw__run_cluster(sw__ctx *c, const sw_refcache *rc, double load_ms, sw_diag *d)
{
  const sw__bench_args *a = c->a;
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
    .shade = a->shade, .stop_alpha = a->knobs.stop_alpha, .tf_bins = (size_t)a->knobs.tf_bins,
    .threads = a->threads, .supersample = a->knobs.supersample, .substeps = a->knobs.substeps,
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
  double j0 = sw_now_ms();
  if ((err = sw_cluster_create(&cl, &loop, coord, &a->cluster, d)) != 0)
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
  int partial = a->cluster.method == SW_PARTITION_M1 || a->cluster.method == SW_PARTITION_M2;
  double tol = partial ? 2.0 * (1.0 - sa) + 1e-6 : 0.0;
  int identical = 0, matching = 0, by_workers = 0, prev_axis = first.axis;
  for (int i = 0; i < n; i++) {
    sw__cframe *f = &fr[i];
    f->view = c->views[i];
    double t0 = sw_now_ms();
    if ((err = sw_renderer_render(serial, &c->views[i], &simg, d)) != 0)
      goto done;
    f->serial_ms = sw_now_ms() - t0;
    t0 = sw_now_ms();
    if ((err = sw_cluster_render(cl, &c->views[i], &cimg, &f->st, d)) != 0)
      goto done;
    f->ms = sw_now_ms() - t0;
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
    identical += f->identical;
    f->matches = same_shape && (f->identical || f->max_diff <= tol);
    matching += f->matches;
    for (int k = 0; k < f->st.nworkers && k < SW_CLUSTER_REPORT_MAX && !f->st.serial; k++)
      f->by_workers |= f->st.w[k].rows > 0;
    by_workers += f->by_workers;
    f->rss = sw__rss_bytes();
    f->err = (sw_image_error){ NAN, NAN, NAN };
    if (c->refs != NULL && (err = sw_image_compare(cimg, c->refs[i], &f->err, d)) != 0)
      goto done;
    sw__progress(c, "frame", i + 1, n);
  }
  sw__progress_end(c);

  /* Summaries. */
  for (int i = 0; i < n; i++)
    tmp[i] = fr[i].ms;
  double ms_med = sw__median(tmp, n), ms_min = tmp[0], ms_max = tmp[n - 1];
  for (int i = 0; i < n; i++)
    tmp[i] = fr[i].serial_ms;
  double serial_med = sw__median(tmp, n);
  for (int i = 0; i < n; i++)
    tmp[i] = fr[i].st.imbalance;
  double imb_med = sw__median(tmp, n), imb_max = tmp[n - 1];
  for (int i = 0; i < n; i++)
    tmp[i] = fr[i].st.merge_ms;
  double merge_med = sw__median(tmp, n);
  for (int i = 0; i < n; i++)
    tmp[i] = (double)fr[i].st.bytes_to;
  double to_med = sw__median(tmp, n);
  double to_sum = 0, from_sum = 0, share_all = 0, share_steady = 0;
  int steady = 0, serial_frames = 0, drops = first.dropped;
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
  }
  share_all /= n;
  share_steady = steady ? share_steady / steady : NAN;
  double ratio = ms_med / serial_med;
  const char *method = sw_partition_method_name(a->cluster.method);
  int nw = sw_cluster_workers(cl);

  if (a->json) {
    for (int i = 0; i < n; i++) {
      const sw__cframe *f = &fr[i];
      printf("{\"type\":\"frame\",\"view\":%d,\"azimuth\":%.6g,\"elevation\":%.6g,"
             "\"width\":%d,\"height\":%d,\"axis\":%d,\"ms\":%.3f,\"serial_ms\":%.3f,"
             "\"request_ms\":%.3f,\"plan_ms\":%.3f,\"merge_ms\":%.3f,\"warp_ms\":%.3f,"
             "\"imbalance\":%.4f,\"bytes_to\":%llu,\"bytes_from\":%llu,\"identical\":%s,"
             "\"max_diff\":%.3g,\"matches\":%s,\"dropped\":%d,\"serial_fallback\":%s,"
             "\"by_workers\":%s,\"swapped\":%s,\"rss_bytes\":%.0f",
             i, f->view.azimuth, f->view.elevation, f->view.width, f->view.height, f->axis,
             f->ms, f->serial_ms, f->st.total_ms, f->st.plan_ms, f->st.merge_ms, f->st.warp_ms,
             f->st.imbalance, (unsigned long long)f->st.bytes_to,
             (unsigned long long)f->st.bytes_from, f->identical ? "true" : "false",
             f->max_diff, f->matches ? "true" : "false", f->st.dropped,
             f->st.serial ? "true" : "false", f->by_workers ? "true" : "false",
             f->st.swapped ? "true" : "false", f->rss);
      sw__json_num(stdout, "volume_share",
                   vol_bytes[f->axis] ? (double)f->st.bytes_to / (double)vol_bytes[f->axis] : NAN,
                   "%.6f");
      if (c->refs != NULL) {
        sw__json_num(stdout, "psnr", f->err.psnr, "%.4f");
        sw__json_num(stdout, "maxdiff", f->err.maxdiff, "%.6g");
      }
      printf(",\"workers\":[");
      int nrep = f->st.nworkers < SW_CLUSTER_REPORT_MAX ? f->st.nworkers : SW_CLUSTER_REPORT_MAX;
      for (int k = 0; k < nrep; k++) {
        const sw_cluster_worker_stats *w = &f->st.w[k];
        printf("%s{\"name\":", k ? "," : "");
        sw__json_str(stdout, w->name);
        printf(",\"strips\":%d,\"rows\":%d,\"render_ms\":%.3f,\"cost\":%.0f,\"bytes_to\":%llu,"
               "\"bytes_from\":%llu,\"dropped\":%s}",
               w->strips, w->rows, w->render_ms, w->cost, (unsigned long long)w->bytes_to,
               (unsigned long long)w->bytes_from, w->dropped ? "true" : "false");
      }
      printf("]}\n");
    }
    printf("{\"type\":\"summary\",\"volume\":");
    sw__json_str(stdout, a->vol.spec);
    printf(",\"tf\":");
    sw__json_str(stdout, a->tf);
    printf(",\"width\":%d,\"height\":%d,\"views\":%d,\"shade\":%s,\"partition\":\"%s\","
           "\"workers\":%d,\"threads\":%d,\"load_ms\":%.3f,\"join_ms\":%.3f,"
           "\"ms_min\":%.3f,\"ms_median\":%.3f,\"ms_max\":%.3f,\"serial_ms_median\":%.3f,"
           "\"ratio_median\":%.4f,\"imbalance_median\":%.4f,\"imbalance_max\":%.4f,"
           "\"merge_ms_median\":%.3f,\"bytes_to_first\":%llu,\"bytes_to_median\":%.0f,"
           "\"bytes_to_mean\":%.0f,\"bytes_from_mean\":%.0f,\"volume_bytes\":[%zu,%zu,%zu],"
           "\"volume_share_mean\":%.6f",
           a->view.width, a->view.height, n, a->shade ? "true" : "false", method, nw,
           a->threads, load_ms, join_ms, ms_min, ms_med, ms_max, serial_med, ratio, imb_med,
           imb_max, merge_med, (unsigned long long)first.bytes_to, to_med, to_sum / n,
           from_sum / n, vol_bytes[0], vol_bytes[1], vol_bytes[2], share_all);
    sw__json_num(stdout, "volume_share_same_axis", share_steady, "%.6f");
    /* frame_record_bytes: what this benchmark keeps per frame for its report,
     * which the resident memory grows by over an orbit. */
    /* dropped counts every frame, the warm-up included (warmup_dropped). */
    printf(",\"frames\":%d,\"identical_frames\":%d,\"matching_frames\":%d,"
           "\"serial_fallback_frames\":%d,\"worker_frames\":%d,\"dropped\":%d,"
           "\"warmup_dropped\":%d,\"warmup_serial_fallback\":%s,\"ok\":%s,"
           "\"peak_rss_bytes\":%.0f,\"frame_record_bytes\":%zu",
           n, identical, matching, serial_frames, by_workers, drops, first.dropped,
           first.serial ? "true" : "false", matching == n && by_workers > 0 ? "true" : "false",
           sw__peak_rss_bytes(), sizeof(sw__cframe));
    if (c->refs != NULL) {
      for (int i = 0; i < n; i++)
        tmp[i] = fr[i].err.psnr;
      sw__json_num(stdout, "psnr_median", sw__median(tmp, n), "%.4f");
      printf(",\"ref_cached\":%d,\"ref_computed\":%d", rc->cached, rc->computed);
    }
    printf("}\n");
  } else {
    int show = nw < 8 ? nw : 8;
    printf("bench: %s, %zux%zux%zu %s; tf %s%s; %dx%d, %d views\n", a->vol.spec, c->vol->dims[0],
           c->vol->dims[1], c->vol->dims[2], sw_scalar_name(c->vol->type), a->tf,
           a->shade ? ", shaded" : "", a->view.width, a->view.height, n);
    printf("       cluster: %d worker%s (%s), %s, %d thread%s each; the serial renderer with "
           "%d thread%s alternates with it\n",
           nw, nw == 1 ? "" : "s", a->cluster.hosts_file ? a->cluster.hosts_file : "local", method,
           a->threads, a->threads == 1 ? "" : "s", a->threads, a->threads == 1 ? "" : "s");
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
    printf("load:           imbalance (max/mean render time) median %.2f, max %.2f; merge "
           "median %.2f ms\n", imb_med, imb_max, merge_med);
    printf("traffic:        first frame %.1f KiB to the workers; then median %.1f KiB, mean "
           "%.1f KiB per frame to them, %.1f KiB back\n",
           first.bytes_to / 1024.0, to_med / 1024.0, to_sum / n / 1024.0, from_sum / n / 1024.0);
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
           sw__mib(sw__peak_rss_bytes()));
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

/* ---- the command ---- */

int
sw_cmd_bench(int argc, char **argv)
{
  sw__bench_args a;
  int pr = sw__parse(argc, argv, &a);
  if (pr == 1) {
    fputs(sw__bench_help, stdout);
    return SW_EXIT_OK;
  }
  if (pr != 0)
    return SW_EXIT_USAGE;

  int status = SW_EXIT_FAIL;
  sw_diag d = { "" };
  sw__ctx c;
  memset(&c, 0, sizeof c);
  c.a = &a;
  c.n = a.views;
  c.progress = !a.quiet && isatty(STDERR_FILENO);
  sw__run run;
  memset(&run, 0, sizeof run);
  char cache_dir[4096];
  sw_refcache rc = { NULL, 0, 0, 0.0, 0 };
  double ref_ms_median = NAN;
  int ref_threads = 0;

  double t0 = sw_now_ms();
  if (sw_volume_load(&c.vol, a.vol.spec, &a.vol.opts, &d) != 0)
    goto fail;
  double load_ms = sw_now_ms() - t0;
  if (sw_tf_from_spec(&c.tf, a.tf, c.vol->vmin, c.vol->vmax, &d) != 0)
    goto fail;

  /* The orbit: azimuths evenly round the circle, elevations cycling, so
   * consecutive views cross the 45-degree switches and every principal axis. */
  c.views = calloc((size_t)c.n, sizeof *c.views);
  if (c.views == NULL) {
    sw_diag_set(&d, SW_ENOMEM, "out of memory");
    goto fail;
  }
  for (int i = 0; i < c.n; i++) {
    c.views[i] = a.view;
    c.views[i].azimuth = 360.0 * i / c.n;
    c.views[i].elevation = a.elev[i % a.nelev];
  }

  if (!a.no_reference) {
    sw_raycast_opts rco = { a.ref_step, 0.0, a.shade, a.threads };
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
      sw__progress(&c, "reference", i, c.n);
      int cached;
      sw_refcache_meta meta = { NAN, 0 };
      if (sw_refcache_get(&rc, &scene, c.vol, c.tf, &c.views[i], &rco, &c.refs[i], &cached,
                          &meta, &d) != 0)
        goto fail;
      c.ref_ms[i] = meta.ms;
      if (meta.threads > ref_threads)
        ref_threads = meta.threads;
    }
    sw__progress_end(&c);
    sw__spread s;
    if (sw__stats(c.ref_ms, c.n, &s) == 0)
      ref_ms_median = s.median;
  }

#ifdef SW_WITH_VOLPACK
  if (a.with_volpack) {
    if (sw_vp_create(&c.vp, c.vol, c.tf, a.shade, &d) != 0)
      goto fail;
    c.have_vp = 1;
    c.vp_preprocess_ms = sw_vp_preprocess_ms(c.vp);
    c.vp_bytes = sw_vp_encoding_bytes(c.vp);
  }
#endif

  if (a.cluster_on) {
    if (sw__run_cluster(&c, &rc, load_ms, &d) != 0)
      goto fail;
  } else if (a.sweep) {
    if (sw__sweep(&c, &rc, ref_ms_median, &d) != 0)
      goto fail;
  } else {
    int err = sw__run_orbit(&c, &a.knobs, c.have_vp, "frame", &run, &d);
    sw__progress_end(&c);
    if (err)
      goto fail;
    if (a.json)
      sw__print_json(&c, &run, &rc, load_ms, ref_ms_median);
    else
      sw__print_table(&c, &run, &rc, load_ms, ref_ms_median, ref_threads);
    if (a.csv != NULL && sw__write_frames_csv(&c, &run, a.csv, &d) != 0)
      goto fail;
  }
  status = SW_EXIT_OK;
  goto done;

fail:
  sw__progress_end(&c);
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
