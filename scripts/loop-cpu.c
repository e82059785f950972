/* loop-cpu.c: the CPU budget of a loopback cluster frame, process by
 * process, against the serial renderer's own compositing and warp CPU on
 * the same views (README, issue 12, "The CPU budget of a loopback frame").
 *
 * bench's orbit (view i of N: azimuth 360 i / N, elevations 0, 30, 60,
 * -30), 2 local workers of 1 thread with D frames in flight (bench's
 * defaults), alternating with the serial renderer on 1 thread, round by
 * round.  One untimed round first, so that every axis's rows are on the
 * workers.  Per round and process the CPU time over the cluster's orbit
 * (every thread's, from /proc/PID/task/N/schedstat, in ns): the
 * coordinator's and each worker's, over the frames; the coordinator's
 * stages as the cluster reports them (wall ms, CPU on an idle core); each
 * frame's image compared with the serial one bit for bit (that memcmp's
 * CPU is taken off the coordinator's).
 *
 * With LOOPCPU_CTL set to a perf control fifo, the cluster's orbits are the
 * only spans recorded:
 *   mkfifo /tmp/ctl; perf record -e cpu-clock -F 4000 -D -1 --control=fifo:/tmp/ctl \
 *     -o perf.data -- env LOOPCPU_CTL=/tmp/ctl build/loop-cpu ...
 * then `perf report --sort pid,sym` splits each process by function.
 *
 *   make && cc -O2 -g -std=c11 -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE \
 *     -Icommon/base -Icommon/data -Icommon/render -Icommon/cluster -Icoordinator \
 *     -o build/loop-cpu scripts/loop-cpu.c build/release/libcoordinator.a \
 *     build/release/libshearwarp.a $(pkg-config --libs libuv zlib libsodium \
 *     libwebsockets libturbojpeg) -lm -pthread -lgdcmMSFF -lgdcmDSED -lgdcmDICT \
 *     -lgdcmIOD -lgdcmCommon -lnifti2 -lznz -lstdc++
 *   build/loop-cpu VOLUME TF SIZE SHADE VIEWS ROUNDS [WORKERS [DEPTH [WARP]]]
 *   (LOOPCPU_TRANSPORT=tcp, shm or auto: the strips' transport, --transport;
 *   WARP: auto, workers or coordinator; LOOPCPU_PIN=same or apart pins
 *   the processes, below)
 */
#define _GNU_SOURCE 1   /* sched_setaffinity */
#include <dirent.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "bench_int.h"   /* its CPU clocks and median */
#include "cluster.h"
#include "sw_now.h"
#include "sw_renderer.h"
#include "sw_tf.h"
#include "sw_volume.h"

static sw_diag d;
#define CK(x) do { if ((x) != 0) { fprintf(stderr, "%s: %s\n", #x, d.msg); exit(1); } } while (0)

/* Every thread of process pid on CPU cpu. */
static void
pin(pid_t pid, int cpu)
{
  char path[64];
  snprintf(path, sizeof path, "/proc/%d/task", (int)pid);
  DIR *dir = opendir(path);
  if (dir == NULL)
    return;
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  struct dirent *e;
  while ((e = readdir(dir)) != NULL)
    if (e->d_name[0] != '.' && sched_setaffinity(atoi(e->d_name), sizeof set, &set) != 0)
      perror("sched_setaffinity");
  closedir(dir);
}

static void
perf_ctl(const char *what)
{
  const char *ctl = getenv("LOOPCPU_CTL");
  if (ctl == NULL)
    return;
  FILE *f = fopen(ctl, "w");
  if (f != NULL) {
    fprintf(f, "%s\n", what);
    fclose(f);
  }
}

/* The two images are the same bit for bit. */
static int
same_image(const sw_image *a, const sw_image *b)
{
  size_t n = (size_t)a->width * (size_t)a->height * (size_t)a->channels * sizeof(float);
  return a->width == b->width && a->height == b->height && a->channels == b->channels &&
         memcmp(a->px, b->px, n) == 0;
}

int
main(int argc, char **argv)
{
  if (argc < 7) {
    fprintf(stderr, "usage: %s VOLUME TF SIZE SHADE VIEWS ROUNDS [WORKERS [DEPTH [WARP]]]\n", argv[0]);
    return 2;
  }
  const int size = atoi(argv[3]), shade = atoi(argv[4]), n = atoi(argv[5]);
  const int rounds = atoi(argv[6]), nw = argc > 7 ? atoi(argv[7]) : 2;
  const int depth = argc > 8 ? atoi(argv[8]) : 3;
  const char *warp = argc > 9 ? argv[9] : "auto";
  sw_volume *vol;
  sw_tf *tf;
  CK(sw_volume_load(&vol, argv[1], NULL, &d));
  CK(sw_tf_preset(&tf, argv[2], vol->vmin, vol->vmax, &d));
  sw_render_opts ro = { .shade = shade, .threads = 1 };
  sw_renderer *serial, *coord;
  CK(sw_renderer_create(&serial, vol, tf, &ro, &d));
  ro.threads = 0;
  CK(sw_renderer_create(&coord, vol, tf, &ro, &d));
  sw_view *views = calloc((size_t)n, sizeof *views);
  sw_image **simg = calloc((size_t)n, sizeof *simg);
  const double el[4] = { 0, 30, 60, -30 };
  for (int i = 0; i < n; i++) {
    views[i] = (sw_view){ 360.0 * i / n, el[i % 4], size, size, 1.0 };
    sw_factor f;
    CK(sw_renderer_factor(coord, &views[i], &f, NULL, &d));
    CK(sw_renderer_prepare_axis(serial, f.axis, &d));
  }
  uv_loop_t loop;
  uv_loop_init(&loop);
  sw_cluster_opts co = { .method = SW_PARTITION_WEIGHTED, .workers = nw, .threads = 1,
                         .worker_path = "bin/worker", .pipeline = depth, .quiet = 1,
                         .warp = !strcmp(warp, "workers")       ? SW_CLUSTER_WARP_WORKERS
                                 : !strcmp(warp, "coordinator") ? SW_CLUSTER_WARP_COORDINATOR
                                                                : SW_CLUSTER_WARP_AUTO };
  /* LOOPCPU_TRANSPORT=tcp|shm|auto (--transport; default auto). */
  const char *tr = getenv("LOOPCPU_TRANSPORT");
  co.transport = tr && !strcmp(tr, "tcp")   ? SW_CLUSTER_TRANSPORT_TCP
                 : tr && !strcmp(tr, "shm") ? SW_CLUSTER_TRANSPORT_SHM
                                            : SW_CLUSTER_TRANSPORT_AUTO;
  sw_cluster *cl;
  CK(sw_cluster_create(&cl, &loop, coord, &co, &d));
  pid_t wp[8];
  for (int k = 0; k < nw && k < 8; k++)
    wp[k] = sw_cluster_pid(cl, k);
  /* LOOPCPU_PIN=same: every process on CPU 0; apart: the coordinator on
   * 0, worker k on (k + 1) mod 2 (where the scheduler may put them). */
  const char *pinning = getenv("LOOPCPU_PIN");
  if (pinning != NULL) {
    int apart = !strcmp(pinning, "apart");
    pin(getpid(), 0);
    for (int k = 0; k < nw && k < 8; k++)
      pin(wp[k], apart ? (k + 1) % 2 : 0);
  }
  sw_image *cimg = NULL;
  double *ms = calloc((size_t)n * (size_t)rounds, sizeof *ms);
  double *tmp = calloc((size_t)n * (size_t)rounds, sizeof *tmp);
  sw_cluster_frame_stats *st = calloc((size_t)n * (size_t)rounds, sizeof *st);
  double s_comp = 0, s_warp = 0, s_wall = 0, s_cpu = 0, c_cpu = 0, w_cpu[8] = { 0 }, c_wall = 0;
  int same = 0, frames = 0;
  double check_ms = 0;   /* comparing images, in the coordinator's CPU: not the cluster's */
  for (int r = -1; r < rounds; r++) {
    /* The serial orbit: its compositing and warp CPU (one thread); in the
     * perf record too with LOOPCPU_SERIAL set (its symbols are then the
     * coordinator process's compositing). */
    const int perf_serial = r >= 0 && getenv("LOOPCPU_SERIAL") != NULL;
    if (perf_serial)
      perf_ctl("enable");
    for (int i = 0; i < n; i++) {
      double c0 = sw_bench_proc_cpu_ms(getpid()), t0 = sw_now_ms();
      CK(sw_renderer_render(serial, &views[i], &simg[i], &d));
      const sw_render_stats *rs = sw_renderer_stats(serial);
      if (r >= 0) {
        s_wall += sw_now_ms() - t0;
        s_cpu += sw_bench_proc_cpu_ms(getpid()) - c0;
        s_comp += rs->composite_cpu_ms;
        s_warp += rs->warp_cpu_ms;
      }
      sw_cluster_poll(cl);
    }
    if (perf_serial)
      perf_ctl("disable");
    /* The cluster's orbit, pipelined as bench runs it. */
    double cc0 = sw_bench_proc_cpu_ms(getpid()), wc0[8], t0 = sw_now_ms(), tp = t0;
    for (int k = 0; k < nw; k++)
      wc0[k] = sw_bench_proc_cpu_ms(wp[k]);
    if (r >= 0)
      perf_ctl("enable");
    int next = 0;
    for (int i = 0; i < n; i++) {
      while (next < n && sw_cluster_in_flight(cl) < sw_cluster_depth(cl))
        CK(sw_cluster_submit(cl, &views[next++], &d));
      sw_cluster_frame_stats fs;
      CK(sw_cluster_collect(cl, &cimg, &fs, &d));
      double now = sw_now_ms();
      if (r >= 0) {
        ms[r * n + i] = now - tp;
        st[r * n + i] = fs;
        double k0 = sw_bench_thread_cpu_ms();
        same += same_image(cimg, simg[i]);
        check_ms += sw_bench_thread_cpu_ms() - k0;
        frames++;
      }
      tp = now;
    }
    if (r >= 0) {
      perf_ctl("disable");
      c_wall += sw_now_ms() - t0;
      c_cpu += sw_bench_proc_cpu_ms(getpid()) - cc0 - check_ms;
      check_ms = 0;
      for (int k = 0; k < nw; k++)
        w_cpu[k] += sw_bench_proc_cpu_ms(wp[k]) - wc0[k];
    }
  }
  const double F = frames;
  printf("views %d x %d rounds, %d workers, depth %d, warp %s, transport %s; %d of %d frames "
         "bit-identical\n", n, rounds, nw, depth, warp, sw_cluster_transport(cl), same, frames);
  printf("serial 1 thread, per frame: wall %.2f ms, CPU %.2f (compositing %.2f, warp %.2f)\n",
         s_wall / F, s_cpu / F, s_comp / F, s_warp / F);
  double wsum = 0;
  for (int k = 0; k < nw; k++)
    wsum += w_cpu[k];
  printf("cluster, per frame: wall %.2f ms (median %.2f); CPU coordinator %.2f", c_wall / F,
         sw_bench_median(memcpy(tmp, ms, (size_t)frames * sizeof *tmp), frames), c_cpu / F);
  for (int k = 0; k < nw; k++)
    printf(", worker %d %.2f", k, w_cpu[k] / F);
  printf("; all %.2f (serial %.2f: %+.2f)\n", (c_cpu + wsum) / F, s_cpu / F,
         (c_cpu + wsum - s_cpu) / F);
  /* The coordinator's stages as the cluster reports them (wall, means). */
  double plan = 0, merge = 0, cwarp = 0, render = 0, bwarp = 0, from = 0, to = 0;
  for (int i = 0; i < frames; i++) {
    plan += st[i].plan_ms;
    merge += st[i].merge_ms;
    cwarp += st[i].warp_ms;
    bwarp += st[i].band_warp_ms;
    from += (double)st[i].bytes_from;
    to += (double)st[i].bytes_to;
    for (int k = 0; k < st[i].nworkers && k < SW_CLUSTER_REPORT_MAX; k++)
      render += st[i].w[k].render_ms;
  }
  printf("stages, means (wall ms): coordinator plan %.2f, decode+merge %.2f, warp %.2f; workers' "
         "reported render (+ previous answer's encode) %.2f, band warps %.2f; KiB back %.1f, to %.1f\n",
         plan / F, merge / F, cwarp / F, render / F, bwarp / F, from / F / 1024, to / F / 1024);
  sw_cluster_free(cl);
  uv_run(&loop, UV_RUN_NOWAIT);
  uv_loop_close(&loop);
  for (int i = 0; i < n; i++)
    sw_image_free(simg[i]);
  free(simg);
  sw_image_free(cimg);
  sw_renderer_free(serial);
  sw_renderer_free(coord);
  sw_tf_free(tf);
  sw_volume_free(vol);
  free(views);
  free(ms);
  free(tmp);
  free(st);
  return same == frames ? 0 : 1;
}
