/* test_cluster.c: the cluster over real sockets on localhost.
 *
 * The coordinator's cluster (libcoordinator, coordinator/cluster.h)
 * listens on 127.0.0.1 port 0 and forks real workers from $SW_BIN/worker
 * (tests/run.sh sets SW_BIN).  Every image must be the serial renderer's bit
 * for bit: for 1-8 workers and each sheared method, with a worker slowed,
 * killed between frames or during one, stopped (overdue strips), with every
 * worker gone, with a worker joining mid-orbit, with a wrong secret and
 * with garbage on the port.
 */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE   /* pipe2 */
#endif
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "cluster.h"
#include "launch.h"
#include "sw_auth.h"
#include "sw_mip.h"
#include "sw_shmring.h"

#include "sw_test.h"
#include "sw_now.h"

typedef struct {
  sw_volume *vol;
  sw_tf *tf;
  sw_renderer *serial, *coord;
  uv_loop_t loop;
  sw_cluster *cl;
} fixture;

static char worker_path[4096];

/* $SW_BIN/worker, or the test is skipped (run it through `make test`). */
static const char *
find_worker(void)
{
  const char *bin = getenv("SW_BIN");
  snprintf(worker_path, sizeof worker_path, "%s/worker", bin != NULL ? bin : "bin");
  struct stat sb;
  if (stat(worker_path, &sb) != 0 || !(sb.st_mode & S_IXUSR)) {
    print_message("  no worker at %s (set SW_BIN); skipped\n", worker_path);
    skip();
  }
  return worker_path;
}

/* The serial renderer and the coordinator's over fx's volume and tf, and
 * the loop; encoded: every axis built first. */
static void
fixture_renderers(fixture *fx, const sw_render_opts *o, int encoded)
{
  sw_diag d = { "" };
  assert_int_equal(sw_renderer_create(&fx->serial, fx->vol, fx->tf, o, &d), 0);
  assert_int_equal(sw_renderer_create(&fx->coord, fx->vol, fx->tf, o, &d), 0);
  for (int a = 0; encoded && a < 3; a++) {
    assert_int_equal(sw_renderer_prepare_axis(fx->serial, a, &d), 0);
    assert_int_equal(sw_renderer_prepare_axis(fx->coord, a, &d), 0);
  }
  assert_int_equal(uv_loop_init(&fx->loop), 0);
}

static void
fixture_scene_stop(fixture *fx, size_t n, int shade, int substeps, double stop_alpha)
{
  memset(fx, 0, sizeof *fx);
  sw_diag d = { "" };
  assert_int_equal(sw_volume_phantom(&fx->vol, n, &d), 0);
  const char *t = "0 0 0 0 0\n30 0 0.2 0.3 0.9\n60 0.1 1 0.7 0.3\n255 0.6 1 1 1\n";
  assert_int_equal(sw_tf_parse(&fx->tf, t, strlen(t), "t.tf", &d), 0);
  sw_render_opts o = { .shade = shade, .substeps = substeps, .supersample = 1.5, .threads = 1,
                       .stop_alpha = stop_alpha };
  fixture_renderers(fx, &o, 0);
}

/* A real scan of the data folder with a transfer-function preset (the test
 * is skipped without the folder, as sw_test_data_path says). */
static void
fixture_scene_file(fixture *fx, const char *name, const char *tf, int shade)
{
  memset(fx, 0, sizeof *fx);
  sw_diag d = { "" };
  const char *path = sw_test_data_path(name);
  if (sw_volume_load(&fx->vol, path, NULL, &d) != 0)
    fail_msg("%s", d.msg);
  assert_int_equal(sw_tf_from_spec(&fx->tf, tf, fx->vol->vmin, fx->vol->vmax, &d), 0);
  sw_render_opts o = { .shade = shade, .threads = 1 };
  /* Encoded before the workers start, as bench does: seconds of it in a
   * frame would pass their 4 s peer timeout on a loaded machine. */
  fixture_renderers(fx, &o, 1);
}

static void
fixture_scene(fixture *fx, size_t n, int shade, int substeps)
{
  fixture_scene_stop(fx, n, shade, substeps, 0.0);
}

static void
fixture_start(fixture *fx, sw_cluster_opts *o)
{
  sw_diag d = { "" };
  o->worker_path = find_worker();
  o->quiet = 1;
  if (o->threads == 0)
    o->threads = 1;
  if (sw_cluster_create(&fx->cl, &fx->loop, fx->coord, o, &d) != 0)
    fail_msg("cluster: %s", d.msg);
  assert_int_equal(sw_cluster_workers(fx->cl), o->workers);
}

static void
fixture_free(fixture *fx)
{
  sw_cluster_free(fx->cl);
  fx->cl = NULL;
  /* Every handle was closed (and freed in its close callback). */
  assert_int_equal(uv_loop_close(&fx->loop), 0);
  sw_renderer_free(fx->serial);
  sw_renderer_free(fx->coord);
  sw_tf_free(fx->tf);
  sw_volume_free(fx->vol);
}

/* One frame through the cluster, checked against the serial renderer. */
static void
frame_ok(fixture *fx, const sw_view *v, sw_cluster_frame_stats *st)
{
  sw_diag d = { "" };
  sw_image *img = NULL, *ref = NULL;
  sw_cluster_frame_stats local;
  if (sw_cluster_render(fx->cl, v, &img, st ? st : &local, &d) != 0)
    fail_msg("render: %s", d.msg);
  assert_int_equal(sw_renderer_render(fx->serial, v, &ref, &d), 0);
  assert_int_equal(img->width, ref->width);
  assert_int_equal(img->height, ref->height);
  assert_int_equal(img->channels, ref->channels);
  assert_memory_equal(ref->px, img->px,
                      sizeof(float) * (size_t)img->width * (size_t)img->height * (size_t)img->channels);
  sw_image_free(img);
  sw_image_free(ref);
}

static void
test_bit_identical(void **state)
{
  (void)state;
  const int counts[] = { 1, 2, 3, 4, 5, 8 };
  const sw_partition_method methods[] = { SW_PARTITION_M3, SW_PARTITION_M4, SW_PARTITION_WEIGHTED };
  const double views[][2] = { { 30, 20 }, { 135, -50 }, { 45, 90 } };
  for (size_t mi = 0; mi < 3; mi++) {
    for (size_t ci = 0; ci < 6; ci++) {
      fixture fx;
      fixture_scene(&fx, 40, (int)(ci % 2), ci == 5 ? 2 : 1);
      /* Strips through the shared rings (the default for forked workers),
       * and over TCP for one count of each method; 1-4 workers answer in
       * STRIPs that the coordinator merges and warps as they come, 5 and 8
       * as --warp auto has them. */
      const int tcp = ci == 2;
      sw_cluster_opts o = { .method = methods[mi], .workers = counts[ci],
                            .transport = tcp ? SW_CLUSTER_TRANSPORT_TCP : 0,
                            .warp = counts[ci] <= 4 ? SW_CLUSTER_WARP_COORDINATOR : 0 };
      fixture_start(&fx, &o);
      assert_string_equal(sw_cluster_transport(fx.cl), tcp ? "tcp" : "shm");
      for (size_t vi = 0; vi < 3; vi++) {
        sw_view v = { views[vi][0], views[vi][1], 64, 48, 1.0 };
        sw_cluster_frame_stats st;
        frame_ok(&fx, &v, &st);
        assert_int_equal(st.serial, 0);
        assert_int_equal(st.dropped, 0);
        assert_int_equal(st.nworkers, counts[ci]);
        assert_true(tcp ? st.strips_tcp > 0 : st.strips_shm > 0);
        assert_int_equal(tcp ? st.strips_shm : st.strips_tcp, 0);
        int rows = 0;
        uint64_t to = 0, from = 0;
        for (int k = 0; k < st.nworkers; k++) {
          rows += st.w[k].rows;
          to += st.w[k].bytes_to;
          from += st.w[k].bytes_from;
        }
        assert_true(rows > 0);
        assert_true(to == st.bytes_to && to > 0);
        assert_true(from == st.bytes_from && from > 0);
        assert_true(st.imbalance >= 1.0);
        assert_true(st.total_ms >= st.warp_ms);
      }
      fixture_free(&fx);
    }
  }
}

/* m1 (slice partition, power-of-two counts, binary swap among the workers
 * over their peer connections) and m2 (volume partition) over sockets:
 * partial images composited with "over" agree to 1e-6 with the serial
 * renderer without early ray termination. */
static void
test_partial_methods(void **state)
{
  (void)state;
  const int counts[] = { 1, 2, 3, 4, 5, 8 };
  const double views[][2] = { { 30, 20 }, { 135, -50 }, { 45, 90 } };
  for (int mi = 0; mi < 2; mi++) {
    sw_partition_method method = mi == 0 ? SW_PARTITION_M1 : SW_PARTITION_M2;
    for (size_t ci = 0; ci < 6; ci++) {
      if (method == SW_PARTITION_M1 && (counts[ci] & (counts[ci] - 1)) != 0)
        continue;
      fixture fx;
      fixture_scene_stop(&fx, 40, (int)(ci % 2), 1, 1.0);
      sw_cluster_opts o = { .method = method, .workers = counts[ci] };
      fixture_start(&fx, &o);
      double worst = 0.0;
      for (size_t vi = 0; vi < 3; vi++) {
        sw_view v = { views[vi][0], views[vi][1], 64, 48, 1.0 };
        sw_diag d = { "" };
        sw_image *img = NULL, *ref = NULL;
        sw_cluster_frame_stats st;
        if (sw_cluster_render(fx.cl, &v, &img, &st, &d) != 0)
          fail_msg("render: %s", d.msg);
        assert_int_equal(st.swapped, method == SW_PARTITION_M1);
        assert_int_equal(st.dropped, 0);
        assert_int_equal(sw_renderer_render(fx.serial, &v, &ref, &d), 0);
        for (int i = 0; i < img->width * img->height * img->channels; i++) {
          double e = fabs((double)img->px[i] - (double)ref->px[i]);
          worst = e > worst ? e : worst;
        }
        sw_image_free(img);
        sw_image_free(ref);
      }
      print_message("  %s, %d workers: largest difference %.2g\n", sw_partition_method_name(method),
                    counts[ci], worst);
      assert_true(worst <= 1e-6);
      fixture_free(&fx);
    }
  }
}

/* Built with AddressSanitizer. */
static int
sanitized(void)
{
#if defined(__SANITIZE_ADDRESS__)
  return 1;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
  return 1;
#else
  return 0;
#endif
#else
  return 0;
#endif
}

/* Whether wall-clock times can be judged here (a slowed worker's true
 * ratio, a run with no straggler): not under AddressSanitizer (a render's
 * time is mostly the sanitizer's, the slowed worker's added sleep is not),
 * nor when other jobs load the machine past its cores (the slowed worker
 * sleeps, the other competes); says why not. */
static int
wall_speeds_true(const char *what)
{
  double load[1] = { 0 };
  long cores = sysconf(_SC_NPROCESSORS_ONLN);
  if (sanitized()) {
    print_message("  built with AddressSanitizer: the %s check is skipped\n", what);
    return 0;
  }
  if (getloadavg(load, 1) == 1 && load[0] > (double)cores) {
    print_message("  load average %.1f on %ld cores: the %s check is skipped\n", load[0],
                  cores, what);
    return 0;
  }
  return 1;
}

/* The median of x[0..n) (n >= 1); sorts x. */
static double
median(double *x, int n)
{
  for (int i = 1; i < n; i++)
    for (int j = i; j > 0 && x[j - 1] > x[j]; j--) {
      double t = x[j];
      x[j] = x[j - 1];
      x[j - 1] = t;
    }
  return n % 2 ? x[n / 2] : 0.5 * (x[n / 2 - 1] + x[n / 2]);
}

/* One worker of two renders 2x slower: once the speeds are measured,
 * weighted strips carry work in proportion to the measured speeds, within
 * 10%, and the measured speeds come near the true 2:1 (within 20%: the
 * wall clock of a shared 2-core box).  The work
 * (sw_cengine_strip_cost: samples, rows, runs and scanlines, sw_cost.h)
 * counts samples without early ray termination, so this test turns it
 * off: with it, the time per counted sample differs from strip to strip,
 * and strips balanced in time (what weighted aims at, the imbalance
 * figure) are not exactly balanced in counted work. */
static void
test_heterogeneous(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene_stop(&fx, 96, 0, 1, 1.0);
  sw_cluster_opts o = { .method = SW_PARTITION_WEIGHTED, .workers = 2, .slow_index = 1,
                        .slow_factor = 2.0 };
  fixture_start(&fx, &o);
  sw_view v = { 30, 20, 160, 160, 1.0 };
  sw_cluster_frame_stats st;
  /* Frames 2..9: their median share, so that one frame disturbed by the
   * machine's other load does not decide.  planned: the share the speeds
   * measured so far ask for (what the partition must honour); ideal: 2/3. */
  double shares[8], planned[8], times[8];
  int n = 0;
  for (int f = 0; f < 10; f++) {
    v.azimuth = 30 + f;
    int fast = sw_cluster_worker_id(fx.cl, 0), slow = sw_cluster_worker_id(fx.cl, 1);
    double sf = sw_cengine_speed(sw_cluster_engine(fx.cl), fast);
    double ss = sw_cengine_speed(sw_cluster_engine(fx.cl), slow);
    frame_ok(&fx, &v, &st);
    assert_int_equal(st.nworkers, 2);
    if (f == 1)   /* the cost's fit, started at this frame, lands at the next */
      sw_cengine_cost_settle(sw_cluster_engine(fx.cl));
    double cost[2] = { 0, 0 }, ms[2] = { 0, 0 };
    for (int k = 0; k < 2; k++) {
      cost[st.w[k].id == fast ? 0 : 1] += st.w[k].cost;
      ms[st.w[k].id == fast ? 0 : 1] += st.w[k].render_ms;
    }
    double share = cost[0] / (cost[0] + cost[1]);
    print_message("  frame %d: fast worker's share of the work %.3f (ideal 0.667, measured "
                  "speeds ask %.3f), imbalance %.2f\n", f, share, sf / (sf + ss), st.imbalance);
    if (f >= 2) {
      planned[n] = share / (sf / (sf + ss));
      times[n] = ms[1] / ms[0];
      shares[n++] = share;
    }
  }
  double med = median(shares, n), tmed = median(times, n);
  print_message("  median share %.3f; the slowed worker's render time over the other's: "
                "median %.2f\n", med, tmed);
  for (int i = 0; i < n; i++)
    assert_true(planned[i] > 0.9 && planned[i] < 1.1);
  if (wall_speeds_true("true 2:1 speeds")) {
    /* The 10% the issue asks for is the check above: strips in proportion
     * to the speeds as measured.  Whether the speeds are the true ones is
     * judged in counted work and in time.  The work is weighted's cost
     * (sw_cost.h: samples, rows walked, runs, scanlines, measured on the
     * coordinator's renderer), so that a sample in the sparse strip the
     * slowed worker gets counts what it costs: the fast worker's share
     * within 20% of the true 2:1 (two workers and this process share 2
     * cores).  Balanced, the render times are within 1.5x; an equal split
     * (speeds not used or not measured) makes the slowed one 2.5-3x
     * slower. */
    assert_true(tmed > 1.0 / 1.5 && tmed < 1.5);
    /* The counted work follows the true speeds only as well as the cost's
     * fit, which the coordinator times on its own renderer: on a quiet
     * machine it held (0.66-0.75), at load 2 on 2 cores it gave 0.80-0.87
     * with the times still balanced, so it is judged only when half the
     * cores are idle. */
    double load[1] = { 0 };
    if (getloadavg(load, 1) == 1 && load[0] <= 0.5 * (double)sysconf(_SC_NPROCESSORS_ONLN))
      assert_true(med > 0.667 * 0.8 && med < 0.667 * 1.2);
    else
      print_message("  load average %.1f: the counted-work check is skipped\n", load[0]);
  }
  fixture_free(&fx);
}

/* A quiet run declares no straggler (issue 12 item 5): bonsai, ct-skin,
 * shaded (early termination on: the time per counted sample differs by
 * 2-7x between the halves of a frame and by 5x from view to view), the
 * bench's orbit over all three axes, 2 workers of 1 thread.  Before, with
 * re-issue past 3x the expected time alone, this re-issued 2-4 strips a
 * run (`bench` on this machine); now re-issue needs the worker silent, or
 * late against what the others took on the same frame, and none fires.
 * Every frame is the serial one. */
static void
test_quiet_orbit(void **state)
{
  (void)state;
  if (sanitized()) {
    /* A shaded bonsai frame under AddressSanitizer on a loaded 2-core box
     * can keep the coordinator from its loop past the workers' 4 s peer
     * timeout: the rule is timing, which the other builds check. */
    print_message("  built with AddressSanitizer: skipped\n");
    skip();
  }
  fixture fx;
  fixture_scene_file(&fx, "bonsai.nhdr", "ct-skin", 1);
  sw_cluster_opts o = { .method = SW_PARTITION_WEIGHTED, .workers = 2 };
  fixture_start(&fx, &o);
  sw_cluster_frame_stats st;
  const double elev[4] = { 0, 30, 60, -30 };
  int reissued = 0, axes[3] = { 0, 0, 0 };
  const int views = 16;
  for (int i = -1; i < views; i++) {   /* -1: the warm-up frame */
    sw_view v = { 360.0 * (i < 0 ? 0 : i) / views, elev[(i < 0 ? 0 : i) % 4], 96, 96, 1.0 };
    frame_ok(&fx, &v, &st);
    assert_int_equal(st.dropped, 0);
    assert_int_equal(st.serial, 0);
    if (i >= 1)
      reissued += st.reissued;
    axes[st.axis]++;
  }
  print_message("  %d views (x/y/z %d/%d/%d): %d re-issued\n", views + 1, axes[0], axes[1],
                axes[2], reissued);
  assert_true(axes[0] > 0 && axes[1] > 0 && axes[2] > 0);
  /* A machine loaded past its cores deschedules a worker for longer than
   * any rule can tell from a straggler: "quiet" needs a quiet box. */
  if (wall_speeds_true("no re-issue"))
    assert_int_equal(reissued, 0);
  fixture_free(&fx);
}

/* A worker 4x slower (worker --slow 4, as a 25% CPU quota): weighted gives
 * it about a quarter of the other's work, from speeds measured on the
 * frames' own strips, and re-issues nothing once they are measured: the
 * weights move, not the straggler rule.  Early termination is off, as in
 * test_heterogeneous, so that counted work is time. */
static void
test_slow_quarter(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene_stop(&fx, 96, 0, 1, 1.0);
  sw_cluster_opts o = { .method = SW_PARTITION_WEIGHTED, .workers = 2, .slow_index = 1,
                        .slow_factor = 4.0 };
  fixture_start(&fx, &o);
  sw_view v = { 30, 20, 160, 160, 1.0 };
  sw_cluster_frame_stats st;
  double shares[10], times[10];
  int n = 0, reissued = 0;
  for (int f = 0; f < 12; f++) {
    v.azimuth = 30 + 2 * f;
    int slow = sw_cluster_worker_id(fx.cl, 1);
    frame_ok(&fx, &v, &st);
    assert_int_equal(st.dropped, 0);
    if (f == 1)   /* the cost's fit, started at this frame, lands at the next */
      sw_cengine_cost_settle(sw_cluster_engine(fx.cl));
    double cost[2] = { 0, 0 }, ms[2] = { 0, 0 };
    for (int k = 0; k < st.nworkers; k++) {
      cost[st.w[k].id == slow ? 1 : 0] += st.w[k].cost;
      ms[st.w[k].id == slow ? 1 : 0] += st.w[k].render_ms;
    }
    if (f >= 2) {
      reissued += st.reissued;
      shares[n] = cost[1] / cost[0];
      times[n++] = ms[1] / ms[0];
    }
  }
  double med = median(shares, n), tmed = median(times, n);
  print_message("  the slowed worker's work over the other's: median %.3f (true 0.25), "
                "its render time over the other's: median %.2f; %d re-issued\n", med, tmed,
                reissued);
  assert_true(med < 0.5);   /* the weights moved */
  if (wall_speeds_true("true 4:1 speeds")) {
    assert_int_equal(reissued, 0);
    /* Judged in time: balanced, the render times are within 2x of each
     * other; equal shares make it 5-7x.  Not in counted work: the sparse
     * bottom strip the slowed worker gets costs 1.5-2.7x more per sample
     * than the other's, and the fitted cost (sw_cost.h) does not bring
     * its counted work to the true quarter (0.112 idle in CI, 0.011-0.030
     * at load 13-16); the median is printed above. */
    assert_true(tmed > 0.5 && tmed < 2.0);
  }
  fixture_free(&fx);
}

static void
kill_and_reap(fixture *fx, int i, int sig)
{
  pid_t pid = sw_cluster_pid(fx->cl, i);
  assert_true(pid > 0);
  assert_int_equal(kill(pid, sig), 0);
}

static void
test_kill_between_frames(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene(&fx, 40, 1, 1);
  sw_cluster_opts o = { .method = SW_PARTITION_WEIGHTED, .workers = 3 };
  fixture_start(&fx, &o);
  sw_view v = { 70, 10, 64, 48, 1.0 };
  sw_cluster_frame_stats st;
  frame_ok(&fx, &v, &st);
  assert_int_equal(st.nworkers, 3);
  kill_and_reap(&fx, 1, SIGKILL);
  usleep(20000);
  for (int f = 0; f < 3; f++) {
    v.azimuth += 5;
    frame_ok(&fx, &v, &st);
    assert_int_equal(st.serial, 0);
  }
  assert_int_equal(st.nworkers, 2);
  assert_int_equal(sw_cluster_workers(fx.cl), 2);
  fixture_free(&fx);
}

typedef struct {
  fixture *fx;
  int victim, sig;
  uint32_t frame;
} hook_ctx;

static void
kill_hook(void *arg, sw_cluster *cl, uint32_t frame)
{
  hook_ctx *h = arg;
  if (frame != h->frame)
    return;
  assert_int_equal(kill(sw_cluster_pid(cl, h->victim), h->sig), 0);
}

/* SIGKILL during a frame: the worker has its FRAME (slowed, so it is still
 * rendering); its strips are planned again over the others. */
static void
test_kill_during_frame(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene(&fx, 40, 0, 1);
  hook_ctx h = { &fx, 2, SIGKILL, 2 };
  /* m3 gives the slowed worker its third of the scanlines whatever its
   * speed, so it is still rendering when it dies. */
  sw_cluster_opts o = { .method = SW_PARTITION_M3, .workers = 3, .slow_index = 2,
                        .slow_factor = 50.0, .frame_hook = kill_hook, .hook_arg = &h,
                        .warp = SW_CLUSTER_WARP_COORDINATOR };
  fixture_start(&fx, &o);
  sw_view v = { 200, -20, 64, 48, 1.0 };
  sw_cluster_frame_stats st;
  frame_ok(&fx, &v, &st);
  v.azimuth += 3;
  frame_ok(&fx, &v, &st);
  assert_int_equal(st.nworkers, 3);
  assert_int_equal(st.dropped, 1);
  assert_int_equal(st.serial, 0);
  v.azimuth += 3;
  frame_ok(&fx, &v, &st);
  assert_int_equal(st.nworkers, 2);
  fixture_free(&fx);
}

/* SIGSTOP during a frame, re-issue off: nothing closes, the strips are
 * overdue after the deadline (here 200 ms) and are planned again. */
static void
test_hung_worker(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene(&fx, 40, 0, 1);
  hook_ctx h = { &fx, 0, SIGSTOP, 2 };
  sw_cluster_opts o = { .method = SW_PARTITION_M4, .workers = 2, .deadline_min_ms = 200,
                        .reissue_factor = -1,   /* the deadline alone */
                        .slow_index = 0, .slow_factor = 50.0, .frame_hook = kill_hook, .hook_arg = &h };
  fixture_start(&fx, &o);
  sw_view v = { 10, 40, 64, 48, 1.0 };
  sw_cluster_frame_stats st;
  frame_ok(&fx, &v, &st);
  v.azimuth += 2;
  frame_ok(&fx, &v, &st);
  print_message("  frame with a stopped worker: %.0f ms\n", st.total_ms);
  assert_int_equal(st.dropped, 1);
  /* Dropped on its deadline, max(200 ms, 10 x its expected time): that time
   * follows the speeds measured on a machine that may be loaded. */
  assert_true(st.total_ms >= 200 && st.total_ms < 5000);
  kill(sw_cluster_pid(fx.cl, 0), SIGKILL);
  kill(sw_cluster_pid(fx.cl, 0), SIGCONT);
  fixture_free(&fx);
}

/* Pipelined frames (sw_cluster_submit/collect) with faults: for every
 * partition method, an orbit with up to 3 frames in flight; a worker is
 * SIGKILLed with frames in flight, another SIGSTOPped later.  Every frame
 * comes out, in order, and is the serial image (m1/m2 within 1e-6 with
 * stop_alpha 1); m1 stays at depth 1. */
static void
test_pipelined_faults(void **state)
{
  (void)state;
  const sw_partition_method methods[] = { SW_PARTITION_M3, SW_PARTITION_M4,
                                          SW_PARTITION_WEIGHTED, SW_PARTITION_M2,
                                          SW_PARTITION_M1 };
  for (size_t mi = 0; mi < sizeof methods / sizeof methods[0]; mi++) {
    const sw_partition_method m = methods[mi];
    const int partial = m == SW_PARTITION_M1 || m == SW_PARTITION_M2;
    fixture fx;
    fixture_scene_stop(&fx, 40, 1, 1, 1.0);
    hook_ctx hk = { &fx, 1, SIGKILL, 5 };
    /* m3 and weighted: STRIPs through the rings, warped as they come,
     * with frames in flight; m4 as --warp auto has it. */
    sw_cluster_opts o = { .method = m, .workers = m == SW_PARTITION_M1 ? 4 : 3,
                          .pipeline = 3, .slow_index = 1, .slow_factor = 4.0,
                          .deadline_min_ms = 300, .frame_hook = kill_hook, .hook_arg = &hk,
                          .warp = m == SW_PARTITION_M3 || m == SW_PARTITION_WEIGHTED
                                  ? SW_CLUSTER_WARP_COORDINATOR : 0 };
    fixture_start(&fx, &o);
    assert_int_equal(sw_cluster_depth(fx.cl), m == SW_PARTITION_M1 ? 1 : 3);
    enum { N = 14 };
    sw_view views[N];
    for (int i = 0; i < N; i++)
      views[i] = (sw_view){ 20.0 + 27.0 * i, (i % 3) * 25.0 - 25.0, 64, 48, 1.0 };
    sw_diag d = { "" };
    sw_image *img = NULL, *ref = NULL;
    int next = 0, dropped = 0, most = 0;
    uint32_t first = sw_cluster_frame(fx.cl) + 1;
    for (int i = 0; i < N; i++) {
      while (next < N && sw_cluster_in_flight(fx.cl) < sw_cluster_depth(fx.cl)) {
        if (sw_cluster_submit(fx.cl, &views[next++], &d) != 0)
          fail_msg("submit: %s", d.msg);
        most = sw_cluster_in_flight(fx.cl) > most ? sw_cluster_in_flight(fx.cl) : most;
        if (sw_cluster_frame(fx.cl) == first + 9) {
          /* The second fault: a stopped worker, with frames in flight. */
          int sv = 0;
          while (sw_cluster_worker_id(fx.cl, sv) < 0)
            sv++;
          hk.victim = sv;
          assert_int_equal(kill(sw_cluster_pid(fx.cl, sv), SIGSTOP), 0);
        }
      }
      sw_cluster_frame_stats st;
      if (sw_cluster_collect(fx.cl, &img, &st, &d) != 0)
        fail_msg("collect: %s", d.msg);
      assert_int_equal(st.frame, first + (uint32_t)i);   /* in order, none lost */
      dropped += st.dropped;
      assert_int_equal(sw_renderer_render(fx.serial, &views[i], &ref, &d), 0);
      sw_test_expect_image(ref, img, partial ? 1e-6 : 0.0);
    }
    print_message("  %s: %d frames, up to %d in flight, %d dropped, %d left\n",
                  sw_partition_method_name(m), N, most, dropped, sw_cluster_workers(fx.cl));
    assert_int_equal(most, m == SW_PARTITION_M1 ? 1 : 3);
    assert_true(dropped >= 1);   /* the killed one at least */
    assert_true(sw_cluster_workers(fx.cl) >= 1);
    kill(sw_cluster_pid(fx.cl, hk.victim), SIGKILL);
    kill(sw_cluster_pid(fx.cl, hk.victim), SIGCONT);
    sw_image_free(img);
    sw_image_free(ref);
    fixture_free(&fx);
  }
}

/* One m1 frame, within 1e-6 of the serial renderer (stop_alpha 1). */
static void
frame_close(fixture *fx, const sw_view *v, sw_cluster_frame_stats *st)
{
  sw_diag d = { "" };
  sw_image *img = NULL, *ref = NULL;
  if (sw_cluster_render(fx->cl, v, &img, st, &d) != 0)
    fail_msg("render: %s", d.msg);
  assert_int_equal(sw_renderer_render(fx->serial, v, &ref, &d), 0);
  double worst = 0.0;
  for (int i = 0; i < img->width * img->height * img->channels; i++) {
    double e = fabs((double)img->px[i] - (double)ref->px[i]);
    worst = e > worst ? e : worst;
  }
  assert_true(worst <= 1e-6);
  sw_image_free(img);
  sw_image_free(ref);
}

/* m1's binary swap with a worker SIGKILLed (sig SIGKILL) or SIGSTOPped in
 * the middle of it: its partners wait for it in vain, so the coordinator
 * gives the swap up for that frame and composites it over the others; the
 * frame is right, and the next frames swap again when the count allows. */
static void
test_swap_faults(void **state)
{
  (void)state;
  const int sigs[] = { SIGKILL, SIGSTOP };
  for (int si = 0; si < 2; si++) {
    fixture fx;
    fixture_scene_stop(&fx, 40, 0, 1, 1.0);
    hook_ctx h = { &fx, 1, sigs[si], 2 };
    sw_cluster_opts o = { .method = SW_PARTITION_M1, .workers = 4, .slow_index = 1,
                          .slow_factor = 20.0, .deadline_min_ms = 200, .reissue_factor = -1,
                          .frame_hook = kill_hook, .hook_arg = &h };
    fixture_start(&fx, &o);
    sw_view v = { 30, 20, 64, 48, 1.0 };
    sw_cluster_frame_stats st;
    frame_close(&fx, &v, &st);
    assert_int_equal(st.swapped, 1);
    v.azimuth += 2;
    frame_close(&fx, &v, &st);   /* the fault */
    print_message("  %s mid-swap: the frame took %.0f ms, %d dropped\n",
                  si ? "SIGSTOP" : "SIGKILL", st.total_ms, st.dropped);
    assert_int_equal(st.swapped, 1);   /* it began as a swap */
    assert_int_equal(st.serial, 0);
    assert_true(st.total_ms < 5000);
    /* Killed, it is dropped at once.  Stopped, it is dropped only if the
     * coordinator's new plan gives it layers (20x slower, its share may
     * round to none); then it is dropped in the next frame, which must be
     * right too. */
    int stopped_left = sigs[si] == SIGSTOP && st.dropped == 0;
    assert_int_equal(st.dropped, sigs[si] == SIGKILL ? 1 : st.dropped);
    v.azimuth += 2;
    frame_close(&fx, &v, &st);   /* 3 workers: the coordinator composites */
    if (!stopped_left) {
      assert_int_equal(st.nworkers, 3);
      assert_int_equal(st.swapped, 0);
      assert_int_equal(st.dropped, 0);
    }
    if (sigs[si] == SIGSTOP) {
      kill(sw_cluster_pid(fx.cl, 1), SIGKILL);
      kill(sw_cluster_pid(fx.cl, 1), SIGCONT);
    }
    fixture_free(&fx);
  }
}

/* Every worker gone: the coordinator renders the frame itself. */
static void
test_all_gone(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene(&fx, 40, 1, 1);
  sw_cluster_opts o = { .method = SW_PARTITION_M4, .workers = 2 };
  fixture_start(&fx, &o);
  sw_view v = { 300, 5, 64, 48, 1.0 };
  sw_cluster_frame_stats st;
  frame_ok(&fx, &v, &st);
  kill_and_reap(&fx, 0, SIGKILL);
  kill_and_reap(&fx, 1, SIGKILL);
  usleep(20000);
  v.azimuth += 4;
  frame_ok(&fx, &v, &st);
  assert_int_equal(st.serial, 1);
  fixture_free(&fx);
}

/* A worker launched mid-orbit joins while frames go on and takes part from
 * a later frame; a restarted (relaunched) worker after a kill as well. */
static void
test_join_mid_orbit(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene(&fx, 40, 0, 1);
  sw_cluster_opts o = { .method = SW_PARTITION_WEIGHTED, .workers = 2 };
  fixture_start(&fx, &o);
  sw_view v = { 0, 15, 64, 48, 1.0 };
  sw_cluster_frame_stats st;
  frame_ok(&fx, &v, &st);
  sw_diag d = { "" };
  assert_true(sw_cluster_launch(fx.cl, 1.0, &d) == 2);
  int f = 0;
  do {
    v.azimuth += 1;
    frame_ok(&fx, &v, &st);
    usleep(2000);
  } while (st.nworkers < 3 && ++f < 500);
  print_message("  the new worker took part from frame %u\n", (unsigned)st.frame);
  assert_int_equal(st.nworkers, 3);
  kill_and_reap(&fx, 0, SIGKILL);
  assert_true(sw_cluster_launch(fx.cl, 1.0, &d) == 3);
  f = 0;
  int saw2 = 0;
  do {
    v.azimuth += 1;
    frame_ok(&fx, &v, &st);
    saw2 |= st.nworkers == 2;
    usleep(2000);
  } while ((!saw2 || st.nworkers < 3) && ++f < 500);
  assert_int_equal(st.nworkers, 3);
  fixture_free(&fx);
}

/* A worker with the wrong secret is refused; garbage on the port, before
 * and in place of a handshake, closes that connection; neither disturbs a
 * frame. */
static void
test_intruders(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene(&fx, 40, 0, 1);
  sw_cluster_opts o = { .method = SW_PARTITION_WEIGHTED, .workers = 1 };
  fixture_start(&fx, &o);
  sw_diag d = { "" };
  pid_t pid;
  char conn[64];
  snprintf(conn, sizeof conn, "127.0.0.1:%d", sw_cluster_port(fx.cl));
  assert_int_equal(sw_launch_local(&pid, worker_path, conn, "intruder", 1, 1.0,
                                   "not-the-secret", &d), 0);
  /* A raw socket sending garbage, and one sending a valid header of a
   * message that may not come first. */
  int fds[2];
  for (int i = 0; i < 2; i++) {
    fds[i] = socket(AF_INET, SOCK_STREAM, 0);
    assert_true(fds[i] >= 0);
    struct sockaddr_in a;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_port = htons((uint16_t)sw_cluster_port(fx.cl));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    assert_int_equal(connect(fds[i], (struct sockaddr *)&a, sizeof a), 0);
  }
  static const char junk[] = "GET / HTTP/1.0\r\n\r\n";
  assert_true(write(fds[0], junk, sizeof junk - 1) > 0);
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  sw_msg_strip s = { 0, 1, 1, 1, 0.0, 0, (float[]){ 0.5f }, 0.0, 0.0, SW_STRIP_BODY_ZLIB, 0, 0 };
  assert_int_equal(sw_proto_encode_strip(&b, 1, &s, 1, &d), 0);
  assert_true(write(fds[1], b.p, b.n) == (ssize_t)b.n);
  sw_msgbuf_free(&b);
  /* The worker is refused (it exits 1); the sockets are closed. */
  assert_int_equal(sw_cluster_wait(fx.cl, 2, 1500), 1);
  int status;
  assert_int_equal(sw_launch_reap(pid, &status, 1), 1);
  assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 1);
  for (int i = 0; i < 2; i++) {
    char c;
    ssize_t r;
    do
      r = read(fds[i], &c, 1);
    while (r < 0 && errno == EINTR);
    assert_true(r == 0 || (r < 0 && errno == ECONNRESET));
    close(fds[i]);
  }
  sw_view v = { 33, 33, 64, 48, 1.0 };
  sw_cluster_frame_stats st;
  frame_ok(&fx, &v, &st);
  assert_int_equal(st.nworkers, 1);
  fixture_free(&fx);
}


/* ---- reflection: a stranger playing one role's oracle against another ---- */

/* A blocking connection of the attacker's to 127.0.0.1:port. */
static int
att_connect(int port)
{
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  struct sockaddr_in a;
  memset(&a, 0, sizeof a);
  a.sin_family = AF_INET;
  a.sin_port = htons((uint16_t)port);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (fd < 0 || connect(fd, (struct sockaddr *)&a, sizeof a) != 0)
    _exit(20);
  return fd;
}

static void
att_send(int fd, sw_msgbuf *b)
{
  if (b->n > 0 && send(fd, b->p, b->n, MSG_NOSIGNAL) != (ssize_t)b->n)
    _exit(21);
  sw_msgbuf_clear(b);
}

/* The next message on fd within ms: 1 (type and payload copied out), 0 when
 * the other end closed or said nothing. */
static int
att_recv(int fd, int ms, int *type, uint8_t *payload, size_t cap, size_t *len)
{
  sw_proto_stream st;
  sw_proto_stream_init(&st, 4096, NULL);
  sw_diag d = { "" };
  int got = 0;
  for (;;) {
    struct pollfd p = { fd, POLLIN, 0 };
    if (poll(&p, 1, ms) != 1)
      break;
    uint8_t c;
    if (recv(fd, &c, 1, 0) != 1)
      break;
    size_t used;
    int r = sw_proto_stream_feed(&st, &c, 1, &used, &d);
    if (r < 0)
      break;
    if (r == 1) {
      *type = st.hdr.type;
      *len = st.hdr.length < cap ? st.hdr.length : cap;
      if (*len > 0)
        memcpy(payload, st.buf, *len);
      got = 1;
      break;
    }
  }
  sw_proto_stream_destroy(&st);
  return got;
}

/* HELLO to the coordinator as `name` with nonce n (the attacker's choice);
 * the coordinator's CHALLENGE nonce into nc.  Returns the socket. */
static int
att_hello(int port, const char *name, const uint8_t n[SW_PROTO_NONCE_SIZE],
          uint8_t nc[SW_PROTO_NONCE_SIZE])
{
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  sw_diag d = { "" };
  sw_msg_hello h = { SW_PROTO_VERSION, "", 1, 1, 1.0, { 0 } };
  snprintf(h.name, sizeof h.name, "%s", name);
  memcpy(h.nonce, n, sizeof h.nonce);
  int fd = att_connect(port);
  if (sw_proto_encode_hello(&b, 0, &h, &d) != 0)
    _exit(22);
  att_send(fd, &b);
  sw_msgbuf_free(&b);
  uint8_t p[256];
  size_t len;
  int type;
  if (!att_recv(fd, 3000, &type, p, sizeof p, &len) || type != SW_MSG_CHALLENGE || len != 32)
    _exit(23);
  memcpy(nc, p, SW_PROTO_NONCE_SIZE);
  return fd;
}

/* PEER_HELLO (id, nonce n) to a worker's peer port; what it answers first
 * (its whole payload) into out.  Returns the socket. */
static int
att_peer_hello(int port, uint32_t id, const uint8_t n[SW_PROTO_NONCE_SIZE], uint8_t *out,
               size_t *len, int *type)
{
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  sw_diag d = { "" };
  sw_msg_peer_hello h = { id, { 0 } };
  memcpy(h.nonce, n, sizeof h.nonce);
  int fd = att_connect(port);
  if (sw_proto_encode_peer_hello(&b, 0, &h, &d) != 0)
    _exit(24);
  att_send(fd, &b);
  sw_msgbuf_free(&b);
  *len = 0;
  *type = 0;
  att_recv(fd, 2000, type, out, 256, len);
  return fd;
}

/* Every 32 bytes an oracle said (each window of its answer's payload, and
 * its nonce field) tried as a proof at the coordinator: AUTH_OK means a
 * stranger got in. */
static int
att_try_coordinator(int cport, const char *name, int pport, uint32_t id, int mirror_nonce)
{
  int in = 0;
  for (size_t off = 0;; off++) {
    uint8_t nx[SW_PROTO_NONCE_SIZE], nc[SW_PROTO_NONCE_SIZE], ans[256];
    sw_auth_nonce(nx);
    int cfd = att_hello(cport, name, nx, nc);
    /* The reflection: the coordinator's challenge handed to the peer port
     * as this stranger's own nonce (or the stranger's HELLO nonce). */
    size_t len;
    int type;
    int pfd = att_peer_hello(pport, id, mirror_nonce ? nx : nc, ans, &len, &type);
    close(pfd);
    if (len < 32 || off + 32 > len) {
      close(cfd);
      break;
    }
    sw_msg_auth au;
    memcpy(au.mac, ans + off, 32);
    sw_msgbuf b;
    sw_msgbuf_init(&b);
    sw_diag d = { "" };
    if (sw_proto_encode_auth(&b, 0, &au, &d) != 0)
      _exit(25);
    att_send(cfd, &b);
    sw_msgbuf_free(&b);
    uint8_t p[256];
    if (att_recv(cfd, 3000, &type, p, sizeof p, &len) && type == SW_MSG_AUTH_OK)
      in = 1;
    close(cfd);
  }
  return in;
}

/* The other way: the coordinator's (and another peer's) answers tried as a
 * PEER_AUTH at a peer port.  A PEER_AUTH back means the stranger got in. */
static int
att_try_peer(int cport, int pport, int other_port, uint32_t id)
{
  int in = 0;
  for (int source = 0; source < 2; source++) {
    for (size_t off = 0;; off++) {
      uint8_t na[SW_PROTO_NONCE_SIZE], ans[256], src[256];
      sw_auth_nonce(na);
      size_t len, slen = 0;
      int type;
      int pfd = att_peer_hello(pport, id, na, ans, &len, &type);
      /* Its nonce sits after its id in whatever it answered. */
      const uint8_t *nb = len >= 36 ? ans + 4 : na;
      int sfd;
      if (source == 0) {   /* the coordinator, with that nonce as ours */
        uint8_t nc[SW_PROTO_NONCE_SIZE];
        sfd = att_hello(cport, "peer-connect:0", nb, nc);
        memcpy(src, nc, 32);
        slen = 32;
      } else {             /* another peer port (or the same one again) */
        sfd = att_peer_hello(other_port, id, nb, src, &slen, &type);
      }
      close(sfd);
      if (off + 32 > slen) {
        close(pfd);
        break;
      }
      sw_msg_peer_auth pa = { id, { 0 } };
      memcpy(pa.mac, src + off, 32);
      sw_msgbuf b;
      sw_msgbuf_init(&b);
      sw_diag d = { "" };
      if (sw_proto_encode_peer_auth(&b, 0, &pa, &d) != 0)
        _exit(26);
      att_send(pfd, &b);
      sw_msgbuf_free(&b);
      uint8_t p[256];
      if (att_recv(pfd, 2000, &type, p, sizeof p, &len) && type == SW_MSG_PEER_AUTH)
        in = 1;
      close(pfd);
    }
  }
  return in;
}

/* A stranger without the secret, under m1, plays each role's answers
 * against each other role's check: the coordinator's challenge reflected
 * off a worker's peer port and sent back as a worker's proof (the attack
 * that once got a stranger the scene), as every name the peer labels once
 * used; a peer port's answers and the coordinator's sent to a peer port as
 * a connector's proof; two peer ports (and one port twice) against each
 * other.  None gets in, and the frames stay right. */
static void
test_reflection(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene_stop(&fx, 40, 0, 1, 1.0);
  sw_cluster_opts o = { .method = SW_PARTITION_M1, .workers = 2 };
  fixture_start(&fx, &o);
  sw_view v = { 30, 20, 64, 48, 1.0 };
  sw_cluster_frame_stats st;
  frame_close(&fx, &v, &st);
  assert_int_equal(st.swapped, 1);
  int cport = sw_cluster_port(fx.cl);
  int pports[2];
  for (int i = 0; i < 2; i++) {
    pports[i] = sw_cluster_peer_port(fx.cl, i);
    assert_true(pports[i] > 0);
  }
  fflush(NULL);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    int in = 0;
    for (int w = 0; w < 2; w++)
      for (uint32_t id = 0; id < 2; id++) {
        char name[40];
        snprintf(name, sizeof name, "peer-accept:%u", (unsigned)id);
        in |= att_try_coordinator(cport, name, pports[w], id, 0);
        in |= att_try_coordinator(cport, name, pports[w], id, 1);
        snprintf(name, sizeof name, "peer-connect:%u", (unsigned)id);
        in |= att_try_coordinator(cport, name, pports[w], id, 0);
        in |= att_try_peer(cport, pports[w], pports[1 - w], id);
        in |= att_try_peer(cport, pports[w], pports[w], id);
      }
    _exit(in ? 1 : 0);
  }
  /* Keep the coordinator's loop turning while the stranger works. */
  int status = 0;
  for (;;) {
    sw_cluster_wait(fx.cl, 3, 50);
    pid_t r = waitpid(pid, &status, WNOHANG);
    assert_true(r >= 0);
    if (r == pid)
      break;
  }
  assert_true(WIFEXITED(status));
  if (WEXITSTATUS(status) == 1)
    fail_msg("a stranger without the secret was authenticated by a reflection");
  assert_int_equal(WEXITSTATUS(status), 0);
  assert_int_equal(sw_cluster_workers(fx.cl), 2);
  for (int i = 0; i < 3; i++) {
    v.azimuth += 7;
    frame_close(&fx, &v, &st);
    assert_int_equal(st.nworkers, 2);
    assert_int_equal(st.dropped, 0);
    assert_int_equal(st.swapped, 1);
  }
  fixture_free(&fx);
}

/* ---- fault injection: a fake worker that knows the secret ---- */

typedef enum { FAKE_HALF_STRIP, FAKE_WRONG_SIZE, FAKE_WRONG_FRAME, FAKE_GARBAGE } fake_mode;

typedef struct {
  int fd;
  sw_proto_stream ps;
  uint8_t buf[64 * 1024];
  size_t n, off;
} fake_reader;

/* The next message from the coordinator into *m (decoded); 0, or -1 at EOF
 * or on an error. */
static int
fake_next(fake_reader *r, sw_msg *m)
{
  sw_diag d = { "" };
  for (;;) {
    if (r->off == r->n) {
      ssize_t got;
      do
        got = read(r->fd, r->buf, sizeof r->buf);
      while (got < 0 && errno == EINTR);
      if (got <= 0)
        return -1;
      r->n = (size_t)got;
      r->off = 0;
    }
    size_t used = 0;
    int x = sw_proto_stream_feed(&r->ps, r->buf + r->off, r->n - r->off, &used, &d);
    r->off += used;
    if (x < 0)
      return -1;
    if (x == 1) {
      sw_msg_header h = r->ps.hdr;
      uint8_t *payload = sw_proto_stream_take(&r->ps);
      static const uint8_t none[1] = { 0 };
      memset(m, 0, sizeof *m);
      int err = sw_proto_decode(m, &h, payload ? payload : none, &d);
      free(payload);
      return err ? -1 : 0;
    }
  }
}

static int
fake_send(int fd, sw_msgbuf *b, size_t n)
{
  size_t off = 0;
  while (off < n) {
    ssize_t w = send(fd, b->p + off, n - off, MSG_NOSIGNAL);
    if (w < 0 && errno == EINTR)
      continue;
    if (w <= 0)
      return -1;
    off += (size_t)w;
  }
  sw_msgbuf_clear(b);
  return 0;
}
/* A fake worker's connection to the coordinator on loopback port
 * (att_connect: a child that cannot connect exits) and its reader. */
static fake_reader *
fake_connect(int port)
{
  int fd = att_connect(port);
  fake_reader *r = calloc(1, sizeof *r);
  if (r == NULL)
    _exit(2);
  r->fd = fd;
  sw_proto_stream_init(&r->ps, 1u << 30, NULL);
  return r;
}


/* The child: authenticates with the cluster's secret, calibrates, answers
 * heartbeats, waits for its FRAME, then misbehaves as told.  Exit status 0
 * when it got that far. */
static void
fake_worker(int port, const char *secret, fake_mode mode)
{
  fake_reader *r = fake_connect(port);
  const int fd = r->fd;
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  sw_diag d = { "" };
  sw_msg_hello hello = { SW_PROTO_VERSION, "fake", 1, 1, 1.0, { 0 } };
  if (sw_auth_nonce(hello.nonce) != 0)
    _exit(3);
  if (sw_proto_encode_hello(&b, 0, &hello, &d) != 0 || fake_send(fd, &b, b.n) != 0)
    _exit(3);
  sw_msg m;
  for (;;) {
    if (fake_next(r, &m) != 0)
      _exit(4);
    int type = m.h.type;
    uint32_t id = m.h.id;
    int err = 0;
    if (type == SW_MSG_CHALLENGE) {
      sw_msg_auth au;
      err = sw_auth_proof(au.mac, secret, strlen(secret), SW_AUTH_WORKER, hello.nonce,
                          m.u.challenge.nonce);
      if (!err)
        err = sw_proto_encode_auth(&b, 0, &au, &d);
    } else if (type == SW_MSG_CALIBRATE) {
      sw_msg_calibrate_result res = { 10.0, 100000 };
      err = sw_proto_encode_calibrate_result(&b, id, &res, &d);
    } else if (type == SW_MSG_HEARTBEAT) {
      sw_msg_heartbeat hb = { sw_now_ms(), m.u.heartbeat.time_ms };
      err = sw_proto_encode_heartbeat(&b, 0, &hb, &d);
    } else if (type == SW_MSG_FRAME) {
      break;   /* m is freed below */
    }
    sw_proto_msg_free(&m);
    if (err || (b.n > 0 && fake_send(fd, &b, b.n) != 0))
      _exit(5);
  }
  uint32_t frame = m.h.id;
  uint32_t v0 = m.u.frame.strips[0].v0, v1 = m.u.frame.strips[0].v1;
  sw_proto_msg_free(&m);
  size_t nf = (size_t)(v1 - v0) * 4;
  float *px = calloc(nf ? nf : 1, sizeof *px);
  /* 1 pixel wide: the wrong size. */
  sw_msg_strip st = { v0, v1, 1, 4, 1.0, 1, px, 0.0, 0.0, SW_STRIP_BODY_ZLIB, 0, 0 };
  switch (mode) {
  case FAKE_HALF_STRIP:
    if (sw_proto_encode_strip(&b, frame, &st, 0, &d) != 0 || fake_send(fd, &b, b.n / 2) != 0)
      _exit(6);
    close(fd);
    _exit(0);
  case FAKE_WRONG_SIZE:
    if (sw_proto_encode_strip(&b, frame, &st, 0, &d) != 0 || fake_send(fd, &b, b.n) != 0)
      _exit(6);
    break;
  case FAKE_WRONG_FRAME:
    if (sw_proto_encode_strip(&b, frame + 7, &st, 0, &d) != 0 || fake_send(fd, &b, b.n) != 0)
      _exit(6);
    break;
  case FAKE_GARBAGE: {
    static const char junk[] = "\x01\x02garbage after authentication\xff\xfe\xfd";
    if (send(fd, junk, sizeof junk - 1, MSG_NOSIGNAL) <= 0)
      _exit(6);
    break;
  }
  }
  /* The coordinator closes the connection. */
  char c;
  while (read(fd, &c, 1) > 0)
    ;
  close(fd);
  _exit(0);
}

/* Runs fn with stderr going to a file; its text (also copied to stderr)
 * into out. */
typedef struct {
  int saved, fd;
  char path[64];
} capture;

static void
capture_begin(capture *cp)
{
  fflush(stderr);
  snprintf(cp->path, sizeof cp->path, "/tmp/sw_test_cluster_%ld.err", (long)getpid());
  cp->fd = open(cp->path, O_RDWR | O_CREAT | O_TRUNC, 0600);
  assert_true(cp->fd >= 0);
  cp->saved = dup(2);
  dup2(cp->fd, 2);
}

static void
capture_end(capture *cp, char *out, size_t cap)
{
  fflush(stderr);
  dup2(cp->saved, 2);
  close(cp->saved);
  ssize_t n = pread(cp->fd, out, cap - 1, 0);
  out[n > 0 ? n : 0] = '\0';
  close(cp->fd);
  unlink(cp->path);
  fputs(out, stderr);
}

/* One frame of fx's cluster at v with stderr captured into log: it must be
 * the serial image, from nworkers with one of them dropped. */
static void
frame_drops_one(fixture *fx, const sw_view *v, int nworkers, sw_cluster_frame_stats *st,
                char *log, size_t cap)
{
  capture cp;
  sw_diag d = { "" };
  sw_image *img = NULL, *ref = NULL;
  capture_begin(&cp);
  int err = sw_cluster_render(fx->cl, v, &img, st, &d);
  capture_end(&cp, log, cap);
  assert_int_equal(err, 0);
  assert_int_equal(sw_renderer_render(fx->serial, v, &ref, &d), 0);
  assert_memory_equal(ref->px, img->px, sizeof(float) * (size_t)img->width *
                                        (size_t)img->height * (size_t)img->channels);
  sw_image_free(img);
  sw_image_free(ref);
  assert_int_equal(st->nworkers, nworkers);
  assert_int_equal(st->dropped, 1);
  assert_int_equal(st->serial, 0);
}

/* A fake worker that authenticates properly, joins and gets strips, then
 * closes mid-STRIP, sends a STRIP of the wrong size, one for the wrong
 * frame, or garbage: that connection is dropped with its reason logged,
 * and the frame completes with the serial image. */
static void
test_faulty_peer(void **state)
{
  (void)state;
  static const struct {
    fake_mode mode;
    const char *why;
  } cases[] = {
    { FAKE_HALF_STRIP, "connection closed in the middle of a STRIP" },
    { FAKE_WRONG_SIZE, "bad strip" },
    { FAKE_WRONG_FRAME, "strip for frame" },
    { FAKE_GARBAGE, "bad magic" },
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    fixture fx;
    fixture_scene(&fx, 40, 1, 1);
    sw_cluster_opts o = { .method = SW_PARTITION_M3, .workers = 2 };
    fixture_start(&fx, &o);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0)
      fake_worker(sw_cluster_port(fx.cl), sw_cluster_secret(fx.cl), cases[i].mode);
    assert_int_equal(sw_cluster_wait(fx.cl, 3, 3000), 3);
    sw_view v = { 25.0 + 10.0 * (double)i, 15, 64, 48, 1.0 };
    sw_cluster_frame_stats st;
    char log[8192];
    frame_drops_one(&fx, &v, 3, &st, log, sizeof log);
    assert_non_null(strstr(log, "dropping worker fake"));
    assert_non_null(strstr(log, cases[i].why));
    int status;
    assert_int_equal(waitpid(pid, &status, 0), pid);
    assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    v.azimuth += 3;
    frame_ok(&fx, &v, &st);
    assert_int_equal(st.nworkers, 2);
    fixture_free(&fx);
  }
}

/* ---- a local worker whose strip ring lies ---- */

/* This test binary is also the worker the cluster forks for the shm fault
 * tests: started as "local#0" with SW_TEST_SHM_LIE set, it maps the ring
 * it inherited, joins with the secret on its stdin, and answers its first
 * FRAME with a STRIP whose body is outside the ring ("outside"), not
 * written ("unwritten"), non-finite ("nan"), or dies half-way through
 * writing the body, before its STRIP ("die").  Any other child execs the
 * real worker ($SW_TEST_REAL_WORKER) with the same argv and fds. */
static int
shm_liar_main(int argc, char **argv)
{
  const char *addr = NULL, *name = NULL;
  int shm_fd = -1;
  for (int i = 1; i + 1 < argc; i++) {
    if (strcmp(argv[i], "--connect") == 0)
      addr = argv[i + 1];
    else if (strcmp(argv[i], "--name") == 0)
      name = argv[i + 1];
    else if (strcmp(argv[i], "--shm-fd") == 0)
      shm_fd = atoi(argv[i + 1]);
  }
  const char *mode = getenv("SW_TEST_SHM_LIE");
  if (mode == NULL || name == NULL || strcmp(name, "local#0") != 0 || shm_fd < 0) {
    const char *real = getenv("SW_TEST_REAL_WORKER");
    if (real != NULL)
      execv(real, argv);
    _exit(127);
  }
  char secret[256];
  if (fgets(secret, sizeof secret, stdin) == NULL)
    _exit(2);
  secret[strcspn(secret, "\n")] = '\0';
  sw_diag d = { "" };
  sw_shmring *ring;
  if (addr == NULL || sw_shmring_attach(&ring, shm_fd, &d) != 0)
    _exit(2);
  const char *colon = strrchr(addr, ':');
  fake_reader *r = fake_connect(atoi(colon ? colon + 1 : "0"));
  const int fd = r->fd;
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  sw_msg_hello hello = { SW_PROTO_VERSION, "local#0", 1, 1, 1.0, { 0 } };
  if (sw_auth_nonce(hello.nonce) != 0 || sw_proto_encode_hello(&b, 0, &hello, &d) != 0 ||
      fake_send(fd, &b, b.n) != 0)
    _exit(3);
  sw_msg m;
  for (;;) {
    if (fake_next(r, &m) != 0)
      _exit(4);
    int err = 0;
    if (m.h.type == SW_MSG_CHALLENGE) {
      sw_msg_auth au;
      err = sw_auth_proof(au.mac, secret, strlen(secret), SW_AUTH_WORKER, hello.nonce,
                          m.u.challenge.nonce);
      if (!err)
        err = sw_proto_encode_auth(&b, 0, &au, &d);
    } else if (m.h.type == SW_MSG_CALIBRATE) {
      sw_msg_calibrate_result res = { 10.0, 100000 };
      err = sw_proto_encode_calibrate_result(&b, m.h.id, &res, &d);
    } else if (m.h.type == SW_MSG_HEARTBEAT) {
      sw_msg_heartbeat hb = { sw_now_ms(), m.u.heartbeat.time_ms };
      err = sw_proto_encode_heartbeat(&b, 0, &hb, &d);
    } else if (m.h.type == SW_MSG_FRAME) {
      break;
    }
    sw_proto_msg_free(&m);
    if (err || (b.n > 0 && fake_send(fd, &b, b.n) != 0))
      _exit(5);
  }
  const uint32_t frame = m.h.id, v0 = m.u.frame.strips[0].v0, v1 = m.u.frame.strips[0].v1;
  sw_proto_msg_free(&m);
  sw_msg_strip st = { .v0 = v0, .v1 = v1, .width = 1, .channels = 4, .render_ms = 1.0 };
  size_t nb = sw_proto_strip_bytes(&st, &d);
  const uint64_t size = sw_shmring_size(ring);
  uint64_t pos = 0;
  void *p = NULL;
  if (strcmp(mode, "outside") == 0) {
    pos = 3 * size + size - 4;   /* its end past the ring's */
  } else if (strcmp(mode, "unwritten") == 0) {
    pos = 0;                     /* nothing was committed */
  } else {
    if (sw_shmring_reserve(ring, nb, &pos, &p) != 0)
      _exit(6);
    float *f = p;
    for (size_t i = 0; i < nb / 4; i++)
      f[i] = strcmp(mode, "nan") == 0 ? NAN : 0.5f;
    if (strcmp(mode, "die") == 0)
      _exit(0);                  /* half-way: written, never committed nor named */
    sw_shmring_commit(ring, pos + nb);
  }
  if (sw_proto_encode_strip_shm(&b, frame, &st, pos, &d) != 0 || fake_send(fd, &b, b.n) != 0)
    _exit(6);
  char c;
  while (read(fd, &c, 1) > 0)
    ;
  _exit(0);
}

/* A local worker whose STRIP names bytes outside its ring, or not written,
 * or non-finite ones, is dropped with the reason, and one that dies
 * half-way through writing a body loses no frame: each frame is the serial
 * image, rendered by the other worker (through its own ring). */
static void
test_shm_liars(void **state)
{
  (void)state;
  static const struct {
    const char *mode, *why;
  } cases[] = {
    { "outside", "outside the" },
    { "unwritten", "not written yet" },
    { "nan", "non-finite" },
    { "die", "local#0" },
  };
  char self[4096];
  ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  assert_true(n > 0);
  self[n] = '\0';
  setenv("SW_TEST_REAL_WORKER", find_worker(), 1);
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    fixture fx;
    fixture_scene(&fx, 40, 1, 1);
    setenv("SW_TEST_SHM_LIE", cases[i].mode, 1);
    sw_cluster_opts o = { .method = SW_PARTITION_M3, .workers = 2, .threads = 1,
                          .worker_path = self, .quiet = 1, .pipeline = 1 };
    sw_diag d = { "" };
    if (sw_cluster_create(&fx.cl, &fx.loop, fx.coord, &o, &d) != 0)
      fail_msg("cluster: %s", d.msg);
    unsetenv("SW_TEST_SHM_LIE");
    assert_int_equal(sw_cluster_workers(fx.cl), 2);
    assert_string_equal(sw_cluster_transport(fx.cl), "shm");
    sw_view v = { 25.0 + 10.0 * (double)i, 15, 64, 48, 1.0 };
    sw_cluster_frame_stats st;
    char log[8192];
    frame_drops_one(&fx, &v, 2, &st, log, sizeof log);
    assert_true(st.strips_shm >= 1);   /* the honest worker's, through its ring */
    assert_non_null(strstr(log, "dropping worker local#0"));
    assert_non_null(strstr(log, cases[i].why));
    v.azimuth += 3;
    frame_ok(&fx, &v, &st);
    assert_int_equal(st.nworkers, 1);
    assert_true(st.strips_shm >= 1);
    assert_int_equal(st.strips_tcp, 0);
    fixture_free(&fx);
  }
}

/* A straggler (speculative re-execution): worker 2 renders 200x slower than
 * the speed it was measured at (the test sets its measured speed to the
 * others' after the first frame, as when a workstation's owner starts a
 * heavy job).  Its strips are re-issued to the others once it runs 4x past
 * its expected time (times what the others took over theirs, at most 4x);
 * the frame completes long before the straggler would,
 * with the serial image; its late copy is ignored next frame, and nobody
 * is dropped. */
static void
test_straggler(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene(&fx, 128, 0, 1);
  /* 200x, not 50x: its strips are 1-1.5 ms of render at full speed, and
   * 50x of that (55-75 ms) is too close to the rule's own floor (re-issue
   * no sooner than 50 ms into a frame) for the frame to finish clearly
   * before the straggler would. */
  sw_cluster_opts o = { .method = SW_PARTITION_WEIGHTED, .workers = 3, .slow_index = 2,
                        .slow_factor = 200.0 };
  fixture_start(&fx, &o);
  sw_view v = { 30, 20, 320, 320, 1.0 };
  sw_cluster_frame_stats st;
  frame_ok(&fx, &v, &st);
  frame_ok(&fx, &v, &st);
  sw_cengine *ce = sw_cluster_engine(fx.cl);
  int slow = sw_cluster_worker_id(fx.cl, 2), fast = sw_cluster_worker_id(fx.cl, 0);
  double speed = sw_cengine_speed(ce, fast);
  sw_cengine_set_speed(ce, slow, speed);
  v.azimuth += 2;
  /* Once with these shares first, so that the straggler holds its rows:
   * the frame judged below is its rendering, not its reading them (which
   * its expected time allows for, at the rate measured on the others). */
  frame_ok(&fx, &v, &st);
  sw_cengine_set_speed(ce, slow, speed);
  frame_ok(&fx, &v, &st);
  double predicted = 0;   /* what the straggler's strips take it */
  for (int i = 0; i < sw_cengine_strip_count(ce); i++) {
    int a, b, owner;
    double ms;
    uint64_t samples;
    sw_cengine_strip_info(ce, i, &a, &b, &owner, &ms, &samples);
    if (owner == slow)
      predicted += 200.0 * sw_cengine_strip_cost(ce, i) / speed;
  }
  print_message("  frame with a 200x straggler: %.0f ms (the straggler needs about %.0f ms), "
                "%d re-issued\n", st.total_ms, predicted, st.reissued);
  int slow_reissued = 0;
  for (int k = 0; k < st.nworkers; k++)
    slow_reissued |= st.w[k].id == slow && st.w[k].reissued;
  assert_true(slow_reissued);   /* (a busy machine may make another one late too) */
  assert_int_equal(st.dropped, 0);
  /* It completes before the straggler would; by how much is a wall-clock
   * judgement, made only where wall times are true (typically a quarter
   * to a third; under ASan or a load past the cores, fixed costs are the
   * sanitizer's or the scheduler's and 0.6 is missed by a few ms). */
  assert_true(st.total_ms < predicted);
  if (wall_speeds_true("frame time against the straggler's"))
    assert_true(st.total_ms < 0.6 * predicted);
  v.azimuth += 2;
  frame_ok(&fx, &v, &st);
  assert_int_equal(st.dropped, 0);
  assert_int_equal(st.nworkers, 3);
  fixture_free(&fx);
}

typedef struct {
  int kill_at, stop_at, killed, stopped;
  int stop_victim;
} orbit_ctx;

static void
orbit_hook(void *arg, sw_cluster *cl, uint32_t frame)
{
  orbit_ctx *h = arg;
  if ((int)frame == h->kill_at)
    assert_int_equal(kill(sw_cluster_pid(cl, h->killed), SIGKILL), 0);
  if ((int)frame == h->stop_at)
    assert_int_equal(kill(sw_cluster_pid(cl, h->stopped), SIGSTOP), 0);
}

/* A 30-frame orbit on 4 workers: one SIGKILLed during frame 10, one joining
 * at frame 15, one SIGSTOPped during frame 20 (re-issued, then dropped at
 * its deadline): every frame is the serial renderer's. */
static void
test_orbit_faults(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene(&fx, 40, 1, 1);
  orbit_ctx h = { 10, 20, 1, 3, 0 };
  sw_cluster_opts o = { .method = SW_PARTITION_WEIGHTED, .workers = 4, .deadline_min_ms = 300,
                        .frame_hook = orbit_hook, .hook_arg = &h };
  fixture_start(&fx, &o);
  sw_view v = { 0, 20, 64, 48, 1.0 };
  sw_cluster_frame_stats st;
  int joined_seen = 0, reissued = 0, dropped = 0;
  double t20 = 0;
  for (int f = 1; f <= 30; f++) {
    if (f == 15) {
      sw_diag d = { "" };
      assert_int_equal(sw_cluster_launch(fx.cl, 1.0, &d), 4);
    }
    if (f == 20)
      t20 = sw_now_ms();
    v.azimuth = 12.0 * f;
    frame_ok(&fx, &v, &st);
    assert_int_equal(st.serial, 0);
    reissued += st.reissued;
    dropped += st.dropped;
    joined_seen |= sw_cluster_worker_id(fx.cl, 4) >= 0;
    if (f >= 20 && st.dropped)
      print_message("  the stopped worker was dropped in frame %d, %.0f ms after frame 20 "
                    "began\n", f, sw_now_ms() - t20);
    usleep(5000);
  }
  print_message("  %d re-issues, %d drops over 30 frames\n", reissued, dropped);
  assert_true(joined_seen);
  /* Both are gone (during their frame, or just after it when the signal
   * landed after their strips). */
  assert_true(dropped <= 2);
  assert_int_equal(sw_cluster_worker_id(fx.cl, 1), -1);
  assert_int_equal(sw_cluster_worker_id(fx.cl, 3), -1);
  kill(sw_cluster_pid(fx.cl, 3), SIGKILL);
  kill(sw_cluster_pid(fx.cl, 3), SIGCONT);
  fixture_free(&fx);
}



/* Runs the loop until fewer than n workers are joined; the time taken. */
static double
time_to_drop(fixture *fx, int n, double limit_ms)
{
  double t0 = sw_now_ms();
  while (sw_cluster_workers(fx->cl) >= n && sw_now_ms() - t0 < limit_ms)
    sw_cluster_wait(fx->cl, 1000, 1);
  return sw_now_ms() - t0;
}

/* The README's "Faults: measured": how long a killed or hung worker takes
 * to be dropped (idle, and during a frame), and what a kill mid-frame adds
 * to the frame's time, with the defaults (heartbeat 100 ms, silence 500 ms,
 * re-issue 3x expected and 50 ms, deadline max(1 s, 10x expected)). */
static void
test_detection_times(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene(&fx, 128, 0, 1);
  sw_cluster_opts o = { .method = SW_PARTITION_WEIGHTED, .workers = 4 };
  fixture_start(&fx, &o);
  sw_view v = { 10, 20, 256, 256, 1.0 };
  sw_cluster_frame_stats st;
  for (int f = 0; f < 3; f++) {
    v.azimuth += 1;
    frame_ok(&fx, &v, &st);
  }
  /* Idle SIGKILL: the socket's EOF. */
  kill_and_reap(&fx, 0, SIGKILL);
  double kill_ms = time_to_drop(&fx, 4, 3000);
  assert_int_equal(sw_cluster_workers(fx.cl), 3);
  /* Idle SIGSTOP: the silence rule. */
  kill_and_reap(&fx, 1, SIGSTOP);
  double stop_ms = time_to_drop(&fx, 3, 3000);
  assert_int_equal(sw_cluster_workers(fx.cl), 2);
  assert_true(stop_ms >= 350 && stop_ms < 1500);
  kill(sw_cluster_pid(fx.cl, 1), SIGKILL);
  kill(sw_cluster_pid(fx.cl, 1), SIGCONT);
  /* Back to 4, then frames without and with a SIGKILL mid-frame. */
  sw_diag d = { "" };
  assert_true(sw_cluster_launch(fx.cl, 1.0, &d) >= 0);
  assert_true(sw_cluster_launch(fx.cl, 1.0, &d) >= 0);
  assert_int_equal(sw_cluster_wait(fx.cl, 4, 5000), 4);
  double normal[12], faulty[4];
  int nn = 0, nf = 0;
  for (int round = 0; round < 4; round++) {
    for (int f = 0; f < 3; f++) {
      v.azimuth += 1;
      frame_ok(&fx, &v, &st);
      if (f > 0)
        normal[nn++] = st.total_ms;
    }
    /* The oldest worker (the last one dispatched to) dies during the next
     * frame. */
    int victim = 0;
    while (sw_cluster_worker_id(fx.cl, victim) < 0)
      victim++;
    hook_ctx h = { &fx, victim, SIGKILL, sw_cluster_frame(fx.cl) + 1 };
    sw_cluster_set_hook(fx.cl, kill_hook, &h);
    v.azimuth += 1;
    frame_ok(&fx, &v, &st);
    sw_cluster_set_hook(fx.cl, NULL, NULL);
    /* (On a loaded machine the victim may have sent its strips before the
     * signal: then it is dropped after the frame and the sample is left
     * out.) */
    if (st.dropped == 1)
      faulty[nf++] = st.total_ms;
    assert_true(sw_cluster_launch(fx.cl, 1.0, &d) >= 0);
    assert_int_equal(sw_cluster_wait(fx.cl, 4, 5000), 4);
    v.azimuth += 1;
    frame_ok(&fx, &v, &st);   /* the newcomer's first frame (calibrated speed) */
  }
  double mn = median(normal, nn), mf = nf ? median(faulty, nf) : 0.0;
  /* SIGSTOP during a frame (as a partition looks: no byte, no heartbeat):
   * re-issued; then the silence rule drops it, busy as it is (issue 11),
   * before the 1 s deadline would. */
  int sv = 0;   /* the oldest worker: dispatched to last */
  while (sw_cluster_worker_id(fx.cl, sv) < 0)
    sv++;
  hook_ctx hs = { &fx, sv, SIGSTOP, sw_cluster_frame(fx.cl) + 1 };
  sw_cluster_set_hook(fx.cl, kill_hook, &hs);
  v.azimuth += 1;
  double t0 = sw_now_ms();
  frame_ok(&fx, &v, &st);
  sw_cluster_set_hook(fx.cl, NULL, NULL);
  double stopped_frame = st.total_ms;
  int stopped_reissued = st.reissued;
  int n = sw_cluster_workers(fx.cl);
  while (sw_cluster_workers(fx.cl) == n && sw_now_ms() - t0 < 3000) {
    v.azimuth += 1;
    frame_ok(&fx, &v, &st);
  }
  double stopped_drop = sw_now_ms() - t0;
  print_message("  SIGKILL, idle: dropped after %.1f ms (socket EOF)\n", kill_ms);
  print_message("  SIGSTOP, idle: dropped after %.0f ms (silence rule, 500 ms)\n", stop_ms);
  print_message("  SIGSTOP during a frame: that frame took %.0f ms (%d re-issue), the worker "
                "was dropped %.0f ms after the frame began (silence rule)\n", stopped_frame,
                stopped_reissued, stopped_drop);
  print_message("  SIGKILL during a frame: median frame %.1f ms, with the kill %.1f ms "
                "(+%.1f ms; %d of 4 kills landed mid-frame)\n", mn, mf, mf - mn, nf);
  assert_true(kill_ms < 100);
  /* (stopped_reissued is 0 when the signal landed after its strips.) */
  assert_true(stopped_drop < 900);
  kill(sw_cluster_pid(fx.cl, hs.victim), SIGKILL);
  kill(sw_cluster_pid(fx.cl, hs.victim), SIGCONT);
  fixture_free(&fx);
}

typedef struct {
  uint32_t frame;   /* 0: every frame */
  int ms;
} sleep_ctx;

/* The coordinator's own work blocking its loop right after the FRAMEs are
 * queued (a heavy first frame encodes and writes tens of megabytes). */
static void
sleep_hook(void *arg, sw_cluster *cl, uint32_t frame)
{
  (void)cl;
  sleep_ctx *h = arg;
  if (h->frame == 0 || frame == h->frame)
    usleep((useconds_t)h->ms * 1000);
}

/* A coordinator blocked for 4x the deadline minimum after queueing a frame
 * (the first, then a later one): the workers did their part in time, their
 * strips wait in the sockets; nobody is dropped, every frame is serial's. */
static void
test_coordinator_blocked(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene(&fx, 64, 1, 1);
  sleep_ctx h = { 0, 400 };
  sw_cluster_opts o = { .method = SW_PARTITION_WEIGHTED, .workers = 3, .deadline_min_ms = 100,
                        .silence_ms = 100, .heartbeat_ms = 20, .frame_hook = sleep_hook,
                        .hook_arg = &h };
  fixture_start(&fx, &o);
  sw_view v = { 20, 10, 96, 80, 1.0 };
  sw_cluster_frame_stats st;
  for (int f = 1; f <= 4; f++) {
    h.frame = f == 1 || f == 3 ? (uint32_t)f : 1000;
    v.azimuth += 40;   /* every axis: the frames ship rows */
    frame_ok(&fx, &v, &st);
    assert_int_equal(st.serial, 0);
    assert_int_equal(st.dropped, 0);
    assert_int_equal(st.nworkers, 3);
  }
  fixture_free(&fx);
}

/* A paused coordinator (the loop not run for 1 s, 10x the silence limit):
 * between frames, with idle workers whose heartbeats sit in the sockets,
 * and in the middle of a frame, with their strips there.  Nobody is
 * dropped; a worker stopped for real is still dropped afterwards. */
static void
test_coordinator_paused(void **state)
{
  (void)state;
  fixture fx;
  fixture_scene(&fx, 40, 0, 1);
  sleep_ctx h = { 1000, 1000 };
  sw_cluster_opts o = { .method = SW_PARTITION_WEIGHTED, .workers = 2, .deadline_min_ms = 150,
                        .silence_ms = 100, .heartbeat_ms = 20, .frame_hook = sleep_hook,
                        .hook_arg = &h };
  fixture_start(&fx, &o);
  sw_view v = { 20, 10, 64, 48, 1.0 };
  sw_cluster_frame_stats st;
  frame_ok(&fx, &v, &st);
  usleep(1000 * 1000);   /* between frames */
  for (int f = 0; f < 2; f++) {
    v.azimuth += 7;
    frame_ok(&fx, &v, &st);
    assert_int_equal(st.dropped, 0);
    assert_int_equal(st.nworkers, 2);
  }
  h.frame = sw_cluster_frame(fx.cl) + 1;   /* in the middle of the next one */
  v.azimuth += 7;
  frame_ok(&fx, &v, &st);
  assert_int_equal(st.dropped, 0);
  v.azimuth += 7;
  frame_ok(&fx, &v, &st);
  assert_int_equal(st.dropped, 0);
  assert_int_equal(sw_cluster_workers(fx.cl), 2);
  /* The rules still work: a stopped worker goes within the silence limit. */
  kill_and_reap(&fx, 0, SIGSTOP);
  double ms = time_to_drop(&fx, 2, 3000);
  print_message("  a worker stopped after the pauses was dropped after %.0f ms\n", ms);
  assert_int_equal(sw_cluster_workers(fx.cl), 1);
  kill(sw_cluster_pid(fx.cl, 0), SIGKILL);
  kill(sw_cluster_pid(fx.cl, 0), SIGCONT);
  fixture_free(&fx);
}

/* 600 idle TCP connections to the coordinator's port (more than
 * SW_CLUSTER_MAX_CONNS): a --respawn worker killed then must still rejoin at
 * once, the flood's oldest connections making room for it. */
static void
test_flood_respawn(void **state)
{
  (void)state;
  struct rlimit rl;
  assert_int_equal(getrlimit(RLIMIT_NOFILE, &rl), 0);
  if (rl.rlim_cur < 2000 && rl.rlim_max >= 2000) {
    rl.rlim_cur = 2000;
    assert_int_equal(setrlimit(RLIMIT_NOFILE, &rl), 0);
  }
  if (rl.rlim_cur < 2000) {
    print_message("  fewer than 2000 file descriptors; skipped\n");
    skip();
  }
  fixture fx;
  fixture_scene(&fx, 32, 0, 1);
  sw_cluster_opts o = { .method = SW_PARTITION_WEIGHTED, .workers = 2, .respawn = 1 };
  fixture_start(&fx, &o);
  sw_view v = { 20, 10, 48, 40, 1.0 };
  sw_cluster_frame_stats st;
  frame_ok(&fx, &v, &st);
  enum { N = 600 };
  static int fds[N];
  struct sockaddr_in a;
  memset(&a, 0, sizeof a);
  a.sin_family = AF_INET;
  a.sin_port = htons((uint16_t)sw_cluster_port(fx.cl));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  int opened = 0;
  for (int i = 0; i < N; i++) {
    fds[i] = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK, 0);
    assert_true(fds[i] >= 0);
    if (connect(fds[i], (struct sockaddr *)&a, sizeof a) == 0 || errno == EINPROGRESS)
      opened++;
    if (i % 50 == 49)
      sw_cluster_wait(fx.cl, 1000, 5);   /* the coordinator accepts them */
  }
  /* Let the coordinator accept them (SYNs over the listen backlog are
   * retried after a second). */
  double w0 = sw_now_ms();
  while (sw_now_ms() - w0 < 1500)
    sw_cluster_wait(fx.cl, 1000, 20);
  print_message("  %d connections open at the coordinator\n", sw_cluster_connections(fx.cl));
  /* The flood goes on after the kill: new connections race the respawned
   * worker for the slot its predecessor left. */
  enum { M = 400 };
  static int more[M];
  int nmore = 0;
  kill_and_reap(&fx, 0, SIGKILL);
  double t0 = sw_now_ms();
  while (sw_cluster_workers(fx.cl) < 2 || sw_cluster_worker_id(fx.cl, 0) >= 0) {
    for (int k = 0; k < 4 && nmore < M; k++, nmore++) {
      more[nmore] = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK, 0);
      assert_true(more[nmore] >= 0);
      (void)connect(more[nmore], (struct sockaddr *)&a, sizeof a);
    }
    sw_cluster_wait(fx.cl, 1000, 10);
    if (sw_now_ms() - t0 > 4000)
      break;
  }
  double ms = sw_now_ms() - t0;
  print_message("  %d idle connections; the respawned worker rejoined %.0f ms after the kill\n",
                opened, ms);
  assert_int_equal(sw_cluster_workers(fx.cl), 2);
  assert_true(ms < 2000);
  v.azimuth += 10;
  frame_ok(&fx, &v, &st);
  assert_int_equal(st.nworkers, 2);
  for (int i = 0; i < N; i++)
    close(fds[i]);
  for (int i = 0; i < nmore; i++)
    close(more[i]);
  fixture_free(&fx);
}

static void
test_parse_listen(void **state)
{
  (void)state;
  struct sockaddr_storage a;
  sw_diag d = { "" };
  assert_int_equal(sw_cluster_parse_listen(&a, "127.0.0.1:0", &d), 0);
  assert_int_equal(a.ss_family, AF_INET);
  assert_int_equal(sw_cluster_parse_listen(&a, "0.0.0.0:7700", &d), 0);
  assert_int_equal(ntohs(((struct sockaddr_in *)&a)->sin_port), 7700);
  assert_int_equal(sw_cluster_parse_listen(&a, "[::1]:9", &d), 0);
  assert_int_equal(a.ss_family, AF_INET6);
  assert_int_equal(sw_cluster_parse_listen(&a, "127.0.0.1", &d), SW_EINVAL);
  assert_int_equal(sw_cluster_parse_listen(&a, "127.0.0.1:70000", &d), SW_EINVAL);
  assert_int_equal(sw_cluster_parse_listen(&a, "localhost:80", &d), SW_EINVAL);
  assert_int_equal(sw_cluster_parse_listen(&a, "::1:80", &d), SW_EINVAL);
  assert_int_equal(sw_cluster_parse_listen(&a, ":80", &d), SW_EINVAL);
  assert_int_equal(sw_cluster_parse_listen(&a, "1.2.3.4:-1", &d), SW_EINVAL);
}

/* --listen 0.0.0.0 with --hosts (issue 11): each host is told the address
 * of this machine's route to it, not this machine's name (which may
 * resolve to 127.0.0.1 on the host).  A fake ssh records the command and
 * runs it here. */
static void
test_listen_any_hosts(void **state)
{
  (void)state;
  sw_diag d = { "" };
  char ip[80];
  assert_int_equal(sw_cluster_address_for("127.0.0.1", AF_INET, ip, sizeof ip, &d), 0);
  assert_string_equal(ip, "127.0.0.1");
  /* A name that does not resolve here (an ssh alias): an interface's
   * address, or an error asking for --listen ADDR:PORT. */
  int r = sw_cluster_address_for("no-such-host.invalid", AF_INET, ip, sizeof ip, &d);
  if (r == 0)
    assert_true(strncmp(ip, "127.", 4) != 0);
  else
    assert_non_null(strstr(d.msg, "--listen ADDR:PORT"));

  char out[4096], ssh[4096], hosts[4096], script[9000];
  snprintf(out, sizeof out, "%s", sw_test_tmp_path(".ssh-cmd"));
  snprintf(ssh, sizeof ssh, "%s", sw_test_tmp_path(".fake-ssh"));
  snprintf(hosts, sizeof hosts, "%s", sw_test_tmp_path(".hosts"));
  int n = snprintf(script, sizeof script,
                   "#!/bin/sh\nfor last; do :; done\nprintf '%%s\\n' \"$last\" > '%s'\n"
                   "eval \"set -- $last\"\nw=$1; shift\nexec \"${FAKE_WORKER:-$w}\" \"$@\"\n",
                   out);
  sw_test_write_file(ssh, script, (size_t)n);
  chmod(ssh, 0700);
  sw_test_write_file(hosts, "127.0.0.1\n", 10);
  setenv("SHEARWARP_SSH", ssh, 1);
  fixture fx;
  fixture_scene(&fx, 32, 0, 1);
  sw_cluster_opts o = { .method = SW_PARTITION_WEIGHTED, .hosts_file = hosts,
                        .listen = "0.0.0.0:0", .threads = 1 };
  /* No --remote-worker: the absolute path beside this program (the fake
   * ssh runs the real worker instead). */
  setenv("FAKE_WORKER", find_worker(), 1);
  o.quiet = 1;
  if (sw_cluster_create(&fx.cl, &fx.loop, fx.coord, &o, &d) != 0)
    fail_msg("cluster: %s", d.msg);
  unsetenv("SHEARWARP_SSH");
  unsetenv("FAKE_WORKER");
  FILE *fp = fopen(out, "r");
  assert_non_null(fp);
  char line[8192] = "";
  assert_non_null(fgets(line, sizeof line, fp));
  fclose(fp);
  print_message("  the host was told: %s", line);
  char want[64];
  snprintf(want, sizeof want, "'--connect' '127.0.0.1:%d'", sw_cluster_port(fx.cl));
  assert_non_null(strstr(line, want));
  char self[4096], dir[4096], path[4200];
  ssize_t sn = readlink("/proc/self/exe", self, sizeof self - 1);
  assert_true(sn > 0);
  self[sn] = '\0';
  *strrchr(self, '/') = '\0';
  assert_non_null(realpath(self, dir));
  snprintf(path, sizeof path, "'%s/worker' ", dir);
  assert_true(strncmp(line, path, strlen(path)) == 0);
  assert_int_equal(sw_cluster_wait(fx.cl, 1, 5000), 1);
  sw_view v = { 10, 20, 64, 64, 1.0 };
  frame_ok(&fx, &v, NULL);
  fixture_free(&fx);
  remove(out);
  remove(ssh);
  remove(hosts);
}

/* MIP and MinIP (sw_mip.h): every method, sheared strips merged and m1/m2's
 * partials combined by the better code (in the binary swap and at the
 * coordinator), gives the serial image bit for bit.  MinIP sees the phantom
 * inverted, so that its minima are more than the background. */
static void
test_projection_methods(void **state)
{
  (void)state;
  const sw_partition_method methods[] = { SW_PARTITION_M1, SW_PARTITION_M2, SW_PARTITION_M3,
                                          SW_PARTITION_M4, SW_PARTITION_WEIGHTED };
  const double views[][2] = { { 30, 20 }, { 135, -50 }, { 45, 90 } };
  for (int mode = SW_MODE_MIP; mode <= SW_MODE_MINIP; mode++)
    for (size_t mi = 0; mi < 5; mi++)
      for (int workers = 2; workers <= 4; workers++) {
        if (methods[mi] == SW_PARTITION_M1 ? workers == 3 : workers != 3)
          continue;   /* m1's swap: powers of two; the others: an odd split */
        fixture fx;
        memset(&fx, 0, sizeof fx);
        sw_diag d = { "" };
        assert_int_equal(sw_volume_phantom(&fx.vol, 40, &d), 0);
        if (mode == SW_MODE_MINIP) {
          uint8_t *p = fx.vol->data;
          for (size_t i = 0; i < fx.vol->nvoxels; i++)
            p[i] = (uint8_t)(255 - p[i]);
          assert_int_equal(sw_volume_update_range(fx.vol, &d), 0);
        }
        const char *t = "0 0 0 0 0\n30 0.2 0.2 0.3 0.9\n160 0.1 1 0.7 0.3\n255 0.6 1 1 1\n";
        assert_int_equal(sw_tf_parse(&fx.tf, t, strlen(t), "t.tf", &d), 0);
        sw_render_opts ro = { .mode = mode, .supersample = 1.5, .threads = 1,
                              .substeps = workers == 4 ? 2 : 1 };
        fixture_renderers(&fx, &ro, 0);
        sw_cluster_opts o = { .method = methods[mi], .workers = workers };
        fixture_start(&fx, &o);
        for (size_t vi = 0; vi < 3; vi++) {
          sw_view v = { views[vi][0], views[vi][1], 64, 48, 1.0 };
          sw_cluster_frame_stats st;
          frame_ok(&fx, &v, &st);
          assert_int_equal(st.serial, 0);
          assert_int_equal(st.dropped, 0);
          assert_int_equal(st.swapped, methods[mi] == SW_PARTITION_M1);
        }
        fixture_free(&fx);
      }
}

int
main(int argc, char **argv)
{
  /* Started by a cluster as its worker (test_shm_liars). */
  if (argc > 1 && strcmp(argv[1], "--connect") == 0)
    return shm_liar_main(argc, argv);
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_parse_listen),
    cmocka_unit_test(test_listen_any_hosts),
    cmocka_unit_test(test_bit_identical),
    cmocka_unit_test(test_partial_methods),
    cmocka_unit_test(test_projection_methods),
    cmocka_unit_test(test_heterogeneous),
    cmocka_unit_test(test_kill_between_frames),
    cmocka_unit_test(test_kill_during_frame),
    cmocka_unit_test(test_hung_worker),
    cmocka_unit_test(test_pipelined_faults),
    cmocka_unit_test(test_swap_faults),
    cmocka_unit_test(test_all_gone),
    cmocka_unit_test(test_join_mid_orbit),
    cmocka_unit_test(test_intruders),
    cmocka_unit_test(test_reflection),
    cmocka_unit_test(test_faulty_peer),
    cmocka_unit_test(test_shm_liars),
    cmocka_unit_test(test_straggler),
    cmocka_unit_test(test_quiet_orbit),
    cmocka_unit_test(test_slow_quarter),
    cmocka_unit_test(test_orbit_faults),
    cmocka_unit_test(test_detection_times),
    cmocka_unit_test(test_coordinator_blocked),
    cmocka_unit_test(test_coordinator_paused),
    cmocka_unit_test(test_flood_respawn),
  };
  /* SW_TEST_FILTER=test_straggler runs one test (a cmocka pattern). */
  if (getenv("SW_TEST_FILTER") != NULL)
    cmocka_set_test_filter(getenv("SW_TEST_FILTER"));
  return cmocka_run_group_tests_name("cluster (sockets)", tests, NULL, NULL);
}
