/* cmd_render.c: `coordinator render`, one view or an orbit.
 *
 * With no workers named this is the serial path: the shear-warp renderer (or
 * the reference ray caster) runs in the coordinator's own process.  With
 * --workers N or --hosts FILE the frames are rendered by a cluster
 * (cluster.h); the images are the same, bit for bit.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "args.h"
#include "cli.h"
#include "cluster.h"
#include "commands.h"
#include "sw_file.h"
#include "sw_image.h"
#include "sw_imagefile.h"
#include "sw_raycast.h"
#include "sw_renderer.h"
#include "sw_tf.h"
#include "sw_volume.h"
#include "sw_now.h"

static const char sw__render_help[] =
  "usage: coordinator render --volume FILE|DIR|phantom:N --tf FILE|PRESET --out FILE.png|FILE.pfm\n"
  "                          [--azimuth DEG] [--elevation DEG] [--view NAME] [--size WxH] [--zoom Z]\n"
  "                          [--shade] [--renderer shearwarp|reference] [--orbit N] ...\n"
  "\n"
  "Scene:\n"
  "  --volume SPEC      .nrrd/.nhdr, .mhd/.mha, .nii/.nii.gz, a DICOM folder or\n"
  "                     A.dcm,B.dcm,... (one series), a raw file (with --dims), or phantom:N\n"
  "  --dims NXxNYxNZ    read --volume as headerless raw with these sizes\n"
  "  --type T           raw scalar type: uint8 (default), int16, uint16, float32\n"
  "  --spacing SX,SY,SZ raw voxel spacing (default 1,1,1)\n"
  "  --endian E         raw byte order: little (default) or big\n"
  "  --max-voxels N     raise the reader's voxel limit (default 2^30)\n"
  "  --tf SPEC          a .tf file or a preset: ct-bone, ct-skin, mr, ramp\n"
  "  --window W --level L  instead of --tf: a gray ramp from L-W/2 to L+W/2\n"
  "  --mode M           composite (default), mip or minip: the maximum (minimum)\n"
  "                     intensity projection; not with --shade\n"
  "  --orientation XYZ  declare where index axes i, j, k point (L/R, P/A, S/I:\n"
  "                     LPS, RAS, LAI, ...); replaces the file's own frame\n"
  "  --crop x0:x1,y0:y1,z0:z1  keep only these voxels (inclusive), or with every\n"
  "                     bound in mm (10mm:120mm,...) the samples inside that box;\n"
  "                     the view stays the whole volume's\n"
  "  --clip PX,PY,PZ,NX,NY,NZ  keep the half-space the normal N points into from\n"
  "                     the point P (the volume's mm: index * spacing from sample\n"
  "                     0,0,0); up to 6, each keeps its side\n"
  "  --up X,Y,Z         the direction shown up (LPS mm when the volume has a patient\n"
  "                     frame, else the volume's x, y, z); azimuth turns about it\n"
  "View (a volume with a patient frame is shown upright, azimuth 0 anterior):\n"
  "  --view NAME        anterior, posterior, left, right, superior or inferior\n"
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
  "  --remote-worker P  the worker on the hosts, default: the absolute path of the\n"
  "                     worker beside this coordinator (the same path on the hosts;\n"
  "                     a relative P is from the remote home)\n"
  "  --slow-worker I:F  tests and benchmarks: local worker I renders F times slower\n"
  "  --respawn          start a lost local worker again (long runs, soak tests)\n"
  "  --pipeline D       frames in flight on the cluster (views known ahead), 1-8, default 3\n"
  "  --warp-late        warp each cluster frame whole at its end, not as its strips come\n"
  "  --warp W           who warps a sheared frame (m3, m4, weighted): workers (each its\n"
  "                      band of the final image; the coordinator the seams), coordinator\n"
  "                      (as the strips come) or auto (default: workers when the final\n"
  "                      image has no more pixels than the intermediate one)\n"
  "  --transport T      how local workers' strips come back: shm (a shared-memory\n"
  "                      ring each forked worker writes them to), tcp, or auto\n"
  "                      (default: shm for --workers, tcp for --hosts)\n"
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
  OPT_AZ = SW_ARGS_OWN, OPT_EL, OPT_RENDERER, OPT_OUT, OPT_ORBIT, OPT_BITS, OPT_COMPARE,
  OPT_VIEW
};

/* render's own options; the rest are args.h's. */
static const struct option sw__render_opts[] = {
  { "azimuth", required_argument, NULL, OPT_AZ },
  { "elevation", required_argument, NULL, OPT_EL },
  { "renderer", required_argument, NULL, OPT_RENDERER },
  { "out", required_argument, NULL, OPT_OUT },
  { "orbit", required_argument, NULL, OPT_ORBIT },
  { "bits", required_argument, NULL, OPT_BITS },
  { "compare", no_argument, NULL, OPT_COMPARE },
  { "view", required_argument, NULL, OPT_VIEW },
  { NULL, 0, NULL, 0 },
};

typedef struct {
  sw_args s;                /* the shared options; s.view has the azimuth and elevation */
  const char *out;
  int reference, orbit, bits, compare;
  int have_angle;           /* --azimuth or --elevation (not with --view) */
  const char *view_name;
} sw__render_args;

static int
sw__render_option(void *ctx, int id, const char *arg)
{
  sw__render_args *a = ctx;
  const char *cmd = a->s.cmd;
  long l;
  switch (id) {
  case OPT_AZ:
    a->have_angle = 1;
    return sw_cli_double(cmd, "--azimuth", arg, &a->s.view.azimuth);
  case OPT_VIEW: {
    sw_diag d;
    if (sw_view_named(arg, &a->s.view.azimuth, &a->s.view.elevation, &d) != 0)
      return sw_args_error(&a->s, "--view: %s", d.msg);
    a->view_name = arg;
    return 0;
  }
  case OPT_EL:
    a->have_angle = 1;
    if (sw_cli_double(cmd, "--elevation", arg, &a->s.view.elevation)) return -1;
    if (a->s.view.elevation < -90 || a->s.view.elevation > 90)
      return sw_args_error(&a->s, "--elevation: must be in [-90, 90], got '%s'", arg);
    return 0;
  case OPT_RENDERER:
    if (strcmp(arg, "shearwarp") == 0) a->reference = 0;
    else if (strcmp(arg, "reference") == 0) a->reference = 1;
    else return sw_args_error(&a->s, "--renderer: expected shearwarp or reference, got '%s'", arg);
    return 0;
  case OPT_OUT: a->out = arg; return 0;
  case OPT_ORBIT:
    if (sw_cli_int(cmd, "--orbit", arg, 1, 100000, &l)) return -1;
    a->orbit = (int)l;
    return 0;
  case OPT_BITS:
    /* One message for every bad value (sw_cli_int would add its own). */
    if (strcmp(arg, "8") != 0 && strcmp(arg, "16") != 0)
      return sw_args_error(&a->s, "--bits: expected 8 or 16, got '%s'", arg);
    a->bits = arg[0] == '8' ? 8 : 16;
    return 0;
  case OPT_COMPARE: a->compare = 1; return 0;
  default: return -1;
  }
}

static int
sw__parse(int argc, char **argv, sw__render_args *a)
{
  memset(a, 0, sizeof *a);
  sw_args_init(&a->s, "render");
  a->orbit = 1;
  a->bits = 8;
  int pr = sw_args_parse(&a->s, sw__render_opts, sw__render_option, a, argc, argv);
  if (pr != 0)
    return pr;
  if (a->view_name != NULL && a->have_angle)
    return sw_args_error(&a->s, "--view names an azimuth and elevation; drop --azimuth/--elevation");
  if (sw_args_finish(&a->s) != 0)
    return -1;
  if (a->s.vol.spec == NULL || a->s.tf == NULL || a->out == NULL)
    return sw_args_error(&a->s, "--volume, --tf (or --window and --level) and --out are "
                                "required (see --help)");
  int is_png = sw_file_has_ext(a->out, ".png");
  if (!is_png && !sw_file_has_ext(a->out, ".pfm"))
    return sw_args_error(&a->s, "--out: expected a .png or .pfm path, got '%s'", a->out);
  if (a->bits == 16 && !is_png)
    return sw_args_error(&a->s, "--bits 16 applies to PNG output only");
  if (a->s.cluster_on && a->reference)
    return sw_args_error(&a->s, "--renderer reference runs in this process; drop "
                                "--workers/--hosts");
  return 0;
}

int
sw_cmd_render(int argc, char **argv)
{
  sw__render_args a;
  int pr = sw__parse(argc, argv, &a);
  if (pr != 0)
    return sw_args_exit(pr, sw__render_help);
  const sw_args *s = &a.s;

  int status = SW_EXIT_FAIL;
  sw_diag d = { "" };
  sw_volume *vol = NULL;
  sw_tf *tf = NULL;
  sw_renderer *sw = NULL;
  sw_image *img = NULL, *ref = NULL;
  int progress = !s->quiet && isatty(STDERR_FILENO);
  uv_loop_t loop;
  int have_loop = 0;
  sw_cluster *cl = NULL;
  sw_cluster_frame_stats fst;
  memset(&fst, 0, sizeof fst);

  double t0 = sw_now_ms();
  if (sw_args_load_volume(s, &vol, &d) != 0)
    goto fail;
  double t_load = sw_now_ms() - t0;
  if (sw_args_tf(s, vol, &tf, &d) != 0)
    goto fail;
  if (a.bits == 16 && tf->channels != 1) {
    fprintf(stderr, "coordinator render: --bits 16 needs a gray transfer function; writing 8-bit RGB\n");
  }
  /* With workers, --threads is theirs; the coordinator's renderer (the
   * encodings, the warp, and frames when every worker is gone) uses all
   * cores. */
  sw_render_opts ro = { .shade = s->shade, .stop_alpha = s->stop_alpha, .tf_bins = (size_t)s->tf_bins,
                        .threads = s->cluster_on ? 0 : s->threads, .supersample = s->supersample,
                        .substeps = s->substeps, .mode = s->mode };
  sw_raycast_opts rco = { s->ref_step, 0.0, s->shade, s->threads, s->mode };
  if (!a.reference && sw_renderer_create(&sw, vol, tf, &ro, &d) != 0)
    goto fail;
  if (s->cluster_on) {
    int uerr = uv_loop_init(&loop);
    if (uerr != 0) {
      sw_diag_set(&d, SW_EIO, "cannot start the event loop: %s", uv_strerror(uerr));
      goto fail;
    }
    have_loop = 1;
    if (sw_cluster_create(&cl, &loop, sw, &s->cluster, &d) != 0)
      goto fail;
  }

  int next = 0;   /* the next view to submit to the cluster */
  for (int i = 0; i < a.orbit; i++) {
    sw_view v = s->view;
    v.azimuth = s->view.azimuth + 360.0 * i / a.orbit;
    double f0 = sw_now_ms();
    int err;
    if (a.reference) {
      sw_image_free(img);
      img = NULL;
      err = sw_raycast_render(&img, vol, tf, &v, &rco, &d);
    } else if (cl != NULL) {
      /* The views ahead go out first (--pipeline): the workers render
       * them while this one is warped and written. */
      err = 0;
      while (!err && next < a.orbit && sw_cluster_in_flight(cl) < sw_cluster_depth(cl)) {
        sw_view nv = s->view;
        nv.azimuth = s->view.azimuth + 360.0 * next / a.orbit;
        err = sw_cluster_submit(cl, &nv, &d);
        next++;
      }
      if (!err)
        err = sw_cluster_collect(cl, &img, &fst, &d);
    } else {
      err = sw_renderer_render(sw, &v, &img, &d);
    }
    if (err)
      goto fail;
    double ms = sw_now_ms() - f0;
    char path[4096];
    sw_cli_frame_path(path, sizeof path, a.out, i, a.orbit);
    if (sw_imagefile_write(img, path, a.bits, &d) != 0)
      goto fail;
    sw_image_error e = { 0, 0, 0 };
    if (a.compare) {
      sw_image_free(ref);
      ref = NULL;
      if (sw_raycast_render(&ref, vol, tf, &v, &rco, &d) != 0 ||
          sw_image_compare(img, ref, &e, &d) != 0)
        goto fail;
    }
    if (s->json) {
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
               sw_partition_method_name(s->cluster.method ? s->cluster.method : SW_PARTITION_WEIGHTED),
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
    else if (!s->quiet && !s->json) {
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
  if (!s->quiet && !s->json && sw != NULL) {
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
