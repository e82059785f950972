/* worker/main.c: bin/worker, the cluster's render process.
 *
 * A worker connects out to a coordinator, proves it knows the shared secret
 * (read as one line from standard input, never from the command line),
 * then hands every message the coordinator sends to the worker engine
 * (sw_wengine.h) and writes back what the engine answers: the strips of each
 * frame, calibration results, heartbeat echoes.  The framing, the decoders
 * and the order of the conversation are sw_proto's; this file owns only the
 * socket, the options and the logging.  The coordinator's socket is a
 * blocking POSIX one: a worker has nothing else to do while it renders.
 * m1's binary swap also talks to the other workers (peers.h), whose
 * sockets are polled beside the coordinator's.
 *
 * Exit status: 0 after BYE or the coordinator closing the connection once
 * authenticated; 1 on a failure (cannot connect, refused secret, protocol
 * violation, broken connection during the handshake); 2 on a usage error.
 */
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <unistd.h>

#include <sodium.h>

#include "sw_auth.h"
#include "sw_cpus.h"
#include "sw_error.h"
#include "sw_exit.h"
#include "sw_proto.h"
#include "sw_renderer.h"
#include "sw_wengine.h"
#include "sw_now.h"

#include "peers.h"

#define SW_WORKER_CONNECT_MS 10000      /* connect() to the coordinator */
#define SW_WORKER_HANDSHAKE_MS 15000    /* from connected to AUTH_OK */
#define SW_WORKER_SEND_TIMEOUT_S 60     /* a coordinator that stops reading */
#define SW_WORKER_READ_CHUNK (256 * 1024)
/* The largest payload this connection accepts: the largest inflated body
 * the protocol allows, plus room for a message's fixed fields.  The per-type
 * maxima (sw_wire_max_payload) are tighter for every type but ROWS. */
#define SW_WORKER_CONN_CAP (SW_PROTO_MAX_RAW + 64 * 1024)

typedef struct sw_worker_opts {
  const char *connect;
  char name[SW_PROTO_NAME_MAX + 1];
  int threads;          /* 0: what the CPU quota and affinity allow (sw_cpus_allowed) */
  double slow;
  int heartbeat_ms;
  int peer_timeout_ms;  /* 0: never give up on a silent coordinator */
  int strip_level;      /* zlib level of strips, -1: by the link (0 on loopback, else 1) */
  int verbose;
} sw_worker_opts;

static char sw__log_name[SW_PROTO_NAME_MAX + 1] = "";
static int sw__verbose = 0;

static void
sw__vlog(const char *fmt, va_list ap)
{
  char line[2048];
  vsnprintf(line, sizeof line, fmt, ap);
  if (sw__log_name[0] != '\0')
    fprintf(stderr, "worker %s: %s\n", sw__log_name, line);
  else
    fprintf(stderr, "worker: %s\n", line);
}

/* Errors are always printed; events only with --verbose. */
static void sw__err(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;
static void sw__info(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;

static void
sw__err(const char *fmt, ...)
{
  va_list ap;
  va_start(ap, fmt);
  sw__vlog(fmt, ap);
  va_end(ap);
}

static void
sw__info(const char *fmt, ...)
{
  if (!sw__verbose)
    return;
  va_list ap;
  va_start(ap, fmt);
  sw__vlog(fmt, ap);
  va_end(ap);
}

static void
sw__usage(FILE *f)
{
  fprintf(f,
          "usage: worker --connect HOST:PORT [OPTIONS] < secret\n"
          "\n"
          "The cluster's render process: connects to a coordinator, proves the shared\n"
          "secret, renders the strips of each frame it is sent.  The secret is read as\n"
          "one line from standard input (never from the command line).  Normally\n"
          "started by `coordinator render|bench --workers N` or `--hosts FILE`.\n"
          "\n"
          "  --connect HOST:PORT   the coordinator's address (IPv6 as [ADDR]:PORT)\n"
          "  --name NAME           name in the coordinator's logs (default hostname:pid;\n"
          "                        1..64 printable characters)\n"
          "  --threads K           render threads, 1..1024 (default: the CPUs its cgroup's\n"
          "                        quota and its affinity allow, at least 1)\n"
          "  --heartbeat-ms MS     heartbeat interval, also while rendering, 10..600000\n"
          "                        (default 250; the coordinator passes 100)\n"
          "  --peer-timeout-ms MS  exit 1 after MS without a byte from the coordinator\n"
          "                        (default 0: never; the coordinator passes 4000)\n"
          "  --strip-level L       zlib level of the strips it sends, 0..9, or auto\n"
          "                        (default: 0, stored, over loopback, where compressing\n"
          "                        costs more than it saves; else 1)\n"
          "  --slow F              stretch every render by F, 1..1000 (tests and\n"
          "                        benchmarks of heterogeneous clusters only)\n"
          "  --verbose             log every event on stderr (default: errors only)\n"
          "  --help                this text\n"
          "\n"
          "Exit status: 0 after the coordinator says BYE or closes the connection,\n"
          "1 on a failure (connection, refused secret, protocol violation), 2 on a\n"
          "usage error.\n");
}

static int
sw__usage_error(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;

static int
sw__usage_error(const char *fmt, ...)
{
  va_list ap;
  va_start(ap, fmt);
  sw__vlog(fmt, ap);
  va_end(ap);
  fprintf(stderr, "worker: run `worker --help` for the options\n");
  return SW_EXIT_USAGE;
}

static int
sw__parse_long(const char *opt, const char *s, long lo, long hi, long *out)
{
  char *end;
  errno = 0;
  long v = strtol(s, &end, 10);
  if (s[0] == '\0' || *end != '\0' || errno != 0 || v < lo || v > hi) {
    sw__usage_error("%s: expected an integer in %ld..%ld, got \"%s\"", opt, lo, hi, s);
    return -1;
  }
  *out = v;
  return 0;
}

static int
sw__printable_name(const char *s)
{
  size_t n = strlen(s);
  if (n == 0 || n > SW_PROTO_NAME_MAX)
    return 0;
  for (size_t i = 0; i < n; i++)
    if ((unsigned char)s[i] < 0x20 || (unsigned char)s[i] > 0x7e)
      return 0;
  return 1;
}

/* hostname:pid, the hostname shortened so the whole fits a HELLO name and
 * anything unprintable replaced. */
static void
sw__default_name(char out[SW_PROTO_NAME_MAX + 1])
{
  char host[256];
  if (gethostname(host, sizeof host) != 0)
    strcpy(host, "worker");
  host[sizeof host - 1] = '\0';
  char pid[24];
  snprintf(pid, sizeof pid, ":%ld", (long)getpid());
  int keep = SW_PROTO_NAME_MAX - (int)strlen(pid);
  for (char *c = host; *c; c++)
    if ((unsigned char)*c < 0x20 || (unsigned char)*c > 0x7e)
      *c = '?';
  snprintf(out, SW_PROTO_NAME_MAX + 1, "%.*s%s", keep, host[0] ? host : "worker", pid);
}

/* Returns -1 to go on, or an exit status. */
static int
sw__parse_args(sw_worker_opts *o, int argc, char **argv)
{
  memset(o, 0, sizeof *o);
  o->slow = 1.0;
  o->heartbeat_ms = 250;
  o->strip_level = -1;
  const char *name = NULL;
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
      sw__usage(stdout);
      return SW_EXIT_OK;
    }
    if (strcmp(a, "--verbose") == 0) {
      o->verbose = 1;
      continue;
    }
    /* Every other option takes a value, as "--opt VALUE" or "--opt=VALUE". */
    static const char *const with_value[] = { "--connect", "--name", "--threads", "--slow",
                                              "--heartbeat-ms", "--peer-timeout-ms",
                                              "--strip-level" };
    const char *opt = NULL, *val = NULL;
    for (size_t k = 0; k < sizeof with_value / sizeof with_value[0]; k++) {
      size_t n = strlen(with_value[k]);
      if (strcmp(a, with_value[k]) == 0) {
        if (i + 1 >= argc)
          return sw__usage_error("%s needs a value", a);
        opt = with_value[k];
        val = argv[++i];
        break;
      }
      if (strncmp(a, with_value[k], n) == 0 && a[n] == '=') {
        opt = with_value[k];
        val = a + n + 1;
        break;
      }
    }
    if (opt == NULL)
      return sw__usage_error("unknown option \"%s\"", a);
    long v;
    if (strcmp(opt, "--connect") == 0) {
      o->connect = val;
    } else if (strcmp(opt, "--name") == 0) {
      if (!sw__printable_name(val))
        return sw__usage_error("--name: 1..%d printable ASCII characters, got \"%s\"",
                               SW_PROTO_NAME_MAX, val);
      name = val;
    } else if (strcmp(opt, "--threads") == 0) {
      if (sw__parse_long(opt, val, 0, 1024, &v) != 0)
        return SW_EXIT_USAGE;
      o->threads = (int)v;
    } else if (strcmp(opt, "--heartbeat-ms") == 0) {
      if (sw__parse_long(opt, val, 10, 600000, &v) != 0)
        return SW_EXIT_USAGE;
      o->heartbeat_ms = (int)v;
    } else if (strcmp(opt, "--strip-level") == 0) {
      if (strcmp(val, "auto") == 0) {
        o->strip_level = -1;
      } else {
        if (sw__parse_long(opt, val, 0, 9, &v) != 0)
          return SW_EXIT_USAGE;
        o->strip_level = (int)v;
      }
    } else if (strcmp(opt, "--peer-timeout-ms") == 0) {
      if (sw__parse_long(opt, val, 0, 86400000, &v) != 0)
        return SW_EXIT_USAGE;
      o->peer_timeout_ms = (int)v;
    } else { /* --slow */
      char *end;
      errno = 0;
      double f = strtod(val, &end);
      if (val[0] == '\0' || *end != '\0' || errno != 0 || !isfinite(f) || f < 1.0 || f > 1000.0)
        return sw__usage_error("--slow: expected a number in [1, 1000], got \"%s\"", val);
      o->slow = f;
    }
  }
  if (o->connect == NULL)
    return sw__usage_error("--connect HOST:PORT is required");
  if (name != NULL)
    snprintf(o->name, sizeof o->name, "%s", name);
  else
    sw__default_name(o->name);
  return -1;
}

/* Splits "host:port" or "[v6]:port" into host and port. */
static int
sw__split_addr(const char *s, char *host, size_t hcap, char *port, size_t pcap)
{
  const char *colon;
  size_t hlen;
  const char *h = s;
  if (s[0] == '[') {
    const char *close = strchr(s, ']');
    if (close == NULL || close[1] != ':')
      return -1;
    h = s + 1;
    hlen = (size_t)(close - h);
    colon = close + 1;
  } else {
    colon = strrchr(s, ':');
    if (colon == NULL || memchr(s, ':', (size_t)(colon - s)) != NULL)
      return -1;   /* no port, or a bare IPv6 address */
    hlen = (size_t)(colon - s);
  }
  const char *p = colon + 1;
  size_t plen = strlen(p);
  if (hlen == 0 || hlen >= hcap || plen == 0 || plen >= pcap)
    return -1;
  char *end;
  errno = 0;
  long v = strtol(p, &end, 10);
  if (*end != '\0' || errno != 0 || v < 1 || v > 65535 || p[0] == '+' || p[0] == '-')
    return -1;
  memcpy(host, h, hlen);
  host[hlen] = '\0';
  memcpy(port, p, plen + 1);
  return 0;
}

/* Connects to host:port, each address in turn, each within the timeout. */
static int
sw__connect(const char *addr, int timeout_ms, sw_diag *d)
{
  char host[256], port[8];
  if (sw__split_addr(addr, host, sizeof host, port, sizeof port) != 0)
    return sw_diag_set(d, SW_EINVAL, "--connect: expected HOST:PORT or [IPV6]:PORT, got \"%s\"",
                       addr);
  struct addrinfo hints, *res = NULL;
  memset(&hints, 0, sizeof hints);
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_ADDRCONFIG | AI_NUMERICSERV;
  int gai = getaddrinfo(host, port, &hints, &res);
  if (gai != 0)
    return sw_diag_set(d, SW_ENOTFOUND, "cannot resolve %s: %s", host, gai_strerror(gai));
  int fd = -1, last = 0;
  for (struct addrinfo *ai = res; ai != NULL && fd < 0; ai = ai->ai_next) {
    int s = socket(ai->ai_family, ai->ai_socktype | SOCK_CLOEXEC, ai->ai_protocol);
    if (s < 0) {
      last = errno;
      continue;
    }
    int fl = fcntl(s, F_GETFL);
    int r = fl < 0 ? -1 : fcntl(s, F_SETFL, fl | O_NONBLOCK);
    if (r == 0 && connect(s, ai->ai_addr, ai->ai_addrlen) != 0) {
      if (errno != EINPROGRESS) {
        r = -1;
      } else {
        struct pollfd pfd = { s, POLLOUT, 0 };
        int pr;
        do
          pr = poll(&pfd, 1, timeout_ms);
        while (pr < 0 && errno == EINTR);
        int soerr = 0;
        socklen_t sl = sizeof soerr;
        if (pr == 0) {
          errno = ETIMEDOUT;
          r = -1;
        } else if (pr < 0 || getsockopt(s, SOL_SOCKET, SO_ERROR, &soerr, &sl) != 0) {
          r = -1;
        } else if (soerr != 0) {
          errno = soerr;
          r = -1;
        }
      }
    }
    if (r == 0)
      r = fcntl(s, F_SETFL, fl);
    if (r != 0) {
      last = errno;
      close(s);
      continue;
    }
    fd = s;
  }
  freeaddrinfo(res);
  if (fd < 0)
    return sw_diag_set(d, SW_EIO, "cannot connect to %s: %s", addr,
                       last ? strerror(last) : "no address");
  int one = 1;
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  setsockopt(fd, SOL_SOCKET, SO_KEEPALIVE, &one, sizeof one);
  /* A coordinator that stops reading must not block this worker forever. */
  struct timeval tv = { SW_WORKER_SEND_TIMEOUT_S, 0 };
  setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  return fd;
}

/* Whether fd's peer is this machine (127.0.0.0/8, ::1, or ::ffff:127.x). */
static int
sw__loopback(int fd)
{
  struct sockaddr_storage ss;
  socklen_t sl = sizeof ss;
  if (getpeername(fd, (struct sockaddr *)&ss, &sl) != 0)
    return 0;
  if (ss.ss_family == AF_INET)
    return (ntohl(((struct sockaddr_in *)&ss)->sin_addr.s_addr) >> 24) == 127;
  if (ss.ss_family == AF_INET6) {
    const struct in6_addr *a = &((struct sockaddr_in6 *)&ss)->sin6_addr;
    return IN6_IS_ADDR_LOOPBACK(a) || (IN6_IS_ADDR_V4MAPPED(a) && a->s6_addr[12] == 127);
  }
  return 0;
}

/* Writes all of b, looping on partial writes. */
static int
sw__write_all(int fd, const sw_msgbuf *b, sw_diag *d)
{
  size_t off = 0;
  while (off < b->n) {
    ssize_t w = send(fd, b->p + off, b->n - off, MSG_NOSIGNAL);
    if (w < 0 && errno == EINTR)
      continue;
    if (w < 0)
      return sw_diag_set(d, SW_EIO, "writing to the coordinator: %s",
                         errno == EAGAIN || errno == EWOULDBLOCK ? "timed out" : strerror(errno));
    off += (size_t)w;
  }
  return 0;
}

/* Appends an ERROR carrying code and the diagnostic, made printable. */
static int
sw__encode_error(sw_msgbuf *b, uint32_t id, int code, const char *text, sw_diag *d)
{
  sw_msg_error e;
  memset(&e, 0, sizeof e);
  e.code = code;
  size_t n = 0;
  for (; text[n] != '\0' && n < SW_PROTO_TEXT_MAX; n++) {
    unsigned char c = (unsigned char)text[n];
    e.text[n] = c >= 0x20 && c <= 0x7e ? (char)c : '?';
  }
  e.text[n] = '\0';
  return sw_proto_encode_error(b, id, &e, d);
}

typedef struct sw_worker {
  sw_worker_opts o;
  int fd;
  char secret[SW_AUTH_SECRET_MAX + 1];
  int secret_len;
  sw_wengine *engine;
  sw_peers *peers;     /* NULL until authenticated, or when it cannot listen */
  sw_msgbuf peer_msg;
  sw_proto_conn conn;
  uint8_t nonce[SW_PROTO_NONCE_SIZE];        /* ours, sent in HELLO */
  uint8_t coord_nonce[SW_PROTO_NONCE_SIZE];  /* the coordinator's, from CHALLENGE */
  sw_proto_stream stream;
  sw_msgbuf out;
  uint8_t *rbuf;
  /* Heartbeats come from a thread (sw__hb_main), so that they go on while
   * this one renders a FRAME or inflates ROWS: the coordinator's silence
   * rule holds for a busy worker too.  hb_lock guards the fields below it
   * up to last_rx; wlock serialises writes to fd. */
  pthread_mutex_t hb_lock, wlock;
  pthread_cond_t hb_cond;
  pthread_t hb_thread;
  int hb_started;
  int hb_on;           /* authenticated: heartbeats go */
  int hb_stop;
  int timed_out;       /* the peer timeout shut the socket down */
  int rx_queued;       /* bytes unread in fd at the thread's last look */
  double peer_time;    /* the coordinator's last heartbeat time, for the echo */
  double next_hb;      /* when the next heartbeat is due */
  double last_rx;      /* when the last byte arrived */
  double deadline;     /* the handshake's end */
  int done;            /* set with the exit status once the conversation is over */
  int status;
} sw_worker;

static void
sw__finish(sw_worker *w, int status)
{
  w->done = 1;
  w->status = status;
}

/* Sends what is in w->out after checking it against the conversation. */
static int
sw__flush(sw_worker *w, sw_diag *d)
{
  int err = sw_proto_conn_sending_all(&w->conn, &w->out, d);
  if (!err) {
    pthread_mutex_lock(&w->wlock);
    err = sw__write_all(w->fd, &w->out, d);
    pthread_mutex_unlock(&w->wlock);
  }
  sw_msgbuf_clear(&w->out);
  return err;
}

/* One HEARTBEAT, from the heartbeat thread.  It never blocks on a full
 * socket: when our own writes hold the socket, or its buffer is full (the
 * coordinator does not read), this one is skipped; the bytes on their way
 * say we are alive as well as it would. */
static void
sw__hb_send(sw_worker *w, double echo)
{
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  sw_msg_heartbeat hb = { sw_now_ms(), echo };
  sw_diag d = { "" };
  if (sw_proto_encode_heartbeat(&b, 0, &hb, &d) == 0 && pthread_mutex_trylock(&w->wlock) == 0) {
    size_t off = 0;
    int tries = 0;
    while (off < b.n && tries < 50) {
      ssize_t n = send(w->fd, b.p + off, b.n - off, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n > 0) {
        off += (size_t)n;
      } else if (n < 0 && errno != EINTR && errno != EAGAIN && errno != EWOULDBLOCK) {
        break;
      } else if (off == 0 && n < 0 && errno != EINTR) {
        break;   /* nothing written: skip this one */
      } else {
        /* Part of it went: the rest must follow (framing), briefly. */
        struct pollfd p = { w->fd, POLLOUT, 0 };
        (void)poll(&p, 1, 20);
        tries++;
      }
    }
    if (off > 0 && off < b.n)
      shutdown(w->fd, SHUT_RDWR);   /* a torn message: the stream is lost */
    pthread_mutex_unlock(&w->wlock);
  }
  sw_msgbuf_free(&b);
}

/* The heartbeat thread: a HEARTBEAT every heartbeat_ms once authenticated,
 * whatever the main thread does; and the peer timeout: after
 * peer_timeout_ms without a byte from the coordinator the socket is shut
 * down, which ends a render's write or read at once and the worker exits 1. */
static void *
sw__hb_main(void *arg)
{
  sw_worker *w = arg;
  pthread_mutex_lock(&w->hb_lock);
  while (!w->hb_stop) {
    double now = sw_now_ms(), until = now + 1000.0;
    if (w->hb_on) {
      if (w->o.peer_timeout_ms > 0 && !w->timed_out) {
        /* Bytes that arrived while this thread renders count too: more of
         * them unread than at the last look. */
        int q = 0;
        if (ioctl(w->fd, FIONREAD, &q) == 0) {
          if (q > w->rx_queued)
            w->last_rx = now;
          w->rx_queued = q;
        }
        double limit = w->last_rx + w->o.peer_timeout_ms;
        if (now >= limit) {
          w->timed_out = 1;
          sw__err("nothing from the coordinator for %d ms; giving up", w->o.peer_timeout_ms);
          shutdown(w->fd, SHUT_RDWR);
        } else if (limit < until) {
          until = limit;
        }
      }
      if (now >= w->next_hb && !w->timed_out) {
        double echo = w->peer_time;
        w->next_hb = now + w->o.heartbeat_ms;
        pthread_mutex_unlock(&w->hb_lock);
        sw__hb_send(w, echo);
        pthread_mutex_lock(&w->hb_lock);
        continue;
      }
      if (w->next_hb < until)
        until = w->next_hb;
    }
    double wait = until - now;
    if (wait < 1.0)
      wait = 1.0;
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    long long ns = (long long)ts.tv_nsec + (long long)(wait * 1e6);
    ts.tv_sec += (time_t)(ns / 1000000000LL);
    ts.tv_nsec = (long)(ns % 1000000000LL);
    pthread_cond_timedwait(&w->hb_cond, &w->hb_lock, &ts);
  }
  pthread_mutex_unlock(&w->hb_lock);
  return NULL;
}

/* Hands the engine's messages for other workers to the peer connections.
 * One that cannot go is the coordinator's to hear (ERROR SW_EPEER for the
 * frame): it then composites that frame itself. */
static int
sw__send_peer_msgs(sw_worker *w, uint32_t frame, sw_diag *d)
{
  uint32_t dest;
  while (sw_wengine_peer_take(w->engine, &dest, &w->peer_msg)) {
    sw_diag pd = { "" };
    int err = w->peers != NULL ? sw_peers_send(w->peers, dest, &w->peer_msg, &pd)
                               : sw_diag_set(&pd, SW_EPEER, "no peer listener");
    sw_msgbuf_clear(&w->peer_msg);
    if (err) {
      sw__err("frame %u: %s", (unsigned)frame, pd.msg);
      if ((err = sw__encode_error(&w->out, frame, SW_EPEER, pd.msg, d)) != 0)
        return err;
    }
  }
  return 0;
}

/* A half of a binary swap (or a heartbeat) from another worker. */
static int
sw__on_peer_msg(void *arg, uint32_t from, sw_msg *m, sw_diag *d)
{
  sw_worker *w = arg;
  if (m->h.type != SW_MSG_STRIP)
    return 0;
  int err = sw_wengine_handle_peer(w->engine, from, m, &w->out, d);
  if (err)
    return err;   /* closes that peer's connection */
  sw_diag cd = { "" };
  if (sw__send_peer_msgs(w, m->h.id, &cd) != 0 || (w->out.n > 0 && sw__flush(w, &cd) != 0)) {
    sw__err("%s", cd.msg);
    sw__finish(w, SW_EXIT_FAIL);
  }
  return 0;
}

/* One decoded message from the coordinator (the stream has already checked
 * that it may come now).  Fails only when the connection must close. */
static int
sw__on_message(sw_worker *w, sw_msg *m, sw_diag *d)
{
  int err = 0;
  switch ((sw_msg_type)m->h.type) {
  case SW_MSG_CHALLENGE: {
    sw_msg_auth a;
    /* The secret stays (locked in memory, wiped at exit): the other
     * workers ask for it too, on peer connections. */
    memcpy(w->coord_nonce, m->u.challenge.nonce, sizeof w->coord_nonce);
    err = sw_auth_proof(a.mac, w->secret, (size_t)w->secret_len, SW_AUTH_WORKER, w->nonce,
                        w->coord_nonce);
    if (err)
      return sw_diag_set(d, err, "computing the answer to the challenge failed");
    if ((err = sw_proto_encode_auth(&w->out, 0, &a, d)) != 0)
      return err;
    sw__info("challenged; answering");
    return sw__flush(w, d);
  }
  case SW_MSG_AUTH_OK: {
    /* The coordinator proves the secret too, or gets nothing of ours: a
     * stranger at the coordinator's address must not hand us a scene. */
    if (sw_auth_check(m->u.auth.mac, w->secret, (size_t)w->secret_len, SW_AUTH_COORDINATOR,
                      w->nonce, w->coord_nonce) != 0) {
      sw__err("the coordinator's AUTH_OK does not prove the secret: refusing it");
      sw__finish(w, SW_EXIT_FAIL);
      return SW_EAUTH;
    }
    sw__info("authenticated");
    pthread_mutex_lock(&w->hb_lock);
    w->hb_on = 1;
    w->next_hb = sw_now_ms() + w->o.heartbeat_ms;
    pthread_cond_signal(&w->hb_cond);
    pthread_mutex_unlock(&w->hb_lock);
    /* A peer listener for m1's binary swap.  Without one this worker just
     * never says where it listens, and the coordinator composites m1 itself. */
    sw_diag pd = { "" };
    if (sw_peers_create(&w->peers, w->fd, w->secret, (size_t)w->secret_len, SW_WORKER_CONN_CAP,
                        sw__err, sw__info, &pd) != 0) {
      sw__err("no peer listener (m1 will not swap with this worker): %s", pd.msg);
      return 0;
    }
    sw_msg_peer_port pp = { sw_peers_port(w->peers) };
    sw__info("listening for other workers on port %u", (unsigned)pp.port);
    if ((err = sw_proto_encode_peer_port(&w->out, 0, &pp, d)) != 0)
      return err;
    return sw__flush(w, d);
  }
  case SW_MSG_PEERS:
    if (w->peers != NULL && sw_peers_set_table(w->peers, &m->u.peers, d) != 0)
      return SW_ENOMEM;
    break;
  case SW_MSG_AUTH_FAIL:
    sw__err("the coordinator refused the secret (AUTH_FAIL): check that both sides were "
            "given the same secret");
    sw__finish(w, SW_EXIT_FAIL);
    return 0;
  case SW_MSG_BYE:
    sw__info("the coordinator said BYE");
    sw__finish(w, SW_EXIT_OK);
    return 0;
  case SW_MSG_ERROR:
    sw__err("the coordinator reports error %d: %s", (int)m->u.error.code, m->u.error.text);
    if (w->conn.state == SW_PS_CLOSED)   /* an error before authentication ends it */
      sw__finish(w, SW_EXIT_FAIL);
    return 0;
  case SW_MSG_HEARTBEAT:
    pthread_mutex_lock(&w->hb_lock);
    w->peer_time = m->u.heartbeat.time_ms;
    pthread_mutex_unlock(&w->hb_lock);
    break;
  case SW_MSG_SCENE:
  case SW_MSG_ROWS:
  case SW_MSG_DROP_ROWS:
  case SW_MSG_FRAME:
  case SW_MSG_CALIBRATE:
    break;
  default:
    /* sw_proto_conn_expect lets nothing else through from a coordinator. */
    return sw_diag_set(d, SW_EPROTO, "unexpected %s", sw_wire_type_name(m->h.type));
  }
  double t0 = sw_now_ms();
  sw_diag ed = { "" };
  int herr = sw_wengine_handle(w->engine, m, &w->out, &ed);
  if (m->h.type != SW_MSG_HEARTBEAT)
    sw__info("%s %u handled in %.1f ms%s%s", sw_wire_type_name(m->h.type), (unsigned)m->h.id,
             sw_now_ms() - t0, herr ? ": " : "", herr ? ed.msg : "");
  if (herr) {
    /* The engine's errors are the coordinator's to hear; the connection
     * stays up.  Replies already appended (complete messages) go too. */
    sw__err("%s %u failed: %s", sw_wire_type_name(m->h.type), (unsigned)m->h.id, ed.msg);
    if ((err = sw__encode_error(&w->out, m->h.id, herr, ed.msg, d)) != 0)
      return err;
  }
  if ((err = sw__send_peer_msgs(w, m->h.id, d)) != 0)
    return err;
  return w->out.n > 0 ? sw__flush(w, d) : 0;
}

/* Feeds n received bytes through the stream; every complete message is
 * decoded and handled.  Fails when the connection must close. */
static int
sw__on_stream_msg(void *arg, sw_msg *m, sw_diag *d)
{
  sw_worker *w = arg;
  int err = sw__on_message(w, m, d);
  return err ? err : w->done;
}

static int
sw__on_bytes(sw_worker *w, const uint8_t *p, size_t n, sw_diag *d)
{
  if (w->done)
    return 0;
  return sw_proto_stream_feed_all(&w->stream, p, n, sw__on_stream_msg, w, d);
}

/* The conversation, until it ends; returns the exit status. */
static int
sw__run(sw_worker *w)
{
  sw_diag d = { "" };
  int err;
  sw_msg_hello hello;
  memset(&hello, 0, sizeof hello);
  hello.version = SW_PROTO_VERSION;
  snprintf(hello.name, sizeof hello.name, "%s", w->o.name);
  long cores = sysconf(_SC_NPROCESSORS_ONLN);
  if (cores < 1)
    cores = 1;
  if (cores > 65535)
    cores = 65535;
  hello.cores = (uint16_t)cores;
  hello.threads = (uint16_t)(w->o.threads > 0 ? w->o.threads : cores);
  hello.slow = w->o.slow;
  if (sw_auth_nonce(w->nonce) != 0) {
    sw__err("no random nonce for the handshake");
    return SW_EXIT_FAIL;
  }
  memcpy(hello.nonce, w->nonce, sizeof hello.nonce);
  if ((err = sw_proto_encode_hello(&w->out, 0, &hello, &d)) != 0 || (err = sw__flush(w, &d)) != 0) {
    sw__err("sending HELLO: %s", d.msg);
    return SW_EXIT_FAIL;
  }
  sw__info("connected to %s; %ld cores, %d threads%s", w->o.connect, cores, (int)hello.threads,
           w->o.slow > 1.0 ? " (slowed for tests)" : "");
  w->last_rx = sw_now_ms();
  w->deadline = w->last_rx + SW_WORKER_HANDSHAKE_MS;
  if (pthread_create(&w->hb_thread, NULL, sw__hb_main, w) != 0) {
    sw__err("no heartbeat thread");
    return SW_EXIT_FAIL;
  }
  w->hb_started = 1;
  while (!w->done) {
    double now = sw_now_ms();
    int authed = sw_proto_conn_authenticated(&w->conn);
    /* Heartbeats and the peer timeout are the heartbeat thread's; this
     * loop wakes now and then to see whether it shut the socket down. */
    double until = authed ? now + 250.0 : w->deadline;
    if (!authed && now >= w->deadline) {
      sw__err("no AUTH_OK from the coordinator within %d ms", SW_WORKER_HANDSHAKE_MS);
      return SW_EXIT_FAIL;
    }
    pthread_mutex_lock(&w->hb_lock);
    int timed_out = w->timed_out;
    pthread_mutex_unlock(&w->hb_lock);
    if (timed_out)
      return SW_EXIT_FAIL;
    double wait = until - now;
    int timeout = wait < 0 ? 0 : wait > 60000 ? 60000 : (int)ceil(wait);
    struct pollfd pfd[1 + 1 + 2 * SW_PROTO_MAX_PEERS];
    pfd[0] = (struct pollfd){ w->fd, POLLIN, 0 };
    int npfd = 1;
    if (w->peers != NULL)
      npfd += sw_peers_pollfds(w->peers, pfd + 1, (int)(sizeof pfd / sizeof pfd[0]) - 1);
    int pr = poll(pfd, (nfds_t)npfd, timeout);
    if (pr < 0 && errno == EINTR)
      continue;
    if (pr < 0) {
      sw__err("poll: %s", strerror(errno));
      return SW_EXIT_FAIL;
    }
    if (w->peers != NULL && npfd > 1) {
      if (sw_peers_service(w->peers, pfd + 1, npfd - 1, sw__on_peer_msg, w, &d) != 0) {
        /* Halves that never reached a worker: this frame cannot swap. */
        sw_msgbuf_clear(&w->out);
        if (sw__encode_error(&w->out, 0, SW_EPEER, d.msg, &d) != 0 || sw__flush(w, &d) != 0) {
          sw__err("%s", d.msg);
          return SW_EXIT_FAIL;
        }
      }
      if (w->done)
        break;
    }
    if (pr == 0 || !(pfd[0].revents & (POLLIN | POLLERR | POLLHUP)))
      continue;
    ssize_t got = recv(w->fd, w->rbuf, SW_WORKER_READ_CHUNK, 0);
    if (got < 0 && (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK))
      continue;
    if (got <= 0) {
      pthread_mutex_lock(&w->hb_lock);
      timed_out = w->timed_out;
      pthread_mutex_unlock(&w->hb_lock);
      if (timed_out)
        return SW_EXIT_FAIL;   /* the heartbeat thread said why */
    }
    if (got < 0) {
      sw__err("reading from the coordinator: %s", strerror(errno));
      return authed ? SW_EXIT_OK : SW_EXIT_FAIL;
    }
    if (got == 0) {
      int partial = w->stream.hn > 0 && !w->stream.ready;
      if (!authed) {
        sw__err("the coordinator closed the connection during the handshake");
        return SW_EXIT_FAIL;
      }
      if (partial)
        sw__err("the coordinator closed the connection in the middle of a %s",
                w->stream.have_header ? sw_wire_type_name(w->stream.hdr.type) : "message header");
      else
        sw__info("the coordinator closed the connection");
      return SW_EXIT_OK;
    }
    pthread_mutex_lock(&w->hb_lock);
    w->last_rx = sw_now_ms();
    pthread_mutex_unlock(&w->hb_lock);
    if (sw__on_bytes(w, w->rbuf, (size_t)got, &d) != 0) {
      sw__err("closing the connection: %s", d.msg);
      /* Once authenticated, tell the coordinator why (best effort). */
      if (sw_proto_conn_authenticated(&w->conn)) {
        sw_diag ignore;
        sw_msgbuf_clear(&w->out);
        if (sw__encode_error(&w->out, 0, SW_EPROTO, d.msg, &ignore) == 0)
          (void)sw__write_all(w->fd, &w->out, &ignore);
      }
      return SW_EXIT_FAIL;
    }
  }
  return w->status;
}

int
main(int argc, char **argv)
{
  sw_worker w;
  memset(&w, 0, sizeof w);
  w.fd = -1;
  int status = sw__parse_args(&w.o, argc, argv);
  if (status >= 0)
    return status;
  sw__verbose = w.o.verbose;
  snprintf(sw__log_name, sizeof sw__log_name, "%s", w.o.name);
  /* Every send uses MSG_NOSIGNAL; this covers anything else. */
  signal(SIGPIPE, SIG_IGN);

  sw_diag d = { "" };
  status = SW_EXIT_FAIL;
  if (sw_auth_init(&d) != 0) {
    sw__err("%s", d.msg);
    return SW_EXIT_FAIL;
  }
  (void)sodium_mlock(w.secret, sizeof w.secret);   /* best effort: kept out of swap */
  w.secret_len = sw_auth_read_secret(stdin, w.secret, sizeof w.secret, &d);
  if (w.secret_len < 0) {
    sw__err("reading the shared secret from standard input: %s", d.msg);
    return SW_EXIT_FAIL;
  }
  pthread_mutex_init(&w.hb_lock, NULL);
  pthread_mutex_init(&w.wlock, NULL);
  pthread_cond_init(&w.hb_cond, NULL);
  sw_proto_conn_init(&w.conn, SW_ROLE_WORKER);
  sw_proto_stream_init(&w.stream, SW_WORKER_CONN_CAP, &w.conn);
  sw_msgbuf_init(&w.out);
  w.rbuf = malloc(SW_WORKER_READ_CHUNK);
  if (w.rbuf == NULL) {
    sw__err("out of memory");
    goto done;
  }
  /* No --threads: what the CPU quota and affinity allow, not every core
   * (under a one-core quota, more threads only stall in turn). */
  if (w.o.threads <= 0) {
    w.o.threads = sw_cpus_allowed(NULL);
    if (w.o.threads > 1024)
      w.o.threads = 1024;
  }
  if (sw_wengine_create(&w.engine, w.o.threads, w.o.slow, &d) != 0) {
    sw__err("%s", d.msg);
    goto done;
  }
  if ((w.fd = sw__connect(w.o.connect, SW_WORKER_CONNECT_MS, &d)) < 0) {
    sw__err("%s", d.msg);
    goto done;
  }
  sw_wengine_set_strip_level(w.engine, w.o.strip_level >= 0 ? w.o.strip_level
                                       : sw__loopback(w.fd) ? 0 : 1);
  status = sw__run(&w);
  if (w.hb_started) {
    pthread_mutex_lock(&w.hb_lock);
    w.hb_stop = 1;
    pthread_cond_signal(&w.hb_cond);
    pthread_mutex_unlock(&w.hb_lock);
    pthread_join(w.hb_thread, NULL);
  }
done:
  sodium_munlock(w.secret, sizeof w.secret);   /* wipes it too */
  if (w.fd >= 0)
    close(w.fd);
  sw_peers_free(w.peers);
  sw_wengine_free(w.engine);
  sw_proto_stream_destroy(&w.stream);
  sw_msgbuf_free(&w.out);
  sw_msgbuf_free(&w.peer_msg);
  free(w.rbuf);
  sw__info("exiting with status %d", status);
  return status;
}
