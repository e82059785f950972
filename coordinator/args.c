/* args.c: the option loop of render and bench (args.h). */
#include "args.h"

#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <stdio.h>
#include <string.h>

#include "sw_classify.h"
#include "sw_mip.h"
#include "sw_clip.h"
#include "sw_orient.h"

/* The shared options; with a command's own they stay under this many. */
#define SW__ARGS_MAX 64

static const struct option sw__args_common[] = {
  { "volume", required_argument, NULL, SW_ARGS_VOLUME },
  { "tf", required_argument, NULL, SW_ARGS_TF },
  { "size", required_argument, NULL, SW_ARGS_SIZE },
  { "zoom", required_argument, NULL, SW_ARGS_ZOOM },
  { "shade", no_argument, NULL, SW_ARGS_SHADE },
  { "dims", required_argument, NULL, SW_ARGS_DIMS },
  { "type", required_argument, NULL, SW_ARGS_TYPE },
  { "spacing", required_argument, NULL, SW_ARGS_SPACING },
  { "endian", required_argument, NULL, SW_ARGS_ENDIAN },
  { "max-voxels", required_argument, NULL, SW_ARGS_MAXVOX },
  { "threads", required_argument, NULL, SW_ARGS_THREADS },
  { "supersample", required_argument, NULL, SW_ARGS_SUPER },
  { "substeps", required_argument, NULL, SW_ARGS_SUBSTEPS },
  { "stop-alpha", required_argument, NULL, SW_ARGS_STOP },
  { "tf-bins", required_argument, NULL, SW_ARGS_BINS },
  { "ref-step", required_argument, NULL, SW_ARGS_REFSTEP },
  { "json", no_argument, NULL, SW_ARGS_JSON },
  { "quiet", no_argument, NULL, SW_ARGS_QUIET },
  { "workers", required_argument, NULL, SW_ARGS_WORKERS },
  { "hosts", required_argument, NULL, SW_ARGS_HOSTS },
  { "partition", required_argument, NULL, SW_ARGS_PARTITION },
  { "listen", required_argument, NULL, SW_ARGS_LISTEN },
  { "worker-path", required_argument, NULL, SW_ARGS_WORKER_PATH },
  { "remote-worker", required_argument, NULL, SW_ARGS_REMOTE_WORKER },
  { "slow-worker", required_argument, NULL, SW_ARGS_SLOW_WORKER },
  { "respawn", no_argument, NULL, SW_ARGS_RESPAWN },
  { "pipeline", required_argument, NULL, SW_ARGS_PIPELINE },
  { "warp-late", no_argument, NULL, SW_ARGS_WARP_LATE },
  { "warp", required_argument, NULL, SW_ARGS_WARP },
  { "transport", required_argument, NULL, SW_ARGS_TRANSPORT },
  { "heartbeat-ms", required_argument, NULL, SW_ARGS_HEARTBEAT },
  { "orientation", required_argument, NULL, SW_ARGS_ORIENT },
  { "up", required_argument, NULL, SW_ARGS_UP },
  { "window", required_argument, NULL, SW_ARGS_WINDOW },
  { "level", required_argument, NULL, SW_ARGS_LEVEL },
  { "crop", required_argument, NULL, SW_ARGS_CROP },
  { "mode", required_argument, NULL, SW_ARGS_MODE },
  { "clip", required_argument, NULL, SW_ARGS_CLIP },
  { "help", no_argument, NULL, SW_ARGS_HELP },
};
#define SW__ARGS_NCOMMON (sizeof sw__args_common / sizeof sw__args_common[0])

void
sw_args_init(sw_args *a, const char *cmd)
{
  memset(a, 0, sizeof *a);
  a->cmd = cmd;
  a->view = (sw_view){ 0.0, 0.0, 256, 256, 1.0 };
}

int
sw_args_error(const sw_args *a, const char *fmt, ...)
{
  va_list ap;
  fprintf(stderr, "coordinator %s: ", a->cmd);
  va_start(ap, fmt);
  vfprintf(stderr, fmt, ap);
  va_end(ap);
  fputc('\n', stderr);
  return -1;
}

/* --crop x0:x1,y0:y1,z0:z1: voxel indices, inclusive, or every bound in
 * millimetres with an `mm` suffix (10mm:120.5mm); checked against the
 * volume once it is loaded. */
static int
sw__args_crop(sw_args *a, const char *arg)
{
  static const char want[] = "expected x0:x1,y0:y1,z0:z1 in voxels (integers) or in "
                             "millimetres (every bound with mm, as 10mm:120.5mm)";
  const char *p = arg;
  int units = -1;   /* 0 voxels, 1 mm, -1 not yet seen */
  for (int ax = 0; ax < 3; ax++) {
    double v[2];
    for (int e = 0; e < 2; e++) {
      const char stop = e == 0 ? ':' : ax < 2 ? ',' : '\0';
      char *end;
      if (!((*p >= '0' && *p <= '9') || *p == '.' || *p == '-' || *p == '+'))
        return sw_args_error(a, "--crop: %s, got '%s'", want, arg);
      double x = strtod(p, &end);
      int mm = end[0] == 'm' && end[1] == 'm';
      if (!mm) {
        /* Voxels: digits only, as before. */
        unsigned long long u;
        if (*p < '0' || *p > '9')
          return sw_args_error(a, "--crop: %s, got '%s'", want, arg);
        u = strtoull(p, &end, 10);
        if (u > 1u << 30)
          return sw_args_error(a, "--crop: %s, got '%s'", want, arg);
        x = (double)u;
      } else {
        end += 2;
      }
      if (end == p || *end != stop || !isfinite(x))
        return sw_args_error(a, "--crop: %s, got '%s'", want, arg);
      if (units >= 0 && units != mm)
        return sw_args_error(a, "--crop: give every bound in voxels or every bound in mm, "
                             "not both, got '%s'", arg);
      units = mm;
      v[e] = x;
      p = end + (*end != '\0');
    }
    if (v[0] > v[1])
      return sw_args_error(a, "--crop: %c range %g%s:%g%s is empty", "xyz"[ax], v[0],
                           units ? "mm" : "", v[1], units ? "mm" : "");
    a->crop_mm_lo[ax] = v[0];
    a->crop_mm_hi[ax] = v[1];
    a->crop_lo[ax] = (size_t)v[0];
    a->crop_hi[ax] = (size_t)v[1];
  }
  a->crop_mm = units == 1;
  a->has_crop = 1;
  return 0;
}

/* --clip PX,PY,PZ,NX,NY,NZ: a point and a normal in the volume's
 * millimetres (sw_clip.h); repeatable up to SW_CLIP_MAX times. */
static int
sw__args_clip(sw_args *a, const char *arg)
{
  double v[6];
  const char *p = arg;
  for (int i = 0; i < 6; i++) {
    char *end;
    v[i] = strtod(p, &end);
    if (end == p || !isfinite(v[i]) || *end != (i < 5 ? ',' : '\0'))
      return sw_args_error(a, "--clip: expected PX,PY,PZ,NX,NY,NZ (a point and a normal, "
                           "six finite numbers, mm), got '%s'", arg);
    p = end + (i < 5);
  }
  if (v[3] == 0 && v[4] == 0 && v[5] == 0)
    return sw_args_error(a, "--clip: the normal must not be zero, got '%s'", arg);
  if (a->nclip >= SW_CLIP_MAX)
    return sw_args_error(a, "--clip: at most %d planes", SW_CLIP_MAX);
  memcpy(a->clip_point[a->nclip], v, sizeof a->clip_point[0]);
  memcpy(a->clip_normal[a->nclip], v + 3, sizeof a->clip_normal[0]);
  a->nclip++;
  return 0;
}

/* One shared option; name is its long name. */
static int
sw__args_common_option(sw_args *a, int id, const char *name, const char *arg)
{
  const char *cmd = a->cmd;
  long l;
  switch (id) {
  case SW_ARGS_VOLUME: a->vol.spec = arg; return 0;
  case SW_ARGS_TF: a->tf = arg; return 0;
  case SW_ARGS_SIZE: return sw_cli_size2(cmd, "--size", arg, &a->view.width, &a->view.height);
  case SW_ARGS_ZOOM: return sw_cli_zoom(cmd, "--zoom", arg, &a->view.zoom);
  case SW_ARGS_SHADE: a->shade = 1; return 0;
  case SW_ARGS_THREADS:
    if (sw_cli_int(cmd, "--threads", arg, 1, 64, &l)) return -1;
    a->threads = (int)l;
    return 0;
  case SW_ARGS_SUPER:
    if (sw_cli_double(cmd, "--supersample", arg, &a->supersample)) return -1;
    if (!(a->supersample >= 1 && a->supersample <= 8))
      return sw_args_error(a, "--supersample: must be in [1, 8], got '%s'", arg);
    return 0;
  case SW_ARGS_SUBSTEPS:
    if (sw_cli_int(cmd, "--substeps", arg, 1, 16, &l)) return -1;
    a->substeps = (int)l;
    return 0;
  case SW_ARGS_STOP:
    if (sw_cli_double(cmd, "--stop-alpha", arg, &a->stop_alpha)) return -1;
    if (!(a->stop_alpha > 0 && a->stop_alpha <= 1))
      return sw_args_error(a, "--stop-alpha: must be in (0, 1], got '%s'", arg);
    return 0;
  case SW_ARGS_BINS: return sw_cli_int(cmd, "--tf-bins", arg, 2, SW_CLASSIFY_MAX_BINS, &a->tf_bins);
  case SW_ARGS_REFSTEP:
    if (sw_cli_double(cmd, "--ref-step", arg, &a->ref_step)) return -1;
    if (!(a->ref_step > 0))
      return sw_args_error(a, "--ref-step: must be positive, got '%s'", arg);
    return 0;
  case SW_ARGS_ORIENT: {
    double dir[3][3];
    sw_diag d;
    if (sw_orient_parse_code(arg, dir, &d) != 0)
      return sw_args_error(a, "--orientation: %s", d.msg);
    a->orientation = arg;
    return 0;
  }
  case SW_ARGS_UP:
    if (sw_cli_vec3(cmd, "--up", arg, a->up)) return -1;
    a->has_up = 1;
    return 0;
  case SW_ARGS_WINDOW:
    if (sw_cli_double(cmd, "--window", arg, &a->window)) return -1;
    if (!(a->window > 0) || !isfinite(a->window))
      return sw_args_error(a, "--window: must be a positive number, got '%s'", arg);
    a->has_window = 1;
    return 0;
  case SW_ARGS_LEVEL:
    if (sw_cli_double(cmd, "--level", arg, &a->level)) return -1;
    if (!isfinite(a->level))
      return sw_args_error(a, "--level: must be a finite number, got '%s'", arg);
    a->has_level = 1;
    return 0;
  case SW_ARGS_CROP: return sw__args_crop(a, arg);
  case SW_ARGS_CLIP: return sw__args_clip(a, arg);
  case SW_ARGS_MODE: {
    sw_diag d;
    if (sw_mode_parse(arg, &a->mode, &d) != 0)
      return sw_args_error(a, "--mode: %s", d.msg);
    return 0;
  }
  case SW_ARGS_JSON: a->json = 1; return 0;
  case SW_ARGS_QUIET: a->quiet = 1; return 0;
  default: break;
  }
  if (id >= SW_ARGS_DIMS && id <= SW_ARGS_MAXVOX)
    return sw_cli_volume_option(cmd, &a->vol, name, arg) < 0 ? -1 : 0;
  if (id >= SW_ARGS_WORKERS && id <= SW_ARGS_HEARTBEAT)
    return sw_cluster_cli_option(cmd, &a->cluster, &a->have_partition, name, arg) < 0 ? -1 : 0;
  return -1;
}

int
sw_args_parse(sw_args *a, const struct option *own, sw_args_own_fn own_fn, void *ctx,
              int argc, char **argv)
{
  struct option all[SW__ARGS_MAX + 1];
  size_t n = 0;
  for (size_t i = 0; i < SW__ARGS_NCOMMON; i++)
    all[n++] = sw__args_common[i];
  for (; own != NULL && own->name != NULL && n < SW__ARGS_MAX; own++)
    all[n++] = *own;
  all[n] = (struct option){ NULL, 0, NULL, 0 };

  optind = 1;
  opterr = 0;
  int c, idx = 0;
  while ((c = getopt_long(argc, argv, "h", all, &idx)) != -1) {
    if (c == 'h' || c == SW_ARGS_HELP)
      return 1;
    if (c >= SW_ARGS_OWN) {
      if (own_fn(ctx, c, optarg) < 0)
        return -1;
    } else if (c >= SW_ARGS_VOLUME) {
      if (sw__args_common_option(a, c, all[idx].name, optarg) < 0)
        return -1;
    } else {
      if (optopt != 0 || c == '?')
        sw_args_error(a, "unknown or incomplete option '%s' (see --help)", argv[optind - 1]);
      return -1;
    }
  }
  if (optind < argc)
    return sw_args_error(a, "unexpected argument '%s' (see --help)", argv[optind]);
  return 0;
}

int
sw_args_finish(sw_args *a)
{
  if (sw_cluster_cli_check(a->cmd, &a->cluster, a->have_partition) != 0)
    return -1;
  a->cluster_on = a->cluster.workers > 0 || a->cluster.hosts_file != NULL;
  a->cluster.threads = a->threads;
  a->cluster.quiet = a->quiet;
  if (a->vol.have_raw && a->vol.opts.raw_type == SW_TYPE_UNKNOWN)
    a->vol.opts.raw_type = SW_TYPE_UINT8;
  if (a->mode != SW_MODE_COMPOSITE && a->shade)
    return sw_args_error(a, "--shade does not apply to --mode %s (SCENE.md: a projection "
                            "has no surface to light); give one of them", sw_mode_name(a->mode));
  if (a->has_window != a->has_level)
    return sw_args_error(a, "--window and --level go together");
  if (a->has_window) {
    if (a->tf != NULL)
      return sw_args_error(a, "--window/--level and --tf are two transfer functions; give one");
    snprintf(a->tf_name, sizeof a->tf_name, "window %g level %g", a->window, a->level);
    a->tf = a->tf_name;
  }
  return 0;
}

int
sw_args_load_volume(const sw_args *a, sw_volume **out, sw_diag *d)
{
  int err = sw_volume_load(out, a->vol.spec, &a->vol.opts, d);
  if (err != 0)
    return err;
  if (a->orientation != NULL)
    err = sw_orient_declare(*out, a->orientation, d);
  if (err == 0 && a->has_up)
    err = sw_orient_set_up(*out, a->up, d);
  for (int i = 0; err == 0 && i < a->nclip; i++) {
    sw_diag cd;
    if ((err = sw_clip_add_mm(*out, a->clip_point[i], a->clip_normal[i], &cd)) != 0)
      sw_diag_set(d, err, "--clip: %s", cd.msg);
  }
  if (err == 0 && a->has_crop) {
    size_t lo[3], hi[3];
    memcpy(lo, a->crop_lo, sizeof lo);
    memcpy(hi, a->crop_hi, sizeof hi);
    sw_diag cd;
    if (a->crop_mm && (err = sw_crop_mm_box(*out, a->crop_mm_lo, a->crop_mm_hi, lo, hi, &cd)) != 0)
      sw_diag_set(d, err, "--crop: %s", cd.msg);
    sw_volume *c = NULL;
    if (err == 0)
      err = sw_volume_crop(&c, *out, lo, hi, d);
    if (err == 0) {
      sw_volume_free(*out);
      *out = c;
    }
  }
  if (err != 0) {
    sw_volume_free(*out);
    *out = NULL;
  }
  return err;
}

int
sw_args_tf(const sw_args *a, const sw_volume *vol, sw_tf **out, sw_diag *d)
{
  if (a->has_window) {
    int err = sw_tf_window(out, a->window, a->level, d);
    /* A projection's window is opaque throughout: the gray is the image. */
    if (err == 0 && a->mode != SW_MODE_COMPOSITE)
      for (size_t i = 0; i < (*out)->npoints; i++)
        (*out)->alpha[i] = 1.0;
    return err;
  }
  return sw_tf_from_spec(out, a->tf, vol->vmin, vol->vmax, d);
}

int
sw_args_exit(int parsed, const char *help)
{
  if (parsed == 1) {
    fputs(help, stdout);
    return SW_EXIT_OK;
  }
  return SW_EXIT_USAGE;
}
