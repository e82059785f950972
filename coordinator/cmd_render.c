/* cmd_render.c: `coordinator render`, one view or an orbit.
 *
 * With no workers named this is the serial path: the shear-warp renderer (or
 * the reference ray caster) runs in the coordinator's own process.  With
 * --workers N or --hosts FILE the frames are rendered by a cluster
 * (cluster.h); the images are the same, bit for bit.
 */
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "cluster.h"
#include "commands.h"
#include "sw_image.h"
#include "sw_raycast.h"
#include "sw_renderer.h"
#include "sw_tf.h"
#include "sw_volume.h"
#include "sw_now.h"

static const char sw__render_help[] =
  "usage: coordinator render --volume FILE|phantom:N --tf FILE|PRESET --out FILE.png|FILE.pfm\n"
  "                          [--azimuth DEG] [--elevation DEG] [--size WxH] [--zoom Z]\n"
  "                          [--shade] [--renderer shearwarp|reference] [--orbit N] ...\n"
  "\n"
  "Scene:\n"
  "  --volume SPEC      .nrrd/.nhdr, .mhd/.mha, a raw file (with --dims), or phantom:N\n"
  "  --dims NXxNYxNZ    read --volume as headerless raw with these sizes\n"
  "  --type T           raw scalar type: uint8 (default), int16, uint16, float32\n"
  "  --spacing SX,SY,SZ raw voxel spacing (default 1,1,1)\n"
  "  --endian E         raw byte order: little (default) or big\n"
  "  --max-voxels N     raise the reader's voxel limit (default 2^30)\n"
  "  --tf SPEC          a .tf file or a preset: ct-bone, ct-skin, mr, ramp\n"
  "View:\n"
  "  --azimuth DEG      default 0\n"
  "  --elevation DEG    in [-90, 90], default 0\n"
  "  --size WxH         image size in pixels, default 256x256\n"
  "  --zoom Z           0.001 .. 1000, default 1 (the whole volume in view)\n"
  "  --shade            headlight shading (SCENE.md)\n"
  "  --orbit N          N views, azimuth stepping by 360/N from --azimuth;\n"
  "                     writes OUT_000.png, OUT_001.png, ...\n"
  "Renderer:\n"
  "  --renderer R       shearwarp (default) or reference (the exact ray caster)\n"
  "  --threads K        threads, default all cores (with --workers: each local\n"
  "                     worker's threads, default cores / N)\n"
  "  --stop-alpha A     early ray termination opacity, default 0.995 (shear-warp)\n"
  "  --tf-bins N        classification table size, default 4096 (shear-warp)\n"
  "  --supersample F    intermediate image F times finer, 1..8, default 1 (shear-warp)\n"
  "  --substeps N       ray samples per slice interval, 1..16, default 1 (shear-warp;\n"
  "                     N > 1 samples between slices, trilinearly)\n"
  "  --ref-step S       reference step in world units, default 1/8 of the smallest spacing\n"
  "Cluster (the image is the serial renderer's, bit for bit):\n"
  "  --workers N        render with N local worker processes (bin/worker)\n"
  "  --hosts FILE       or with the workers of a hosts file, started over ssh\n"
  "                     (needs --listen with an address the hosts can reach)\n"
  "  --partition M      m1, m2, m3, m4 or weighted (default weighted)\n"
  "  --listen ADDR:PORT where workers connect, default 127.0.0.1:0 (port 0: any)\n"
  "  --worker-path PATH the local worker binary (default: worker beside coordinator)\n"
  "  --remote-worker P  the worker on the hosts, default " SW_CLUSTER_DEFAULT_REMOTE_WORKER "\n"
  "                     (relative to the remote home)\n"
  "  --slow-worker I:F  tests and benchmarks: local worker I renders F times slower\n"
  "  --respawn          start a lost local worker again (long runs, soak tests)\n"
  "  --heartbeat-ms MS  coordinator heartbeat period, default 100\n"
  "Output:\n"
  "  --out FILE         .png (8-bit) or .pfm (float)\n"
  "  --bits 8|16        PNG depth; 16 for gray images only (default 8)\n"
  "  --compare          also render the reference and report RMSE, PSNR, max error\n"
  "  --json             one JSON object per frame on stdout\n"
  "  --quiet            no progress or summary on stderr\n"
  "\n"
  "Exit status: 0 success, 1 failure, 2 usage error.\n";

enum {
  OPT_VOLUME = 256, OPT_TF, OPT_AZ, OPT_EL, OPT_SIZE, OPT_ZOOM, OPT_SHADE,
  OPT_RENDERER, OPT_OUT, OPT_ORBIT, OPT_DIMS, OPT_TYPE, OPT_SPACING, OPT_ENDIAN,
  OPT_MAXVOX, OPT_THREADS, OPT_STOP, OPT_BINS, OPT_REFSTEP, OPT_BITS, OPT_COMPARE,
  OPT_JSON, OPT_QUIET, OPT_SUPER, OPT_SUBSTEPS, OPT_WORKERS, OPT_HOSTS, OPT_PARTITION,
  OPT_LISTEN, OPT_WORKER_PATH, OPT_REMOTE_WORKER, OPT_SLOW_WORKER, OPT_RESPAWN, OPT_HEARTBEAT, OPT_HELP
};

static const struct option sw__render_opts[] = {
  { "volume", required_argument, NULL, OPT_VOLUME },
  { "tf", required_argument, NULL, OPT_TF },
  { "azimuth", required_argument, NULL, OPT_AZ },
  { "elevation", required_argument, NULL, OPT_EL },
  { "size", required_argument, NULL, OPT_SIZE },
  { "zoom", required_argument, NULL, OPT_ZOOM },
  { "shade", no_argument, NULL, OPT_SHADE },
  { "renderer", required_argument, NULL, OPT_RENDERER },
  { "out", required_argument, NULL, OPT_OUT },
  { "orbit", required_argument, NULL, OPT_ORBIT },
  { "dims", required_argument, NULL, OPT_DIMS },
  { "type", required_argument, NULL, OPT_TYPE },
  { "spacing", required_argument, NULL, OPT_SPACING },
  { "endian", required_argument, NULL, OPT_ENDIAN },
  { "max-voxels", required_argument, NULL, OPT_MAXVOX },
  { "threads", required_argument, NULL, OPT_THREADS },
  { "stop-alpha", required_argument, NULL, OPT_STOP },
  { "tf-bins", required_argument, NULL, OPT_BINS },
  { "ref-step", required_argument, NULL, OPT_REFSTEP },
  { "bits", required_argument, NULL, OPT_BITS },
  { "compare", no_argument, NULL, OPT_COMPARE },
  { "json", no_argument, NULL, OPT_JSON },
  { "quiet", no_argument, NULL, OPT_QUIET },
  { "supersample", required_argument, NULL, OPT_SUPER },
  { "substeps", required_argument, NULL, OPT_SUBSTEPS },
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

typedef struct {
  sw_cli_volume vol;
  const char *tf, *out;
  sw_view view;
  int shade, reference, orbit, threads, bits, compare, json, quiet, substeps;
  double stop_alpha, ref_step, supersample;
  long tf_bins;
  sw_cluster_opts cluster;
  int cluster_on, have_partition;
} sw__render_args;

static int
sw__parse(int argc, char **argv, sw__render_args *a)
{
  const char *cmd = "render";
  memset(a, 0, sizeof *a);
  a->view = (sw_view){ 0.0, 0.0, 256, 256, 1.0 };
  a->orbit = 1;
  a->bits = 8;
  optind = 1;
  opterr = 0;
  int c;
  long l;
  int idx = 0;
  while ((c = getopt_long(argc, argv, "h", sw__render_opts, &idx)) != -1) {
    const char *arg = optarg;
    switch (c) {
    case OPT_VOLUME: a->vol.spec = arg; break;
    case OPT_TF: a->tf = arg; break;
    case OPT_AZ: if (sw_cli_double(cmd, "--azimuth", arg, &a->view.azimuth)) return -1; break;
    case OPT_EL:
      if (sw_cli_double(cmd, "--elevation", arg, &a->view.elevation)) return -1;
      if (a->view.elevation < -90 || a->view.elevation > 90) {
        fprintf(stderr, "coordinator render: --elevation: must be in [-90, 90], got '%s'\n", arg);
        return -1;
      }
      break;
    case OPT_SIZE:
      if (sw_cli_size2(cmd, "--size", arg, &a->view.width, &a->view.height)) return -1;
      break;
    case OPT_ZOOM:
      if (sw_cli_zoom(cmd, "--zoom", arg, &a->view.zoom)) return -1;
      break;
    case OPT_SHADE: a->shade = 1; break;
    case OPT_RENDERER:
      if (strcmp(arg, "shearwarp") == 0) a->reference = 0;
      else if (strcmp(arg, "reference") == 0) a->reference = 1;
      else {
        fprintf(stderr, "coordinator render: --renderer: expected shearwarp or reference, got '%s'\n", arg);
        return -1;
      }
      break;
    case OPT_OUT: a->out = arg; break;
    case OPT_ORBIT: if (sw_cli_int(cmd, "--orbit", arg, 1, 100000, &l)) return -1; a->orbit = (int)l; break;
    case OPT_DIMS: case OPT_TYPE: case OPT_SPACING: case OPT_ENDIAN: case OPT_MAXVOX: {
      const char *name = sw__render_opts[c - OPT_VOLUME].name;
      if (sw_cli_volume_option(cmd, &a->vol, name, arg) < 0) return -1;
      break;
    }
    case OPT_THREADS: if (sw_cli_int(cmd, "--threads", arg, 1, 64, &l)) return -1; a->threads = (int)l; break;
    case OPT_STOP:
      if (sw_cli_double(cmd, "--stop-alpha", arg, &a->stop_alpha)) return -1;
      if (!(a->stop_alpha > 0 && a->stop_alpha <= 1)) {
        fprintf(stderr, "coordinator render: --stop-alpha: must be in (0, 1], got '%s'\n", arg);
        return -1;
      }
      break;
    case OPT_SUPER:
      if (sw_cli_double(cmd, "--supersample", arg, &a->supersample)) return -1;
      if (!(a->supersample >= 1 && a->supersample <= 8)) {
        fprintf(stderr, "coordinator render: --supersample: must be in [1, 8], got '%s'\n", arg);
        return -1;
      }
      break;
    case OPT_SUBSTEPS:
      if (sw_cli_int(cmd, "--substeps", arg, 1, 16, &l)) return -1;
      a->substeps = (int)l;
      break;
    case OPT_BINS: if (sw_cli_int(cmd, "--tf-bins", arg, 2, SW_CLASSIFY_MAX_BINS, &a->tf_bins)) return -1; break;
    case OPT_REFSTEP:
      if (sw_cli_double(cmd, "--ref-step", arg, &a->ref_step)) return -1;
      if (!(a->ref_step > 0)) {
        fprintf(stderr, "coordinator render: --ref-step: must be positive, got '%s'\n", arg);
        return -1;
      }
      break;
    case OPT_BITS:
      /* One message for every bad value (sw_cli_int would add its own). */
      if (strcmp(arg, "8") != 0 && strcmp(arg, "16") != 0) {
        fprintf(stderr, "coordinator render: --bits: expected 8 or 16, got '%s'\n", arg);
        return -1;
      }
      a->bits = arg[0] == '8' ? 8 : 16;
      break;
    case OPT_COMPARE: a->compare = 1; break;
    case OPT_JSON: a->json = 1; break;
    case OPT_QUIET: a->quiet = 1; break;
    case OPT_WORKERS: case OPT_HOSTS: case OPT_PARTITION: case OPT_LISTEN:
    case OPT_WORKER_PATH: case OPT_REMOTE_WORKER: case OPT_RESPAWN: case OPT_HEARTBEAT:
    case OPT_SLOW_WORKER:
      if (sw_cluster_cli_option(cmd, &a->cluster, &a->have_partition, sw__render_opts[idx].name, arg) < 0)
        return -1;
      break;
    case OPT_HELP: case 'h': return 1;
    default:
      if (optopt != 0 || c == '?') {
        const char *bad = argv[optind - 1];
        fprintf(stderr, "coordinator render: unknown or incomplete option '%s' (see --help)\n", bad);
      }
      return -1;
    }
  }
  if (optind < argc) {
    fprintf(stderr, "coordinator render: unexpected argument '%s' (see --help)\n", argv[optind]);
    return -1;
  }
  if (a->vol.spec == NULL || a->tf == NULL || a->out == NULL) {
    fprintf(stderr, "coordinator render: --volume, --tf and --out are required (see --help)\n");
    return -1;
  }
  size_t olen = strlen(a->out);
  int is_png = olen >= 4 && strcmp(a->out + olen - 4, ".png") == 0;
  int is_pfm = olen >= 4 && strcmp(a->out + olen - 4, ".pfm") == 0;
  if (!is_png && !is_pfm) {
    fprintf(stderr, "coordinator render: --out: expected a .png or .pfm path, got '%s'\n", a->out);
    return -1;
  }
  if (a->bits == 16 && !is_png) {
    fprintf(stderr, "coordinator render: --bits 16 applies to PNG output only\n");
    return -1;
  }
  if (sw_cluster_cli_check(cmd, &a->cluster, a->have_partition) != 0)
    return -1;
  a->cluster_on = a->cluster.workers > 0 || a->cluster.hosts_file != NULL;
  if (a->cluster_on && a->reference) {
    fprintf(stderr, "coordinator render: --renderer reference runs in this process; drop "
                    "--workers/--hosts\n");
    return -1;
  }
  a->cluster.threads = a->threads;
  a->cluster.quiet = a->quiet;
  if (a->vol.have_raw && a->vol.opts.raw_type == SW_TYPE_UNKNOWN)
    a->vol.opts.raw_type = SW_TYPE_UINT8;
  return 0;
}

static int
sw__write(const sw_image *img, const char *path, int bits, sw_diag *d)
{
  size_t n = strlen(path);
  if (n >= 4 && strcmp(path + n - 4, ".pfm") == 0)
    return sw_image_write_pfm(img, path, d);
  return sw_image_write_png(img, path, img->channels == 1 ? bits : 8, d);
}

int
sw_cmd_render(int argc, char **argv)
{
  sw__render_args a;
  int pr = sw__parse(argc, argv, &a);
  if (pr == 1) {
    fputs(sw__render_help, stdout);
    return SW_EXIT_OK;
  }
  if (pr != 0)
    return SW_EXIT_USAGE;

  int status = SW_EXIT_FAIL;
  sw_diag d = { "" };
  sw_volume *vol = NULL;
  sw_tf *tf = NULL;
  sw_renderer *sw = NULL;
  sw_image *img = NULL, *ref = NULL;
  int progress = !a.quiet && isatty(STDERR_FILENO);
  uv_loop_t loop;
  int have_loop = 0;
  sw_cluster *cl = NULL;
  sw_cluster_frame_stats fst;
  memset(&fst, 0, sizeof fst);

  double t0 = sw_now_ms();
  if (sw_volume_load(&vol, a.vol.spec, &a.vol.opts, &d) != 0)
    goto fail;
  double t_load = sw_now_ms() - t0;
  if (sw_tf_from_spec(&tf, a.tf, vol->vmin, vol->vmax, &d) != 0)
    goto fail;
  if (a.bits == 16 && tf->channels != 1) {
    fprintf(stderr, "coordinator render: --bits 16 needs a gray transfer function; writing 8-bit RGB\n");
  }
  /* With workers, --threads is theirs; the coordinator's renderer (the
   * encodings, the warp, and frames when every worker is gone) uses all
   * cores. */
  sw_render_opts ro = { .shade = a.shade, .stop_alpha = a.stop_alpha, .tf_bins = (size_t)a.tf_bins,
                        .threads = a.cluster_on ? 0 : a.threads, .supersample = a.supersample,
                        .substeps = a.substeps };
  sw_raycast_opts rco = { a.ref_step, 0.0, a.shade, a.threads };
  if (!a.reference && sw_renderer_create(&sw, vol, tf, &ro, &d) != 0)
    goto fail;
  if (a.cluster_on) {
    int uerr = uv_loop_init(&loop);
    if (uerr != 0) {
      sw_diag_set(&d, SW_EIO, "cannot start the event loop: %s", uv_strerror(uerr));
      goto fail;
    }
    have_loop = 1;
    if (sw_cluster_create(&cl, &loop, sw, &a.cluster, &d) != 0)
      goto fail;
  }

  for (int i = 0; i < a.orbit; i++) {
    sw_view v = a.view;
    v.azimuth = a.view.azimuth + 360.0 * i / a.orbit;
    double f0 = sw_now_ms();
    int err;
    if (a.reference) {
      sw_image_free(img);
      img = NULL;
      err = sw_raycast_render(&img, vol, tf, &v, &rco, &d);
    } else if (cl != NULL) {
      err = sw_cluster_render(cl, &v, &img, &fst, &d);
    } else {
      err = sw_renderer_render(sw, &v, &img, &d);
    }
    if (err)
      goto fail;
    double ms = sw_now_ms() - f0;
    char path[4096];
    sw_cli_frame_path(path, sizeof path, a.out, i, a.orbit);
    if (sw__write(img, path, a.bits, &d) != 0)
      goto fail;
    sw_image_error e = { 0, 0, 0 };
    if (a.compare) {
      sw_image_free(ref);
      ref = NULL;
      if (sw_raycast_render(&ref, vol, tf, &v, &rco, &d) != 0 ||
          sw_image_compare(img, ref, &e, &d) != 0)
        goto fail;
    }
    if (a.json) {
      printf("{\"frame\":%d,\"azimuth\":%.6g,\"elevation\":%.6g,\"width\":%d,\"height\":%d,"
             "\"renderer\":\"%s\",\"ms\":%.3f,\"out\":\"%s\"",
             i, v.azimuth, v.elevation, v.width, v.height,
             a.reference ? "reference" : "shearwarp", ms, path);
      if (!a.reference) {
        const sw_render_stats *st = sw_renderer_stats(sw);
        printf(",\"axis\":%d,\"samples\":%llu,\"composited\":%llu,\"run_pixels\":%llu,"
               "\"composite_ms\":%.3f,\"warp_ms\":%.3f",
               st->axis, (unsigned long long)st->comp.samples,
               (unsigned long long)st->comp.composited, (unsigned long long)st->comp.run_pixels,
               st->composite_ms, st->warp_ms);
      }
      if (cl != NULL) {
        printf(",\"partition\":\"%s\",\"workers\":%d,\"dropped\":%d,\"serial_fallback\":%s,"
               "\"swapped\":%s,"
               "\"imbalance\":%.4f,\"bytes_to\":%llu,\"bytes_from\":%llu,\"merge_ms\":%.3f,"
               "\"cluster_warp_ms\":%.3f,\"request_ms\":%.3f,\"strips\":[",
               sw_partition_method_name(a.cluster.method ? a.cluster.method : SW_PARTITION_WEIGHTED),
               fst.nworkers, fst.dropped, fst.serial ? "true" : "false",
               fst.swapped ? "true" : "false", fst.imbalance,
               (unsigned long long)fst.bytes_to, (unsigned long long)fst.bytes_from,
               fst.merge_ms, fst.warp_ms, fst.total_ms);
        int nrep = fst.nworkers < SW_CLUSTER_REPORT_MAX ? fst.nworkers : SW_CLUSTER_REPORT_MAX;
        for (int k = 0; k < nrep; k++)
          printf("%s{\"worker\":\"%s\",\"rows\":%d,\"render_ms\":%.3f,\"bytes_to\":%llu,"
                 "\"bytes_from\":%llu}", k ? "," : "", fst.w[k].name, fst.w[k].rows,
                 fst.w[k].render_ms, (unsigned long long)fst.w[k].bytes_to,
                 (unsigned long long)fst.w[k].bytes_from);
        printf("]");
      }
      if (a.compare)
        printf(",\"rmse\":%.6g,\"psnr\":%.4f,\"maxdiff\":%.6g", e.rmse, e.psnr, e.maxdiff);
      printf("}\n");
      fflush(stdout);
    }
    if (progress && a.orbit > 1)
      fprintf(stderr, "\rframe %d/%d  %.1f ms", i + 1, a.orbit, ms);
    else if (!a.quiet && !a.json) {
      fprintf(stderr, "%s: az %.3g el %.3g, %dx%d, %.1f ms", path, v.azimuth, v.elevation,
              v.width, v.height, ms);
      if (cl != NULL && fst.serial)
        fprintf(stderr, " (no worker left: rendered here)");
      else if (cl != NULL)
        fprintf(stderr, " on %d worker%s, imbalance %.2f, %.1f KiB sent, %.1f KiB back",
                fst.nworkers, fst.nworkers == 1 ? "" : "s", fst.imbalance, fst.bytes_to / 1024.0,
                fst.bytes_from / 1024.0);
      if (a.compare)
        fprintf(stderr, ", vs reference: PSNR %.2f dB, RMSE %.3g, max %.3g", e.psnr, e.rmse, e.maxdiff);
      fputc('\n', stderr);
    }
  }
  if (progress && a.orbit > 1)
    fputc('\n', stderr);
  if (!a.quiet && !a.json && sw != NULL) {
    const sw_render_stats *st = sw_renderer_stats(sw);
    fprintf(stderr, "volume %zux%zux%zu loaded in %.0f ms; classification %.1f ms;", vol->dims[0],
            vol->dims[1], vol->dims[2], t_load, st->classify_ms);
    for (int ax = 0; ax < 3; ax++)
      if (st->encode_bytes[ax])
        fprintf(stderr, " axis %c encoded in %.0f ms (%.1f MiB);", "xyz"[ax], st->encode_ms[ax],
                st->encode_bytes[ax] / 1048576.0);
    fputc('\n', stderr);
  }
  status = SW_EXIT_OK;
  goto done;

fail:
  if (progress)
    fputc('\n', stderr);
  fprintf(stderr, "coordinator render: %s\n", d.msg[0] ? d.msg : "failed");
done:
  sw_cluster_free(cl);
  if (have_loop)
    uv_loop_close(&loop);
  sw_image_free(img);
  sw_image_free(ref);
  sw_renderer_free(sw);
  sw_tf_free(tf);
  sw_volume_free(vol);
  return status;
}
