/* bench_int.h: what the files of `coordinator bench` share (private).
 *
 *   bench.c          the command: its options, the orbit, the references, and
 *                    which run it makes
 *   bench_util.c     small statistics, memory and progress helpers
 *   bench_time.c     the timed orbit of one renderer setting (serial)
 *   bench_report.c   its report: the table, the JSON lines, the CSV files
 *   bench_sweep.c    the sweep over the quality settings, with its plot (plot.h)
 *   bench_cluster.c  the orbit on a cluster, against the serial renderer
 */
#ifndef SW_BENCH_INT_H
#define SW_BENCH_INT_H

#include <stdio.h>
#include <sys/types.h>

#include "args.h"
#include "refcache.h"
#include "sw_image.h"
#include "sw_now.h"
#include "sw_renderer.h"
#include "sw_tf.h"
#include "sw_volume.h"
#ifdef SW_WITH_VOLPACK
#include "sw_volpack.h"
#endif

#define SW_BENCH_MAX_ELEV 16

/* One point of the renderer's quality settings. */
typedef struct sw_bench_knobs {
  char name[48];
  double supersample;
  int substeps;
  double stop_alpha;
  long tf_bins;
} sw_bench_knobs;

typedef struct sw_bench_args {
  sw_args s;                /* the options bench shares with render (args.h) */
  const char *cache, *csv, *plot;
  int views, with_volpack, sweep, no_reference;
  double elev[SW_BENCH_MAX_ELEV];
  int nelev;
  sw_bench_knobs knobs;     /* the renderer setting: s's, with the defaults filled in */
} sw_bench_args;

typedef struct sw_bench_spread {
  double min, median, max;
} sw_bench_spread;

/* One timed frame of the serial orbit. */
typedef struct sw_bench_frame {
  sw_view view;
  int axis;
  double ms, cpu_ms;         /* wall, and CPU of all the process's threads (sw_cpu_ms) */
  sw_composite_stats comp;
  sw_image_error err;
  double vp_ms, vp_cpu_ms;
  sw_image_error vp_err;
} sw_bench_frame;

/* The serial orbit with one setting. */
typedef struct sw_bench_run {
  sw_bench_knobs knobs;
  int status;               /* 0, or SW_EUNSUPPORTED when the setting was skipped */
  int threads;
  double preprocess_ms;     /* wall: renderer creation and the encodings */
  double preprocess_cpu_ms; /* the same span in CPU time */
  /* What a user waits for before the first image: creation and the first
   * view's encoding only (the lazy path), inside the span above. */
  int view_axis;            /* the first view's principal axis */
  double preprocess_view_ms, preprocess_view_cpu_ms;
  double classify_ms, encode_ms[3];
  size_t encode_bytes[3];
  size_t encode_cols[3];
  int lazy_axes;            /* encodings built during timed frames (should be 0) */
  sw_bench_frame *frames;
  /* Summaries over the frames. */
  sw_bench_spread ms, psnr, maxdiff, vp_ms, vp_psnr, vp_maxdiff, cpu_ms, vp_cpu_ms;
  double samples_per_s, run_pixels_per_s, ert_skipped;
  int per_axis[3];
} sw_bench_run;

/* What every run of one command shares: the scene, the orbit, the references. */
typedef struct sw_bench_ctx {
  const sw_bench_args *a;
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
  double vp_preprocess_ms, vp_preprocess_cpu_ms;
  size_t vp_bytes;
} sw_bench_ctx;

/* ---- bench.c ---- */

/* Min, median and max of v[0..n) (n >= 1), through a sorted copy. */
int sw_bench_spread_of(const double *v, int n, sw_bench_spread *s);
/* The median of v[0..n), which it sorts; NAN when n <= 0. */
double sw_bench_median(double *v, int n);
/* getrusage's peak resident set, and the resident memory now (flat over a
 * long run, or a leak). */
double sw_bench_peak_rss(void);
double sw_bench_rss(void);
double sw_bench_mib(double bytes);
/* CPU ms so far of every thread of process pid (its schedstat run times:
 * nanoseconds, where getrusage of a child counts only once it is reaped),
 * NAN when unreadable; and of the calling thread. */
double sw_bench_proc_cpu_ms(pid_t pid);
double sw_bench_thread_cpu_ms(void);
/* The wall clock (CLOCK_REALTIME) in ms since 1970: to place outside events
 * (a `date` in a script) on a run's sw_now_ms times. */
double sw_bench_unix_ms(void);
/* "bench: WHAT I/N" on a terminal's stderr, rewritten in place; and its end. */
void sw_bench_progress(const sw_bench_ctx *c, const char *what, int i, int n);
void sw_bench_progress_end(const sw_bench_ctx *c);

/* ---- bench_time.c ---- */

/* Renders the orbit with setting k: creation and every axis the orbit needs
 * first (preprocessing), one warm-up frame, then the timed frames,
 * alternating with VolPack when with_vp is set.  run->frames is the
 * caller's to free, whatever it returns. */
int sw_bench_time_orbit(sw_bench_ctx *c, const sw_bench_knobs *k, int with_vp,
                        const char *label, sw_bench_run *run, sw_diag *d);

/* ---- bench_report.c ---- */

void sw_bench_report_json(const sw_bench_ctx *c, const sw_bench_run *run,
                          const sw_refcache *rc, double load_ms, double ref_ms_median);
void sw_bench_report_table(const sw_bench_ctx *c, const sw_bench_run *run,
                           const sw_refcache *rc, double load_ms, double ref_ms_median,
                           int ref_threads);
/* --csv: one row per frame. */
int sw_bench_report_csv(const sw_bench_ctx *c, const sw_bench_run *run, const char *path,
                        sw_diag *d);
/* The sweep's CSV: one row per setting that ran, then VolPack (from runs[0])
 * and the reference when there are. */
int sw_bench_report_sweep_csv(const sw_bench_ctx *c, const sw_bench_run *runs, int nruns,
                              int threads, double ref_ms_median, const char *path, sw_diag *d);
/* A JSON string; and ,"key":v with JSON's null for a NaN or an infinity
 * (an exact match has infinite PSNR). */
void sw_bench_report_json_str(FILE *f, const char *s);
void sw_bench_report_json_num(FILE *f, const char *key, double v, const char *fmt);
/* A PSNR for the table: "-" (none), "inf" (exact) or "%.2f". */
void sw_bench_report_db(char *buf, size_t len, double db);

/* ---- bench_sweep.c ---- */

int sw_bench_sweep_run(sw_bench_ctx *c, const sw_refcache *rc, double ref_ms_median,
                       sw_diag *d);

/* ---- bench_cluster.c ---- */

/* Renders the orbit on the cluster, frame by frame after the serial
 * renderer, and reports both; fails (SW_EIO) when a frame differs or the
 * workers rendered nothing. */
int sw_bench_cluster_run(sw_bench_ctx *c, const sw_refcache *rc, double load_ms, sw_diag *d);

#endif
