/* args.h: the option parser that `coordinator render` and `bench` share.
 *
 * Both commands take the same scene, renderer, output and cluster options,
 * with the same meaning and the same messages; each adds its own.  The
 * parser runs getopt_long over the two tables together (so `--opt=value`,
 * `--opt value` and unambiguous abbreviations work alike in both), fills an
 * sw_args with the shared options and hands each of the command's own to a
 * callback.  Every usage message reads "coordinator CMD: what is wrong" on
 * stderr; the command then exits SW_EXIT_USAGE (sw_args_exit).
 */
#ifndef SW_ARGS_H
#define SW_ARGS_H

#include <getopt.h>

#include "cli.h"
#include "cluster.h"
#include "sw_camera.h"
#include "sw_tf.h"
#include "sw_volume.h"

/* The shared options' ids; a command numbers its own from SW_ARGS_OWN.
 * Every option has its own id: getopt_long takes an abbreviation that two
 * options with one id start with (--wor) for the first, not as ambiguous. */
enum {
  SW_ARGS_VOLUME = 256, SW_ARGS_TF, SW_ARGS_SIZE, SW_ARGS_ZOOM, SW_ARGS_SHADE,
  /* the raw-data options (sw_cli_volume_option), first to last */
  SW_ARGS_DIMS, SW_ARGS_TYPE, SW_ARGS_SPACING, SW_ARGS_ENDIAN, SW_ARGS_MAXVOX,
  SW_ARGS_THREADS, SW_ARGS_SUPER, SW_ARGS_SUBSTEPS, SW_ARGS_STOP, SW_ARGS_BINS,
  SW_ARGS_REFSTEP, SW_ARGS_JSON, SW_ARGS_QUIET,
  /* the cluster options (sw_cluster_cli_option), first to last */
  SW_ARGS_WORKERS, SW_ARGS_HOSTS, SW_ARGS_PARTITION, SW_ARGS_LISTEN, SW_ARGS_WORKER_PATH,
  SW_ARGS_REMOTE_WORKER, SW_ARGS_SLOW_WORKER, SW_ARGS_RESPAWN, SW_ARGS_PIPELINE,
  SW_ARGS_WARP_LATE, SW_ARGS_WARP, SW_ARGS_TRANSPORT, SW_ARGS_HEARTBEAT,
  /* the patient frame and window/level (issue 14) */
  SW_ARGS_ORIENT, SW_ARGS_UP, SW_ARGS_WINDOW, SW_ARGS_LEVEL, SW_ARGS_CROP, SW_ARGS_CLIP,
  SW_ARGS_MODE,
  SW_ARGS_HELP,
  SW_ARGS_OWN = 512
};

typedef struct sw_args {
  const char *cmd;          /* "render" or "bench": the messages' prefix */
  sw_cli_volume vol;        /* --volume and the raw-data options */
  const char *tf;           /* --tf */
  sw_view view;             /* --size, --zoom; 256x256, zoom 1 by default */
  int shade, threads, json, quiet;
  double supersample, stop_alpha, ref_step;   /* 0: not given (unless preset) */
  int substeps;
  long tf_bins;
  sw_cluster_opts cluster;
  int have_partition;
  int cluster_on;           /* --workers or --hosts: set by sw_args_finish */
  const char *orientation;  /* --orientation CODE (sw_orient_parse_code) */
  int has_up;               /* --up X,Y,Z */
  double up[3];
  int has_window, has_level;
  double window, level;     /* --window W --level L: the tf (sw_tf_window) */
  char tf_name[64];         /* "window W level L", a->tf then points here */
  int has_crop;             /* --crop x0:x1,y0:y1,z0:z1 (voxels, inclusive) */
  size_t crop_lo[3], crop_hi[3];
  int mode;                 /* --mode composite|mip|minip (sw_mip.h's sw_mode) */
  int crop_mm;              /* --crop in millimetres (sw_crop_mm_box): */
  double crop_mm_lo[3], crop_mm_hi[3];
  int nclip;                /* --clip PX,PY,PZ,NX,NY,NZ, up to SW_CLIP_MAX (sw_clip.h) */
  double clip_point[SW_CLIP_MAX][3], clip_normal[SW_CLIP_MAX][3];
} sw_args;

/* A command's own option `id` (its table's val) with its value (NULL for a
 * flag): 0, or -1 after a usage message. */
typedef int (*sw_args_own_fn)(void *ctx, int id, const char *arg);

/* Zeroes a and sets the defaults above; the command may then preset others
 * (bench's renderer setting). */
void sw_args_init(sw_args *a, const char *cmd);

/* Parses argv[1..argc) against the shared options and `own` (ended by a zero
 * entry, vals >= SW_ARGS_OWN, handled by own_fn).  Returns 0, 1 for --help
 * or -h, or -1 after a usage message: a bad value, an unknown or incomplete
 * option, or an argument that is not an option. */
int sw_args_parse(sw_args *a, const struct option *own, sw_args_own_fn own_fn, void *ctx,
                  int argc, char **argv);

/* After the command's own checks: the cluster options together
 * (sw_cluster_cli_check), cluster_on, the workers' --threads and --quiet,
 * and raw data's default type (uint8).  0, or -1 after a usage message. */
int sw_args_finish(sw_args *a);

/* Loads a->vol.spec and applies --orientation, --up, --clip and --crop to
 * it (the planes first: both are in the whole volume's millimetres). */
int sw_args_load_volume(const sw_args *a, sw_volume **out, sw_diag *d);

/* The transfer function: --window/--level, else --tf (a preset or file).
 * In MIP and MinIP the window's alpha is 1 (SCENE.md, "Projection modes"). */
int sw_args_tf(const sw_args *a, const sw_volume *vol, sw_tf **out, sw_diag *d);

/* Prints "coordinator CMD: " and the formatted message on stderr; returns -1. */
int sw_args_error(const sw_args *a, const char *fmt, ...)
#if defined(__GNUC__)
  __attribute__((format(printf, 2, 3)))
#endif
  ;

/* The exit status of a parse that ends the command: with parsed == 1 the help
 * is printed on stdout (SW_EXIT_OK), otherwise SW_EXIT_USAGE. */
int sw_args_exit(int parsed, const char *help);

#endif
