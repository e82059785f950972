/* cluster.c: the coordinator's cluster mode over libuv TCP (see cluster.h):
 * setting up and tearing down.
 *
 * The cluster owns the listening socket, one connection per worker (its
 * socket in conn.c, its clocks in policy.h), the launched children
 * (launch.c) and one timer that checks every deadline (cluster_frame.c).
 * Frames are sw_cengine's: the cluster only carries its messages
 * (cluster_worker.c) and tells it which workers were lost.
 *
 * A worker's speed: CALIBRATE, answered when it joins, gives samples per
 * millisecond on a calibration phantom.  That number decides its share of
 * its first frame only (scaled into the engine's units, the cost of the
 * run-length encoding's scanlines, by the ratio measured on the workers
 * that already have frame timings; 1 when there are none).  Its first
 * frame's strip timings then replace it as is, and every later frame moves
 * it by SW_SPEED_ALPHA (sw_partition.h).
 */
#include "cluster_int.h"

#include <ifaddrs.h>
#include <net/if.h>
#include <netdb.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* ---- logging ---- */

void
sw__cluster_note(const sw_cluster *cl, const char *fmt, ...)
{
  if (cl->o.quiet)
    return;
  char line[1024];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(line, sizeof line, fmt, ap);
  va_end(ap);
  fprintf(stderr, "cluster: %s\n", line);
}

const char *
sw__cluster_who(const sw__conn *c)
{
  return c->name[0] ? c->name : "(unnamed)";
}

/* ---- connections: closing ---- */

static void
sw__on_closed(sw_conn *io)
{
  sw__conn *c = io->data;
  sw_cluster *cl = c->cl;
  sw_shmring_free(c->ring);   /* a lost worker's ring is never read again */
  for (sw__conn **p = &cl->conns; *p != NULL; p = &(*p)->next)
    if (*p == c) {
      *p = c->next;
      break;
    }
  cl->nconns--;
  cl->handles--;
  free(c);
}

/* Takes c out of the engine (its unfinished strips are planned again over
 * the others) and closes it.  Pending writes end with UV_ECANCELED before
 * the close callback frees c. */
void
sw__cluster_close(sw__conn *c)
{
  sw_cluster *cl = c->cl;
  if (c->state == SW__CONN_CLOSING)
    return;
  c->state = SW__CONN_CLOSING;
  if (c->launch >= 0 && c->launch < cl->ch.n)
    cl->ch.kids[c->launch].joined = 0;
  if (c->id >= 0) {
    /* Lost during the oldest frame in flight; no later frame counts its
     * figures. */
    for (int i = 0; i < cl->nfl; i++) {
      sw__flight *f = &cl->fl[i];
      int k = sw__cluster_rep(f, c);
      if (k >= 0)
        f->fs.w[k].dropped = 1;
    }
    if (cl->nfl > 0)
      cl->fl[0].fs.dropped++;
    sw_diag d = { "" };
    int swapping = cl->nfl > 0 && sw_cengine_swapping(cl->ce);
    if (sw_cengine_drop_worker(cl->ce, c->id, &d) != 0 && cl->nfl > 0 && !cl->frame_err) {
      cl->frame_err = SW_ENOMEM;
      cl->frame_diag = d;
    }
    if (swapping && !sw_cengine_swapping(cl->ce))
      sw__cluster_swap_reset(cl);   /* the others wait for it in vain: new plan */
    c->id = -1;
    cl->need_dispatch = 1;
    cl->peers_gen++;
  }
  sw_conn_close(&c->io);
}

/* Drops a worker with one logged line saying why (always printed). */
void
sw__cluster_drop(sw__conn *c, const char *fmt, ...)
{
  if (c->state == SW__CONN_CLOSING)
    return;
  char why[1024];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(why, sizeof why, fmt, ap);
  va_end(ap);
  if (!c->cl->closing)
    fprintf(stderr, "cluster: dropping worker %s (%s): %s\n", sw__cluster_who(c), c->io.peer, why);
  sw__cluster_close(c);
}

static void
sw__on_failed(sw_conn *io, const char *why)
{
  sw__cluster_drop(io->data, "%s", why);
}

/* Closes c once what is queued has been written (AUTH_FAIL, BYE); the
 * handle is closed on the peer's EOF or when the deadline passes
 * (sw__judge). */
void
sw__cluster_close_after_flush(sw__conn *c)
{
  sw_cluster *cl = c->cl;
  if (c->state == SW__CONN_CLOSING)
    return;
  if (c->id >= 0) {
    /* Leaving the engine first, as sw__cluster_close does. */
    sw_diag d = { "" };
    (void)sw_cengine_drop_worker(cl->ce, c->id, &d);
    c->id = -1;
    cl->need_dispatch = 1;
  }
  if (c->launch >= 0 && c->launch < cl->ch.n)
    cl->ch.kids[c->launch].joined = 0;
  c->state = SW__CONN_CLOSING;
  sw_policy_arm(&c->pw, sw_now_ms(), SW__CLOSE_GRACE_MS);
  sw_conn_shutdown(&c->io);
}

static const sw_conn_cbs sw__cluster_conn_cbs = {
  sw__cluster_on_message, sw__cluster_on_received, sw__cluster_on_written, sw__on_failed,
  sw__on_closed,
};

static void
sw__on_connection(uv_stream_t *server, int status)
{
  sw_cluster *cl = server->data;
  if (status < 0) {
    fprintf(stderr, "cluster: accepting a connection failed: %s\n", uv_strerror(status));
    return;
  }
  sw__conn *c = calloc(1, sizeof *c);
  if (c == NULL) {
    fprintf(stderr, "cluster: out of memory for a connection\n");
    return;
  }
  c->cl = cl;
  c->id = -1;
  c->launch = -1;
  c->state = SW__CONN_HELLO;
  if (sw_conn_init(&c->io, cl->loop, &sw__cluster_conn_cbs, c, SW_ROLE_COORDINATOR, SW_CLUSTER_READ_CAP,
                   cl->o.write_cap) != 0) {
    free(c);
    return;
  }
  c->next = cl->conns;
  cl->conns = c;
  cl->nconns++;
  cl->handles++;
  const char *why = "";
  if (sw_conn_accept(&c->io, server, &why) != 0) {
    fprintf(stderr, "cluster: accepting a connection failed: %s\n", why);
    sw__cluster_close(c);
    return;
  }
  /* A flood of idle connections must not keep the run's own workers out
   * (a respawned one must rejoin): the unauthenticated ones have their own
   * cap, and when it or the total cap is reached the oldest of them goes,
   * not the newcomer. */
  int live = 0, unauth = 0;
  sw__conn *oldest = NULL;
  for (sw__conn *o = cl->conns; o != NULL; o = o->next) {
    live += o->state != SW__CONN_CLOSING;
    if (o != c && (o->state == SW__CONN_HELLO || o->state == SW__CONN_AUTH)) {
      unauth++;
      oldest = o;   /* the list is newest first */
    }
  }
  if (oldest != NULL && (unauth >= SW_CLUSTER_MAX_UNAUTH || live > SW_CLUSTER_MAX_CONNS)) {
    sw__cluster_drop(oldest, "not authenticated, and %d connections wait (cap %d): the oldest goes",
             unauth + 1, SW_CLUSTER_MAX_UNAUTH);
    live--;
  }
  if (live > SW_CLUSTER_MAX_CONNS || cl->closing) {
    sw__cluster_drop(c, "too many connections (%d)", live);
    return;
  }
  sw_policy_worker_init(&c->pw, sw_now_ms(), SW_CLUSTER_HANDSHAKE_MS);
  if (sw_conn_start(&c->io, &why) != 0)
    sw__cluster_drop(c, "cannot read: %s", why);
}

/* ---- children ---- */

const char *
sw_cluster_transport(const sw_cluster *cl)
{
  for (int i = 0; i < cl->ch.n; i++)
    if (cl->ch.kids[i].local && cl->ch.shm)
      return "shm";
  return "tcp";
}

int
sw_cluster_launch(sw_cluster *cl, double slow, sw_diag *diag)
{
  return sw_launch_spawn(&cl->ch, slow, diag);
}

/* ---- running the loop ---- */

static int
sw__joined(const sw_cluster *cl)
{
  int n = 0;
  for (const sw__conn *c = cl->conns; c != NULL; c = c->next)
    n += c->state == SW__CONN_JOINED;
  return n;
}

static int
sw__handshaking(const sw_cluster *cl)
{
  int n = 0;
  for (const sw__conn *c = cl->conns; c != NULL; c = c->next)
    n += c->state == SW__CONN_HELLO || c->state == SW__CONN_AUTH ||
         c->state == SW__CONN_CALIBRATE;
  return n;
}

int
sw_cluster_wait(sw_cluster *cl, int n, double ms)
{
  double end = sw_now_ms() + ms;
  sw__cluster_ticks_start(cl);
  while (sw__joined(cl) < n && sw_now_ms() < end) {
    uv_run(cl->loop, UV_RUN_ONCE);
    sw_launch_reap_all(&cl->ch, 0);
    /* Every child gone and nobody half-way: nothing more will come. */
    if (cl->ch.n > 0 && sw_launch_running(&cl->ch) == 0 && sw__handshaking(cl) == 0)
      break;
  }
  sw__cluster_ticks_stop(cl);
  return sw__joined(cl);
}

int
sw_cluster_workers(const sw_cluster *cl)
{
  return sw__joined(cl);
}

pid_t
sw_cluster_pid(const sw_cluster *cl, int i)
{
  return i >= 0 && i < cl->ch.n ? cl->ch.kids[i].pid : -1;
}

int
sw_cluster_peer_port(const sw_cluster *cl, int i)
{
  for (const sw__conn *c = cl->conns; c != NULL; c = c->next)
    if (c->launch == i && c->state == SW__CONN_JOINED)
      return c->peer_port;
  return 0;
}

int
sw_cluster_worker_id(const sw_cluster *cl, int i)
{
  for (const sw__conn *c = cl->conns; c != NULL; c = c->next)
    if (c->launch == i && c->state != SW__CONN_CLOSING)
      return c->id;
  return -1;
}

int
sw_cluster_port(const sw_cluster *cl)
{
  return cl->port;
}

const char *
sw_cluster_secret(const sw_cluster *cl)
{
  return cl->secret;
}

uint32_t
sw_cluster_frame(const sw_cluster *cl)
{
  return cl->pol.frame;
}

int
sw_cluster_connections(const sw_cluster *cl)
{
  return cl->nconns;
}

void
sw_cluster_set_hook(sw_cluster *cl, void (*hook)(void *arg, sw_cluster *cl, uint32_t frame),
                    void *arg)
{
  cl->o.frame_hook = hook;
  cl->o.hook_arg = arg;
}

sw_cengine *
sw_cluster_engine(sw_cluster *cl)
{
  return cl->ce;
}

/* ---- setting up ---- */

int
sw_cluster_parse_listen(struct sockaddr_storage *addr, const char *spec, sw_diag *diag)
{
  char host[128];
  const char *colon, *h = spec;
  size_t hlen;
  memset(addr, 0, sizeof *addr);
  if (spec[0] == '[') {
    const char *close = strchr(spec, ']');
    if (close == NULL || close[1] != ':')
      return sw_diag_set(diag, SW_EINVAL, "--listen: expected ADDR:PORT or [IPV6]:PORT, got '%s'",
                         spec);
    h = spec + 1;
    hlen = (size_t)(close - h);
    colon = close + 1;
  } else {
    colon = strrchr(spec, ':');
    if (colon == NULL || memchr(spec, ':', (size_t)(colon - spec)) != NULL)
      return sw_diag_set(diag, SW_EINVAL, "--listen: expected ADDR:PORT or [IPV6]:PORT, got '%s'",
                         spec);
    hlen = (size_t)(colon - spec);
  }
  if (hlen == 0 || hlen >= sizeof host)
    return sw_diag_set(diag, SW_EINVAL, "--listen: no address in '%s'", spec);
  memcpy(host, h, hlen);
  host[hlen] = '\0';
  char *end;
  long port = strtol(colon + 1, &end, 10);
  if (colon[1] < '0' || colon[1] > '9' || *end != '\0' || port < 0 || port > 65535)
    return sw_diag_set(diag, SW_EINVAL, "--listen: port must be 0..65535, got '%s'", colon + 1);
  if (uv_ip4_addr(host, (int)port, (struct sockaddr_in *)addr) == 0)
    return 0;
  if (uv_ip6_addr(host, (int)port, (struct sockaddr_in6 *)addr) == 0)
    return 0;
  return sw_diag_set(diag, SW_EINVAL,
                     "--listen: '%s' is not a numeric IPv4 or IPv6 address (use 0.0.0.0 for "
                     "every interface)", host);
}

/* The numeric address of sa, IPv6 in brackets. */
static void
sw__addr_name(const struct sockaddr *sa, char *out, size_t cap)
{
  char ip[64] = "";
  if (sa->sa_family == AF_INET6) {
    uv_ip6_name((const struct sockaddr_in6 *)sa, ip, sizeof ip);
    snprintf(out, cap, "[%s]", ip);
  } else {
    uv_ip4_name((const struct sockaddr_in *)sa, ip, sizeof ip);
    snprintf(out, cap, "%s", ip);
  }
}

static int
sw__is_loopback(const struct sockaddr *sa)
{
  if (sa->sa_family == AF_INET)
    return (ntohl(((const struct sockaddr_in *)sa)->sin_addr.s_addr) >> 24) == 127;
  return IN6_IS_ADDR_LOOPBACK(&((const struct sockaddr_in6 *)sa)->sin6_addr);
}

int
sw_cluster_address_for(const char *host, int family, char *out, size_t cap, sw_diag *diag)
{
  /* The local end of the route to the host: a UDP socket connected to it
   * (nothing is sent) and getsockname. */
  struct addrinfo hints, *res = NULL;
  memset(&hints, 0, sizeof hints);
  hints.ai_family = family;
  hints.ai_socktype = SOCK_DGRAM;
  if (host != NULL && getaddrinfo(host, "9", &hints, &res) == 0) {
    for (struct addrinfo *ai = res; ai != NULL; ai = ai->ai_next) {
      int fd = socket(ai->ai_family, SOCK_DGRAM | SOCK_CLOEXEC, 0);
      if (fd < 0)
        continue;
      struct sockaddr_storage local;
      socklen_t len = sizeof local;
      int ok = connect(fd, ai->ai_addr, ai->ai_addrlen) == 0 &&
               getsockname(fd, (struct sockaddr *)&local, &len) == 0;
      close(fd);
      if (ok) {
        sw__addr_name((const struct sockaddr *)&local, out, cap);
        freeaddrinfo(res);
        return 0;
      }
    }
    freeaddrinfo(res);
  }
  /* The host's name does not resolve here (an ssh config alias): the first
   * address of an interface that is up and not loopback. */
  struct ifaddrs *ifs = NULL;
  if (getifaddrs(&ifs) == 0) {
    for (struct ifaddrs *i = ifs; i != NULL; i = i->ifa_next) {
      if (i->ifa_addr == NULL || i->ifa_addr->sa_family != family || !(i->ifa_flags & IFF_UP) ||
          sw__is_loopback(i->ifa_addr))
        continue;
      if (family == AF_INET6 &&
          IN6_IS_ADDR_LINKLOCAL(&((const struct sockaddr_in6 *)i->ifa_addr)->sin6_addr))
        continue;
      sw__addr_name(i->ifa_addr, out, cap);
      freeifaddrs(ifs);
      return 0;
    }
    freeifaddrs(ifs);
  }
  return sw_diag_set(diag, SW_ENOTFOUND,
                     "cluster: listening on every interface, and no address of this machine "
                     "that %s can reach was found: give --listen ADDR:PORT with one it can reach",
                     host ? host : "a worker");
}

/* What workers connect to: the listening address; when listening on every
 * interface, loopback for local workers (each host of --hosts is given the
 * address of its route in sw__launch_all), never this machine's name,
 * which may resolve to 127.0.0.1. */
static int
sw__connect_address(sw_cluster *cl, const struct sockaddr_storage *bound, sw_diag *diag)
{
  (void)diag;
  char ip[80] = "";
  int wildcard = 0;
  if (bound->ss_family == AF_INET) {
    const struct sockaddr_in *a = (const struct sockaddr_in *)bound;
    wildcard = a->sin_addr.s_addr == htonl(INADDR_ANY);
  } else {
    const struct sockaddr_in6 *a = (const struct sockaddr_in6 *)bound;
    static const struct in6_addr any = IN6ADDR_ANY_INIT;
    wildcard = memcmp(&a->sin6_addr, &any, sizeof any) == 0;
  }
  cl->listen_any = wildcard;
  cl->listen_family = bound->ss_family;
  if (wildcard)
    snprintf(ip, sizeof ip, "%s", bound->ss_family == AF_INET6 ? "[::1]" : "127.0.0.1");
  else
    sw__addr_name((const struct sockaddr *)bound, ip, sizeof ip);
  snprintf(cl->connect, sizeof cl->connect, "%s:%d", ip, cl->port);
  return 0;
}

static void
sw__on_handle_close(uv_handle_t *h)
{
  sw_cluster *cl = h->data;
  cl->handles--;
}

static int
sw__listen(sw_cluster *cl, sw_diag *diag)
{
  struct sockaddr_storage addr;
  const char *spec = cl->o.listen ? cl->o.listen : SW_CLUSTER_DEFAULT_LISTEN;
  int err = sw_cluster_parse_listen(&addr, spec, diag);
  if (err)
    return err;
  int r = uv_tcp_init(cl->loop, &cl->listener);
  if (r != 0)
    return sw_diag_set(diag, SW_EIO, "cluster: %s", uv_strerror(r));
  cl->listener.data = cl;
  cl->have_listener = 1;
  cl->handles++;
  if ((r = uv_tcp_bind(&cl->listener, (const struct sockaddr *)&addr, 0)) != 0 ||
      (r = uv_listen((uv_stream_t *)&cl->listener, 128, sw__on_connection)) != 0)
    return sw_diag_set(diag, SW_EIO, "cluster: cannot listen on %s: %s", spec, uv_strerror(r));
  struct sockaddr_storage bound;
  int len = (int)sizeof bound;
  if ((r = uv_tcp_getsockname(&cl->listener, (struct sockaddr *)&bound, &len)) != 0)
    return sw_diag_set(diag, SW_EIO, "cluster: %s", uv_strerror(r));
  cl->port = ntohs(bound.ss_family == AF_INET ? ((struct sockaddr_in *)&bound)->sin_port
                                               : ((struct sockaddr_in6 *)&bound)->sin6_port);
  return sw__connect_address(cl, &bound, diag);
}

static int
sw__launch_all(sw_cluster *cl, int *expected, sw_diag *diag)
{
  int err;
  *expected = 0;
  if (cl->o.hosts_file != NULL) {
    if ((err = sw_hosts_load(&cl->hosts, &cl->nhosts, cl->o.hosts_file, diag)) != 0)
      return err;
    long slots = 0;
    for (size_t h = 0; h < cl->nhosts; h++)
      slots += cl->hosts[h].slots;
    if (cl->o.method == SW_PARTITION_M1 && (slots & (slots - 1)) != 0)
      return sw_diag_set(diag, SW_EINVAL,
                         "cluster: --partition m1 (binary swap) needs a power-of-two number of "
                         "workers; %s has %ld slots", cl->o.hosts_file, slots);
    char self_worker[4096];
    const char *remote = cl->o.remote_worker;
    if (remote == NULL) {
      if ((err = sw_launch_self_worker(self_worker, sizeof self_worker, diag)) != 0)
        return err;
      remote = self_worker;
    }
    for (size_t h = 0; h < cl->nhosts; h++) {
      char conn[sizeof cl->connect], ip[80];
      if (cl->listen_any) {
        if ((err = sw_cluster_address_for(cl->hosts[h].name, cl->listen_family, ip, sizeof ip,
                                          diag)) != 0)
          return err;
        snprintf(conn, sizeof conn, "%s:%d", ip, cl->port);
        cl->ch.connect = conn;
      }
      int started = 0;
      err = sw_launch_spawn_hosts(&cl->ch, &cl->hosts[h], 1, remote, &started, diag);
      cl->ch.connect = cl->connect;
      if (err != 0)
        return err;
      *expected += started;
    }
    if (*expected == 0)
      return sw_diag_set(diag, SW_EIO, "cluster: no worker of %s could be started",
                         cl->o.hosts_file);
    return 0;
  }
  if ((err = sw_launch_worker_path(cl->ch.worker_path, sizeof cl->ch.worker_path,
                                   cl->o.worker_path, diag)) != 0)
    return err;
  for (int i = 0; i < cl->o.workers; i++) {
    double slow = i == cl->o.slow_index && cl->o.slow_factor > 1 ? cl->o.slow_factor : 1.0;
    int r = sw_cluster_launch(cl, slow, diag);
    if (r < 0)
      return r;
    (*expected)++;
  }
  return 0;
}

int
sw_cluster_create(sw_cluster **out, uv_loop_t *loop, sw_renderer *r,
                  const sw_cluster_opts *opts, sw_diag *diag)
{
  *out = NULL;
  sw_cluster *cl = calloc(1, sizeof *cl);
  if (cl == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "cluster: out of memory");
  cl->loop = loop;
  cl->r = r;
  cl->o = *opts;
  cl->peers_gen = 1;   /* a new connection's 0 differs: it gets the table */
  if (cl->o.method == SW_PARTITION_UNKNOWN)
    cl->o.method = SW_PARTITION_WEIGHTED;
  if (!(cl->o.join_ms > 0))
    cl->o.join_ms = SW_CLUSTER_JOIN_MS;
  if (!(cl->o.deadline_min_ms > 0))
    cl->o.deadline_min_ms = SW_CLUSTER_DEADLINE_MIN_MS;
  if (!(cl->o.deadline_factor > 0))
    cl->o.deadline_factor = SW_CLUSTER_DEADLINE_FACTOR;
  if (cl->o.write_cap == 0)
    cl->o.write_cap = SW_CLUSTER_WRITE_CAP;
  if (cl->o.heartbeat_ms == 0)
    cl->o.heartbeat_ms = SW_CLUSTER_HEARTBEAT_MS;
  if (cl->o.silence_ms == 0)
    cl->o.silence_ms = SW_CLUSTER_SILENCE_MS;
  if (cl->o.reissue_factor == 0)
    cl->o.reissue_factor = SW_CLUSTER_REISSUE_FACTOR;
  if (!(cl->o.reissue_min_ms > 0))
    cl->o.reissue_min_ms = SW_CLUSTER_REISSUE_MIN_MS;
  sw_policy_opts po = { cl->o.deadline_min_ms, cl->o.deadline_factor, cl->o.silence_ms,
                        cl->o.reissue_factor, cl->o.reissue_min_ms, SW_CLUSTER_HANDSHAKE_MS,
                        SW_CLUSTER_CALIBRATE_MS, SW__TICK_MS };
  sw_policy_init(&cl->pol, &po);
  cl->ch.connect = cl->connect;
  cl->ch.secret = cl->secret;
  cl->ch.threads = cl->o.threads;
  cl->ch.workers = cl->o.workers;
  cl->ch.respawn = cl->o.respawn;
  cl->ch.quiet = cl->o.quiet;
  cl->ch.shm = cl->o.transport != SW_CLUSTER_TRANSPORT_TCP;   /* local children only */
  cl->ch.shm_size = cl->o.shm_size;
  sw_msgbuf_init(&cl->scene);
  sw_msgbuf_init(&cl->out);
  /* A write to a worker that has gone must fail as EPIPE, not kill us. */
  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = SIG_IGN;
  sigaction(SIGPIPE, &sa, NULL);

  int err, expected = 0;
  if ((err = sw_auth_init(diag)) != 0 || (err = sw_auth_make_secret(cl->secret)) != 0) {
    err = sw_diag_set(diag, err ? err : SW_EIO, "cluster: cannot make a secret");
    goto fail;
  }
  /* --warp-late is the coordinator's warp. */
  int warp = cl->o.warp_late ? SW_CLUSTER_WARP_COORDINATOR : cl->o.warp;
  sw_cengine_opts eo = { .row_cache = cl->o.row_cache, .warp_late = cl->o.warp_late,
                         .bands = warp == SW_CLUSTER_WARP_WORKERS ? 1
                                  : warp == SW_CLUSTER_WARP_AUTO  ? SW_CENGINE_BANDS_AUTO : 0,
                         .emit = sw__cluster_emit, .emit_arg = cl };
  if ((err = sw_cengine_create(&cl->ce, r, cl->o.method, &eo, diag)) != 0 ||
      (err = sw_cengine_scene(cl->ce, &cl->scene, diag)) != 0)
    goto fail;
  cl->depth = sw_cengine_set_depth(cl->ce, cl->o.pipeline > 0 ? cl->o.pipeline
                                                                : SW_CLUSTER_PIPELINE);
  if ((err = uv_timer_init(loop, &cl->timer)) != 0) {
    err = sw_diag_set(diag, SW_EIO, "cluster: %s", uv_strerror(err));
    goto fail;
  }
  cl->timer.data = cl;
  cl->have_timer = 1;
  cl->handles++;
  if ((err = uv_check_init(loop, &cl->check)) != 0) {
    err = sw_diag_set(diag, SW_EIO, "cluster: %s", uv_strerror(err));
    goto fail;
  }
  cl->check.data = cl;
  cl->have_check = 1;
  cl->handles++;
  if ((err = sw__listen(cl, diag)) != 0 || (err = sw__launch_all(cl, &expected, diag)) != 0)
    goto fail;
  sw__cluster_note(cl, "listening on %s, port %d (workers connect to %s); waiting for %d worker%s",
           cl->o.listen ? cl->o.listen : SW_CLUSTER_DEFAULT_LISTEN, cl->port, cl->connect, expected,
           expected == 1 ? "" : "s");
  int joined = sw_cluster_wait(cl, expected, cl->o.join_ms);
  if (joined == 0 && cl->ch.n > 0 && sw_launch_running(&cl->ch) == 0) {
    /* Not a timeout: they are gone; say so at once, and how. */
    char how[640];
    sw_launch_describe_all(&cl->ch, how, sizeof how);
    err = sw_diag_set(diag, SW_EIO, "cluster: all %d worker%s exited before joining (%s; see "
                      "their messages above)", cl->ch.n, cl->ch.n == 1 ? "" : "s", how);
    goto fail;
  }
  if (joined == 0) {
    err = sw_diag_set(diag, SW_EIO, "cluster: none of the %d worker%s joined within %.0f ms "
                      "(see the messages above)", expected, expected == 1 ? "" : "s",
                      cl->o.join_ms);
    goto fail;
  }
  if (joined < expected)
    fprintf(stderr, "cluster: %d of %d workers joined within %.0f ms; going on with them\n",
            joined, expected, cl->o.join_ms);
  *out = cl;
  return 0;
fail:
  sw_cluster_free(cl);
  return err;
}

void
sw_cluster_free(sw_cluster *cl)
{
  if (cl == NULL)
    return;
  cl->closing = 1;
  cl->ch.closing = 1;
  sw_diag d = { "" };
  for (sw__conn *c = cl->conns; c != NULL; c = c->next) {
    if (c->state == SW__CONN_CLOSING)
      continue;
    if (sw_proto_conn_authenticated(&c->io.pc) &&
        sw_proto_encode_empty(&cl->out, SW_MSG_BYE, 0, &d) == 0)
      sw__cluster_send(c, &cl->out);
    sw__cluster_close_after_flush(c);
  }
  if (cl->have_listener)
    uv_close((uv_handle_t *)&cl->listener, sw__on_handle_close);
  /* Give the BYEs a moment to leave, then force what is left shut. */
  if (cl->have_timer) {
    double end = sw_now_ms() + SW__CLOSE_GRACE_MS;
    sw__cluster_ticks_start(cl);
    while (cl->handles > 1 + cl->have_check && sw_now_ms() < end)
      uv_run(cl->loop, UV_RUN_ONCE);
    sw__cluster_ticks_stop(cl);
    for (sw__conn *c = cl->conns; c != NULL; c = c->next)
      sw_conn_force_close(&c->io);
    uv_close((uv_handle_t *)&cl->timer, sw__on_handle_close);
  }
  if (cl->have_check)
    uv_close((uv_handle_t *)&cl->check, sw__on_handle_close);
  while (cl->handles > 0)
    uv_run(cl->loop, UV_RUN_ONCE);
  sw_launch_stop_all(&cl->ch, SW__REAP_GRACE_MS);
  memset(cl->secret, 0, sizeof cl->secret);
  sw_cengine_free(cl->ce);
  sw_msgbuf_free(&cl->scene);
  sw_msgbuf_free(&cl->out);
  sw_hosts_free(cl->hosts);
  sw_launch_children_free(&cl->ch);
  free(cl);
}
