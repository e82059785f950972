/* cluster.h: the coordinator's cluster mode over libuv TCP.
 *
 * A sw_cluster listens on one TCP address, launches its workers (local
 * processes, or over ssh from a hosts file), authenticates each connection
 * with the shared secret (sw_auth.h), sends it the scene and measures it
 * (CALIBRATE), and then renders frames: the transport-independent frame
 * logic is sw_cengine's (plan, the messages each worker needs, strips
 * merged, lost workers' strips planned again); this module moves its
 * messages over sockets, watches every connection (malformed, oversized,
 * out-of-order or unauthenticated input, overdue strips, an idle worker
 * silent past SW_CLUSTER_SILENCE_MS (heartbeats go both ways), a write
 * queue over its cap: that worker is dropped and its strips replanned),
 * re-issues a straggler's strips to the others (the first copy of each
 * scanline wins), and renders a frame itself when no worker is left.  The image is always the serial
 * renderer's, bit for bit.
 *
 * The module's parts: policy.c decides (deadlines, drops, re-issue) on a
 * clock and decoded events; conn.c is one worker's socket; launch.c starts,
 * reaps and respawns the workers; cli.c parses the options below.
 *
 * Handles follow libuv's rules: a connection is closed explicitly and freed
 * in its close callback; its pending writes end with UV_ECANCELED first.
 * Everything runs on the caller's loop, and only inside sw_cluster_create,
 * sw_cluster_wait, sw_cluster_render (or sw_cluster_submit, _collect and
 * _poll, for frames pipelined) and sw_cluster_free.
 */
#ifndef SW_CLUSTER_H
#define SW_CLUSTER_H

#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

#include <uv.h>

#include "sw_cengine.h"
#include "sw_partition.h"
#include "sw_renderer.h"

#define SW_CLUSTER_DEFAULT_LISTEN "127.0.0.1:0"
/* The worker's path on a remote machine, relative to the login's home
 * (ssh runs the command there): a checkout of shearwarp in ~/shearwarp. */
#define SW_CLUSTER_JOIN_MS 10000.0        /* workers' time to join at start */
#define SW_CLUSTER_HANDSHAKE_MS 5000.0    /* HELLO to AUTH, per connection */
#define SW_CLUSTER_CALIBRATE_MS 10000.0   /* CALIBRATE to its result */
#define SW_CLUSTER_DEADLINE_MIN_MS 1000.0 /* a worker's strips are overdue after */
#define SW_CLUSTER_DEADLINE_FACTOR 10.0   /* max(MIN, FACTOR x expected time) */
#define SW_CLUSTER_HEARTBEAT_MS 100.0    /* HEARTBEAT to every joined worker */
#define SW_CLUSTER_SILENCE_MS 500.0      /* an idle worker heard from nothing for longer: dropped */
/* A straggler's strips are re-issued when it is silent for SILENCE / 2, or
 * past FACTOR x its expected time x what the workers done this frame took
 * over theirs (policy.h), and MIN into the frame. */
#define SW_CLUSTER_REISSUE_FACTOR 4.0
#define SW_CLUSTER_REISSUE_MIN_MS 50.0
#define SW_CLUSTER_WRITE_CAP ((size_t)256 << 20)  /* bytes in flight per connection */
#define SW_CLUSTER_READ_CAP ((size_t)256 << 20)   /* largest message a worker may send */
#define SW_CLUSTER_MAX_CONNS 512          /* connections open at once */
#define SW_CLUSTER_MAX_UNAUTH 64          /* of them before AUTH; over it the oldest goes */
#define SW_CLUSTER_REPORT_MAX 64          /* workers reported per frame */
#define SW_CLUSTER_PIPELINE 3             /* frames in flight by default (measured: README) */
/* --warp: the workers warp their bands of the final image (sw_cengine_opts.bands), the
 * coordinator warps the strips as they come, or auto: bands for the frames whose final
 * image has no more pixels than their intermediate one (SW_CENGINE_BANDS_AUTO; measured:
 * README, "Workers warp their bands"). */
enum { SW_CLUSTER_WARP_AUTO = 0, SW_CLUSTER_WARP_WORKERS, SW_CLUSTER_WARP_COORDINATOR };

/* --transport: how local workers' strip bodies come back.  tcp: in their
 * STRIPs (zlib, stored on loopback); shm: through a shared-memory ring the
 * coordinator makes for each worker it forks (sw_shmring.h), TCP carrying
 * the rest; auto (the default): shm for forked local workers, tcp for ssh
 * ones (which cannot share memory with us). */
enum { SW_CLUSTER_TRANSPORT_AUTO = 0, SW_CLUSTER_TRANSPORT_TCP, SW_CLUSTER_TRANSPORT_SHM };

typedef struct sw_cluster sw_cluster;

typedef struct sw_cluster_opts {
  sw_partition_method method;   /* m1, m2, m3, m4 or weighted (0: weighted) */
  int workers;                  /* local workers to launch */
  const char *hosts_file;       /* or: ssh to every slot of this hosts file */
  const char *worker_path;      /* local worker binary; NULL: found beside the coordinator */
  const char *remote_worker;    /* remote path; NULL: the worker beside this coordinator,
                                 * absolute (sw_launch_self_worker) */
  const char *listen;           /* "ADDR:PORT"; NULL: SW_CLUSTER_DEFAULT_LISTEN */
  int threads;                  /* each local worker's threads; 0: cores / workers, at least 1 */
  int slow_index;               /* --slow-worker I:F: worker I (0-based launch order) */
  double slow_factor;           /* renders F times slower; 0 or 1: none */
  double join_ms;               /* 0: SW_CLUSTER_JOIN_MS */
  double deadline_min_ms;       /* 0: SW_CLUSTER_DEADLINE_MIN_MS */
  double deadline_factor;       /* 0: SW_CLUSTER_DEADLINE_FACTOR */
  size_t write_cap;             /* 0: SW_CLUSTER_WRITE_CAP */
  size_t row_cache;             /* bytes of rows a worker caches beyond the frame's
                                   (sw_cengine_opts.row_cache); 0: SW_CENGINE_ROW_CACHE */
  double heartbeat_ms;          /* 0: SW_CLUSTER_HEARTBEAT_MS; < 0: none sent */
  double silence_ms;            /* 0: SW_CLUSTER_SILENCE_MS; < 0: no silence rule */
  double reissue_factor;        /* 0: SW_CLUSTER_REISSUE_FACTOR; < 0: no re-issue */
  double reissue_min_ms;        /* 0: SW_CLUSTER_REISSUE_MIN_MS */
  int no_fallback;              /* with no worker left, fail the frame (SW_ECANCELED) */
  int respawn;                  /* start a lost local worker again (soak runs, long orbits) */
  int quiet;                    /* no notes on stderr (drops are still logged) */
  int pipeline;                 /* frames in flight at most (sw_cluster_submit); 0:
                                 * SW_CLUSTER_PIPELINE */
  int warp_late;                /* warp each frame whole at its end (sw_cengine_opts.warp_late) */
  int warp;                     /* who warps sheared frames: SW_CLUSTER_WARP_* (0: auto) */
  int transport;                /* SW_CLUSTER_TRANSPORT_* (0: auto) */
  size_t shm_size;              /* a local worker's ring, data bytes; 0: SW_SHMRING_SIZE */
  /* Tests: called once per frame after every worker's first messages are
   * queued and before the coordinator waits for strips. */
  void (*frame_hook)(void *arg, sw_cluster *cl, uint32_t frame);
  void *hook_arg;
} sw_cluster_opts;

/* One worker's part in a frame. */
typedef struct sw_cluster_worker_stats {
  char name[SW_PROTO_NAME_MAX + 1];
  int id;                       /* engine slot */
  int strips, rows;             /* strips merged from it, their scanlines */
  double render_ms;             /* its strips' render times, summed */
  double cost;                  /* their work (sw_cengine_strip_cost) */
  uint64_t bytes_to, bytes_from;
  int dropped;                  /* lost during this frame */
  int reissued;                 /* its strips were re-issued to others this frame */
  /* The speed model (sw_cengine_speed_rec): its planned share of the
   * frame's cost, the speed it was planned with, the timings folded into
   * its speed when the frame finished (cost per ms: the rate measured),
   * and its general speed after them. */
  double planned_share, speed, rate_cost, rate_ms, general;
  double quota;   /* the cores its CPU quota allowed, as it last reported (0: none) */
  /* The link the engine prices it by (bytes per ms, sw_cengine_link; inf:
   * loopback, 0: not measured) and whether its FRAMEs ask for raw strips. */
  double link;
  int raw;
} sw_cluster_worker_stats;

typedef struct sw_cluster_frame_stats {
  uint32_t frame;
  int axis;
  int nworkers;                 /* workers planned at the start (reported: at most REPORT_MAX) */
  sw_cluster_worker_stats w[SW_CLUSTER_REPORT_MAX];
  int dropped;                  /* workers lost during the frame */
  int joined;                   /* workers that joined during it (they start next frame) */
  int reissued;                 /* stragglers whose strips were re-issued */
  int serial;                   /* rendered by the coordinator itself */
  int swapped;                  /* m1: composited by binary swap among the workers */
  int shares_held;              /* its split kept the last shares (the dead band, sw_cengine.h) */
  uint64_t bytes_to, bytes_from;   /* all workers, this frame */
  double plan_ms;               /* sw_cengine_begin and the first messages */
  double plan_cpu_ms;           /* of it, the coordinator thread's CPU (the rest: waiting for a core) */
  double merge_ms;              /* decoding (inflating) and merging strips (not warping) */
  double warp_ms;               /* the warp: as the strips came, and what was left at the end */
  double warp_end_ms;           /* of it, sw_cengine_finish: after the last strip */
  double wait_ms;               /* in sw_cluster_collect, waiting for the frame's last strip */
  double band_warp_ms;          /* the workers' warps of their bands (BAND warp_ms), summed */
  int strips_shm, strips_tcp;   /* answers whose body came through a ring, or in the message */
  double total_ms;              /* request (submit) to final image */
  double imbalance;             /* max / mean of the workers' render times */
} sw_cluster_frame_stats;

/* Listens, launches the workers and waits (up to join_ms) until they have
 * joined: authenticated, given the scene and calibrated.  r is the
 * coordinator's renderer (classifier, encodings, factorization, warp, and
 * the serial fallback); it and loop outlive the cluster.  Fails when no
 * worker joins.  On failure *out is NULL and everything is released. */
int sw_cluster_create(sw_cluster **out, uv_loop_t *loop, sw_renderer *r,
                      const sw_cluster_opts *opts, sw_diag *diag);
/* BYE to every worker, closes every handle, reaps the children.  NULL is
 * accepted. */
void sw_cluster_free(sw_cluster *cl);

/* Renders one view through the workers into *out (created or reused as
 * sw_renderer_render does); st (may be NULL) receives the frame's figures. */
int sw_cluster_render(sw_cluster *cl, const sw_view *view, sw_image **out,
                      sw_cluster_frame_stats *st, sw_diag *diag);

/* Pipelined frames, when the views are known ahead (an orbit, a scripted
 * path): sw_cluster_submit plans a view and sends the workers their part
 * of it, sw_cluster_collect waits for the oldest frame submitted and gives
 * its image, while the workers go on with the later ones.  At most
 * opts.pipeline frames are in flight (m1: 1, its binary swap holds every
 * worker within one frame); frames come out in the order they went in,
 * each the image sw_cluster_render gives (the serial renderer's).  A lost
 * worker's strips are planned again in every frame in flight.  st's
 * total_ms is the frame's time from submit to image.  On an error every
 * frame in flight is given up. */
int sw_cluster_submit(sw_cluster *cl, const sw_view *view, sw_diag *diag);
int sw_cluster_collect(sw_cluster *cl, sw_image **out, sw_cluster_frame_stats *st,
                       sw_diag *diag);
int sw_cluster_in_flight(const sw_cluster *cl);
int sw_cluster_depth(const sw_cluster *cl);
/* Runs the loop once without waiting: heartbeats go, what came is read
 * and judged.  For a caller busy between frames for long (bench's serial
 * block): the workers' peer timeout (4 s) must not see a silent coordinator. */
void sw_cluster_poll(sw_cluster *cl);

/* Launches one more local worker (slow >= 1) at the next launch index;
 * it joins during later loop runs.  Returns the index, or an error. */
int sw_cluster_launch(sw_cluster *cl, double slow, sw_diag *diag);
/* Runs the loop until n workers have joined or ms have passed; returns the
 * number joined. */
int sw_cluster_wait(sw_cluster *cl, int n, double ms);
/* Workers joined (taking part in frames, or about to). */
int sw_cluster_workers(const sw_cluster *cl);
/* "shm" when local workers were given strip rings, else "tcp" (what bench prints). */
const char *sw_cluster_transport(const sw_cluster *cl);
/* The process of launch index i (ssh's for a remote worker), or -1. */
pid_t sw_cluster_pid(const sw_cluster *cl, int i);
/* The port launch index i's worker listens on for the other workers (m1's
 * swap), or 0 when it is not joined or said none. */
int sw_cluster_peer_port(const sw_cluster *cl, int i);
/* The engine slot of launch index i's connection, or -1 when not joined. */
int sw_cluster_worker_id(const sw_cluster *cl, int i);
/* The port listened on. */
int sw_cluster_port(const sw_cluster *cl);
sw_cengine *sw_cluster_engine(sw_cluster *cl);
/* The shared secret the workers authenticate with (hex): for a test's
 * stand-in worker, which must pass the handshake as a launched one does. */
const char *sw_cluster_secret(const sw_cluster *cl);
/* The last frame's number (the next sw_cluster_render's is one more). */
uint32_t sw_cluster_frame(const sw_cluster *cl);
/* Connections open, joined or not (closed ones not yet called back count). */
int sw_cluster_connections(const sw_cluster *cl);
/* Replaces opts.frame_hook and hook_arg (NULL: none). */
void sw_cluster_set_hook(sw_cluster *cl, void (*hook)(void *arg, sw_cluster *cl, uint32_t frame),
                         void *arg);

/* "ADDR:PORT" (ADDR an IPv4 address, or an IPv6 one in brackets) into
 * addr; SW_EINVAL with the reason otherwise. */
/* Listening on every interface (--listen 0.0.0.0:PORT or [::]:PORT), what a
 * worker on `host` is told to connect to: the local address of the route to
 * it (family AF_INET or AF_INET6; IPv6 in brackets), or, when the name does
 * not resolve here, the first non-loopback interface address; SW_ENOTFOUND
 * with a message asking for --listen ADDR:PORT when there is none. */
int sw_cluster_address_for(const char *host, int family, char *out, size_t cap, sw_diag *diag);
int sw_cluster_parse_listen(struct sockaddr_storage *addr, const char *spec,
                            sw_diag *diag);

/* Command-line helpers shared by render and bench (cli.c); each returns 0,
 * or -1 after printing "coordinator CMD: --OPT: what is wrong" (exit status
 * 2). */
/* --partition: m1, m2, m3, m4 or weighted. */
int sw_cluster_cli_partition(const char *cmd, const char *arg, sw_partition_method *out);
/* --slow-worker I:F: worker I (0-based) renders F times slower, F in [1, 1000]. */
int sw_cluster_cli_slow(const char *cmd, const char *arg, int *index, double *factor);
/* --heartbeat-ms MS (and the like): a time in (0, 600000] ms. */
int sw_cluster_cli_ms(const char *cmd, const char *opt, const char *arg, double *ms);
/* The cluster options of render and bench, by long name (without "--"):
 * workers, hosts, partition, listen, worker-path, remote-worker, respawn,
 * pipeline, warp-late, warp, transport, heartbeat-ms, slow-worker.  1 when handled, 0 when name is not one of
 * them, -1 after a usage message. */
int sw_cluster_cli_option(const char *cmd, sw_cluster_opts *o, int *have_partition,
                          const char *name, const char *arg);
/* Checks the cluster options together (--workers or --hosts, not both; the
 * options that need one of them). */
int sw_cluster_cli_check(const char *cmd, const sw_cluster_opts *o, int have_partition);

#endif
