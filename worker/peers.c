/* peers.c: a worker's connections to the other workers (peers.h). */
#include "peers.h"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#include "sw_auth.h"
#include "sw_now.h"

#define SW__PEERS_MAX_CONNS (2 * SW_PROTO_MAX_PEERS)
#define SW__PEERS_READ_CHUNK (256 * 1024)
/* A connection that has not finished the handshake by then is closed, so
 * strangers cannot hold the connection slots. */
#define SW__PEERS_HANDSHAKE_MS 5000.0

typedef struct {
  int fd;
  int connecting;          /* a connect() in progress */
  int role;                /* SW_ROLE_PEER_CONNECT or SW_ROLE_PEER_ACCEPT */
  int have_id;
  uint32_t id;             /* the other worker */
  uint8_t nonce[SW_PROTO_NONCE_SIZE];   /* the one this end sent */
  uint8_t their_nonce[SW_PROTO_NONCE_SIZE];   /* the other end's */
  /* A PEER_HELLO that came before this worker knew its own id (its PEERS
   * may still be in the coordinator's socket): answered once it does. */
  int hello_waiting;
  sw_proto_conn pc;
  sw_proto_stream ps;
  sw_msgbuf out;           /* bytes to write; out_off already written */
  size_t out_off;
  sw_msgbuf pend;          /* messages waiting for the handshake */
  double opened;           /* sw_now_ms() when it was made */
  int dead;
} sw__pconn;

struct sw_peers {
  int lfd;
  uint16_t port;
  const char *secret;
  size_t secret_len;
  size_t cap;
  sw_peers_log_fn err, info;
  int have_self;
  uint32_t self;
  sw_peer_addr *table;
  uint32_t ntable;
  sw__pconn *c[SW__PEERS_MAX_CONNS];
  int nc;
  uint8_t *rbuf;
};

static int sw__challenge(sw_peers *p, sw__pconn *c, sw_diag *diag);

#define SW__LOG(fn, ...)      \
  do {                        \
    if ((fn) != NULL)         \
      (fn)(__VA_ARGS__);      \
  } while (0)

static int
sw__nonblock(int fd)
{
  int fl = fcntl(fd, F_GETFL);
  return fl < 0 ? -1 : fcntl(fd, F_SETFL, fl | O_NONBLOCK);
}

int
sw_peers_create(sw_peers **out, int coord_fd, const char *secret, size_t secret_len, size_t cap,
                sw_peers_log_fn err, sw_peers_log_fn info, sw_diag *diag)
{
  *out = NULL;
  struct sockaddr_storage ss;
  socklen_t sl = sizeof ss;
  if (getsockname(coord_fd, (struct sockaddr *)&ss, &sl) != 0)
    return sw_diag_set(diag, SW_EIO, "peers: getsockname: %s", strerror(errno));
  if (ss.ss_family == AF_INET)
    ((struct sockaddr_in *)&ss)->sin_port = 0;
  else if (ss.ss_family == AF_INET6)
    ((struct sockaddr_in6 *)&ss)->sin6_port = 0;
  else
    return sw_diag_set(diag, SW_EUNSUPPORTED, "peers: address family %d", (int)ss.ss_family);
  sw_peers *p = calloc(1, sizeof *p);
  if (p == NULL || (p->rbuf = malloc(SW__PEERS_READ_CHUNK)) == NULL) {
    free(p);
    return sw_diag_set(diag, SW_ENOMEM, "peers: out of memory");
  }
  p->lfd = socket(ss.ss_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
  int one = 1;
  if (p->lfd < 0 || setsockopt(p->lfd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one) != 0 ||
      bind(p->lfd, (struct sockaddr *)&ss, sl) != 0 || listen(p->lfd, 64) != 0 ||
      sw__nonblock(p->lfd) != 0) {
    int e = errno;
    if (p->lfd >= 0)
      close(p->lfd);
    free(p->rbuf);
    free(p);
    return sw_diag_set(diag, SW_EIO, "peers: cannot listen: %s", strerror(e));
  }
  sl = sizeof ss;
  getsockname(p->lfd, (struct sockaddr *)&ss, &sl);
  p->port = ntohs(ss.ss_family == AF_INET ? ((struct sockaddr_in *)&ss)->sin_port
                                          : ((struct sockaddr_in6 *)&ss)->sin6_port);
  p->secret = secret;
  p->secret_len = secret_len;
  p->cap = cap;
  p->err = err;
  p->info = info;
  *out = p;
  return 0;
}

static void
sw__pconn_free(sw__pconn *c)
{
  if (c->fd >= 0)
    close(c->fd);
  sw_proto_stream_destroy(&c->ps);
  sw_msgbuf_free(&c->out);
  sw_msgbuf_free(&c->pend);
  free(c);
}

void
sw_peers_free(sw_peers *p)
{
  if (p == NULL)
    return;
  for (int i = 0; i < p->nc; i++)
    sw__pconn_free(p->c[i]);
  if (p->lfd >= 0)
    close(p->lfd);
  free(p->table);
  free(p->rbuf);
  free(p);
}

uint16_t
sw_peers_port(const sw_peers *p)
{
  return p->port;
}

int
sw_peers_set_table(sw_peers *p, const sw_msg_peers *m, sw_diag *diag)
{
  sw_peer_addr *t = NULL;
  if (m->n > 0 && (t = malloc(m->n * sizeof *t)) == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "peers: out of memory");
  if (m->n > 0)
    memcpy(t, m->peers, m->n * sizeof *t);
  free(p->table);
  p->table = t;
  p->ntable = m->n;
  p->self = m->self;
  p->have_self = 1;
  for (int i = 0; i < p->nc; i++) {
    sw__pconn *c = p->c[i];
    if (c->hello_waiting) {
      c->hello_waiting = 0;
      sw_diag d = { "" };
      if (sw__challenge(p, c, &d) != 0) {
        SW__LOG(p->err, "closing a peer connection: %s", d.msg);
        c->dead = 1;
      }
    }
  }
  return 0;
}

static sw__pconn *
sw__pconn_new(sw_peers *p, int fd, int role)
{
  if (p->nc == SW__PEERS_MAX_CONNS)
    return NULL;
  sw__pconn *c = calloc(1, sizeof *c);
  if (c == NULL)
    return NULL;
  c->fd = fd;
  c->role = role;
  c->opened = sw_now_ms();
  sw_proto_conn_init(&c->pc, role);
  sw_proto_stream_init(&c->ps, p->cap, &c->pc);
  sw_msgbuf_init(&c->out);
  sw_msgbuf_init(&c->pend);
  p->c[p->nc++] = c;
  return c;
}

/* Appends the complete messages of b to c's output after checking each
 * against the conversation. */
static int
sw__queue(sw__pconn *c, const sw_msgbuf *b, sw_diag *diag)
{
  int err = sw_proto_conn_sending_all(&c->pc, b, diag);
  if (err)
    return err;
  if (sw_msgbuf_reserve(&c->out, b->n) != 0)
    return sw_diag_set(diag, SW_ENOMEM, "peers: out of memory");
  memcpy(c->out.p + c->out.n, b->p, b->n);
  c->out.n += b->n;
  return 0;
}

/* The acceptor's answer to a PEER_HELLO: its id and a fresh nonce, and no
 * proof (that comes only after the connector's has verified). */
static int
sw__challenge(sw_peers *p, sw__pconn *c, sw_diag *diag)
{
  sw_msg_peer_hello ch;
  ch.id = p->self;
  if (sw_auth_nonce(c->nonce) != 0)
    return sw_diag_set(diag, SW_EIO, "peers: no random nonce");
  memcpy(ch.nonce, c->nonce, sizeof ch.nonce);
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  int err = sw_proto_encode_peer_challenge(&b, 0, &ch, diag);
  if (!err)
    err = sw__queue(c, &b, diag);
  sw_msgbuf_free(&b);
  return err;
}

/* The nonces of c as (connector's, acceptor's). */
static void
sw__nonces(const sw__pconn *c, const uint8_t **connector, const uint8_t **acceptor)
{
  int conn = c->role == SW_ROLE_PEER_CONNECT;
  *connector = conn ? c->nonce : c->their_nonce;
  *acceptor = conn ? c->their_nonce : c->nonce;
}

/* This end's PEER_AUTH, in its own role. */
static int
sw__prove(sw_peers *p, sw__pconn *c, sw_diag *diag)
{
  sw_msg_peer_auth a;
  a.id = p->self;
  const uint8_t *cn, *an;
  sw__nonces(c, &cn, &an);
  sw_auth_role role =
      c->role == SW_ROLE_PEER_CONNECT ? SW_AUTH_PEER_CONNECTOR : SW_AUTH_PEER_ACCEPTOR;
  if (sw_auth_proof(a.mac, p->secret, p->secret_len, role, cn, an) != 0)
    return sw_diag_set(diag, SW_EAUTH, "peers: computing the proof failed");
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  int err = sw_proto_encode_peer_auth(&b, 0, &a, diag);
  if (!err)
    err = sw__queue(c, &b, diag);
  sw_msgbuf_free(&b);
  return err;
}

/* The other end's PEER_AUTH: its id as before, and the proof of the role
 * opposite to ours. */
static int
sw__check_proof(const sw_peers *p, const sw__pconn *c, const sw_msg_peer_auth *a)
{
  const uint8_t *cn, *an;
  sw__nonces(c, &cn, &an);
  sw_auth_role role =
      c->role == SW_ROLE_PEER_CONNECT ? SW_AUTH_PEER_ACCEPTOR : SW_AUTH_PEER_CONNECTOR;
  return a->id == c->id && sw_auth_check(a->mac, p->secret, p->secret_len, role, cn, an) == 0;
}

static sw__pconn *
sw__connect(sw_peers *p, uint32_t dest, sw_diag *diag)
{
  const sw_peer_addr *a = NULL;
  for (uint32_t i = 0; i < p->ntable; i++)
    if (p->table[i].id == dest)
      a = &p->table[i];
  if (a == NULL || !p->have_self) {
    sw_diag_set(diag, SW_EPEER, "peers: worker %u is not in the table", (unsigned)dest);
    return NULL;
  }
  struct addrinfo hints, *res = NULL;
  memset(&hints, 0, sizeof hints);
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_NUMERICHOST | AI_NUMERICSERV;
  char port[8];
  snprintf(port, sizeof port, "%u", (unsigned)a->port);
  int gai = getaddrinfo(a->host, port, &hints, &res);
  if (gai != 0) {
    sw_diag_set(diag, SW_EPEER, "peers: worker %u at %s: %s", (unsigned)dest, a->host,
                gai_strerror(gai));
    return NULL;
  }
  int fd = socket(res->ai_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
  int r = fd < 0 ? -1 : sw__nonblock(fd);
  if (r == 0 && connect(fd, res->ai_addr, res->ai_addrlen) != 0 && errno != EINPROGRESS)
    r = -1;
  freeaddrinfo(res);
  sw__pconn *c = NULL;
  if (r != 0 || (c = sw__pconn_new(p, fd, SW_ROLE_PEER_CONNECT)) == NULL) {
    sw_diag_set(diag, SW_EPEER, "peers: cannot connect to worker %u at %s:%u: %s",
                (unsigned)dest, a->host, (unsigned)a->port, r != 0 ? strerror(errno) : "no room");
    if (fd >= 0)
      close(fd);
    return NULL;
  }
  int one = 1;
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  c->connecting = 1;
  c->have_id = 1;
  c->id = dest;
  sw_msg_peer_hello h;
  h.id = p->self;
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  int err = sw_auth_nonce(c->nonce) != 0 ? sw_diag_set(diag, SW_EPEER, "peers: no nonce") : 0;
  memcpy(h.nonce, c->nonce, sizeof h.nonce);
  if (!err)
    err = sw_proto_encode_peer_hello(&b, 0, &h, diag);
  if (!err)
    err = sw__queue(c, &b, diag);
  sw_msgbuf_free(&b);
  if (err) {
    c->dead = 1;
    return NULL;
  }
  SW__LOG(p->info, "connecting to worker %u at %s:%u", (unsigned)dest, a->host,
          (unsigned)a->port);
  return c;
}

int
sw_peers_send(sw_peers *p, uint32_t dest, sw_msgbuf *msg, sw_diag *diag)
{
  sw__pconn *c = NULL;
  for (int i = 0; i < p->nc; i++) {
    sw__pconn *k = p->c[i];
    if (k->dead || !k->have_id || k->id != dest)
      continue;
    if (c == NULL || (sw_proto_conn_authenticated(&k->pc) && !sw_proto_conn_authenticated(&c->pc)))
      c = k;
  }
  if (c == NULL && (c = sw__connect(p, dest, diag)) == NULL) {
    sw_msgbuf_clear(msg);
    return SW_EPEER;
  }
  int err;
  if (sw_proto_conn_authenticated(&c->pc)) {
    err = sw__queue(c, msg, diag);
  } else {
    err = sw_msgbuf_reserve(&c->pend, msg->n);
    if (!err) {
      memcpy(c->pend.p + c->pend.n, msg->p, msg->n);
      c->pend.n += msg->n;
    }
  }
  sw_msgbuf_clear(msg);
  return err;
}

int
sw_peers_pollfds(const sw_peers *p, struct pollfd *fds, int cap)
{
  int n = 0;
  if (n < cap)
    fds[n++] = (struct pollfd){ p->lfd, POLLIN, 0 };
  for (int i = 0; i < p->nc && n < cap; i++) {
    const sw__pconn *c = p->c[i];
    short ev = POLLIN;
    if (c->connecting || c->out.n > c->out_off)
      ev |= POLLOUT;
    fds[n++] = (struct pollfd){ c->fd, ev, 0 };
  }
  return n;
}

/* The handshake is over: what waited for it goes out. */
static int
sw__flush_pending(sw__pconn *c, sw_diag *diag)
{
  if (c->pend.n == 0)
    return 0;
  int err = sw__queue(c, &c->pend, diag);
  sw_msgbuf_clear(&c->pend);
  return err;
}

/* One message from c's peer. */
static int
sw__on_msg(sw_peers *p, sw__pconn *c, sw_msg *m, sw_peers_msg_fn on_msg, void *arg,
           sw_diag *diag)
{
  switch (m->h.type) {
  case SW_MSG_PEER_HELLO:   /* this end accepted */
    c->have_id = 1;
    c->id = m->u.peer_hello.id;
    memcpy(c->their_nonce, m->u.peer_hello.nonce, sizeof c->their_nonce);
    if (!p->have_self) {
      c->hello_waiting = 1;
      return 0;
    }
    return sw__challenge(p, c, diag);
  case SW_MSG_PEER_CHALLENGE:   /* this end connected: prove ourselves first */
    if (m->u.peer_hello.id != c->id)
      return sw_diag_set(diag, SW_EAUTH, "peers: worker %u answered as %u", (unsigned)c->id,
                         (unsigned)m->u.peer_hello.id);
    memcpy(c->their_nonce, m->u.peer_hello.nonce, sizeof c->their_nonce);
    return sw__prove(p, c, diag);
  case SW_MSG_PEER_AUTH: {
    if (!sw__check_proof(p, c, &m->u.peer_auth))
      return sw_diag_set(diag, SW_EAUTH, "peers: %s worker %u failed the secret",
                         c->role == SW_ROLE_PEER_CONNECT ? "the accepting" : "a connecting",
                         (unsigned)c->id);
    /* The acceptor proves itself only now, to a peer that has. */
    int err = c->role == SW_ROLE_PEER_ACCEPT ? sw__prove(p, c, diag) : 0;
    if (!err)
      err = sw__flush_pending(c, diag);
    if (!err)
      SW__LOG(p->info, "peer connection %s worker %u authenticated",
              c->role == SW_ROLE_PEER_CONNECT ? "to" : "from", (unsigned)c->id);
    return err;
  }
  case SW_MSG_ERROR:
    SW__LOG(p->err, "worker %u reports error %d: %s", (unsigned)c->id, (int)m->u.error.code,
            m->u.error.text);
    return 0;
  case SW_MSG_BYE:
    c->dead = 1;
    return 0;
  default:
    return on_msg(arg, c->id, m, diag);
  }
}

typedef struct sw__read_ctx {
  sw_peers *p;
  sw__pconn *c;
  sw_peers_msg_fn on_msg;
  void *arg;
} sw__read_ctx;

static int
sw__on_stream_msg(void *arg, sw_msg *m, sw_diag *diag)
{
  sw__read_ctx *rc = arg;
  int err = sw__on_msg(rc->p, rc->c, m, rc->on_msg, rc->arg, diag);
  return err ? err : rc->c->dead;
}

static int
sw__read(sw_peers *p, sw__pconn *c, sw_peers_msg_fn on_msg, void *arg, sw_diag *diag)
{
  for (;;) {
    ssize_t got = recv(c->fd, p->rbuf, SW__PEERS_READ_CHUNK, 0);
    if (got < 0 && errno == EINTR)
      continue;
    if (got < 0 && (errno == EAGAIN || errno == EWOULDBLOCK))
      return 0;
    if (got <= 0)
      return sw_diag_set(diag, SW_EIO, "peers: connection %s worker %u %s",
                         c->role == SW_ROLE_PEER_CONNECT ? "to" : "from", (unsigned)c->id,
                         got == 0 ? "closed" : strerror(errno));
    if (!c->dead) {
      sw__read_ctx rc = { p, c, on_msg, arg };
      int err = sw_proto_stream_feed_all(&c->ps, p->rbuf, (size_t)got, sw__on_stream_msg, &rc,
                                         diag);
      if (err)
        return err;
    }
    if ((size_t)got < SW__PEERS_READ_CHUNK)
      return 0;
  }
}

static int
sw__write(sw__pconn *c, sw_diag *diag)
{
  if (c->connecting) {
    int soerr = 0;
    socklen_t sl = sizeof soerr;
    if (getsockopt(c->fd, SOL_SOCKET, SO_ERROR, &soerr, &sl) != 0 || soerr != 0)
      return sw_diag_set(diag, SW_EPEER, "peers: cannot connect to worker %u: %s",
                         (unsigned)c->id, strerror(soerr ? soerr : errno));
    c->connecting = 0;
  }
  while (c->out.n > c->out_off) {
    ssize_t w = send(c->fd, c->out.p + c->out_off, c->out.n - c->out_off, MSG_NOSIGNAL);
    if (w < 0 && errno == EINTR)
      continue;
    if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK))
      return 0;
    if (w < 0)
      return sw_diag_set(diag, SW_EPEER, "peers: writing to worker %u: %s", (unsigned)c->id,
                         strerror(errno));
    c->out_off += (size_t)w;
  }
  sw_msgbuf_clear(&c->out);
  c->out_off = 0;
  return 0;
}

int
sw_peers_service(sw_peers *p, const struct pollfd *fds, int n, sw_peers_msg_fn on_msg,
                 void *arg, sw_diag *diag)
{
  int result = 0;
  /* Descriptors in the order sw_peers_pollfds gave them: the listener,
   * then the connections as they were (new ones are served next time). */
  int nc = p->nc;
  for (int i = 1; i < n && i - 1 < nc; i++) {
    sw__pconn *c = p->c[i - 1];
    if (c->dead || c->fd != fds[i].fd || fds[i].revents == 0)
      continue;
    sw_diag d = { "" };
    int err = 0;
    if (fds[i].revents & (POLLOUT | POLLERR | POLLHUP))
      err = sw__write(c, &d);
    if (!err && (fds[i].revents & (POLLIN | POLLERR | POLLHUP)) && !c->connecting)
      err = sw__read(p, c, on_msg, arg, &d);
    if (!err && !c->dead)
      err = sw__write(c, &d);   /* answers the reads queued */
    if (err) {
      /* Messages for it that never went: its frame cannot swap.  A peer
       * that just went (its run ended, it was stopped) is only news. */
      if (c->pend.n > 0 || c->out.n > c->out_off) {
        SW__LOG(p->err, "closing a peer connection: %s", d.msg);
        result = sw_diag_set(diag, SW_EPEER, "%s", d.msg);
      } else if (err == SW_EIO) {
        SW__LOG(p->info, "closing a peer connection: %s", d.msg);
      } else {
        SW__LOG(p->err, "closing a peer connection: %s", d.msg);
      }
      c->dead = 1;
    }
  }
  if (n > 0 && fds[0].fd == p->lfd && (fds[0].revents & POLLIN)) {
    for (;;) {
      int fd = accept(p->lfd, NULL, NULL);
      if (fd < 0)
        break;
      int one = 1;
      setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      if (fcntl(fd, F_SETFD, FD_CLOEXEC) != 0 || sw__nonblock(fd) != 0 ||
          sw__pconn_new(p, fd, SW_ROLE_PEER_ACCEPT) == NULL) {
        SW__LOG(p->err, "refusing a peer connection (no room)");
        close(fd);
      }
    }
  }
  /* Handshakes that take too long end. */
  double now = sw_now_ms();
  for (int i = 0; i < p->nc; i++) {
    sw__pconn *c = p->c[i];
    if (!c->dead && !sw_proto_conn_authenticated(&c->pc) &&
        now - c->opened > SW__PEERS_HANDSHAKE_MS) {
      SW__LOG(p->err, "closing a peer connection %s worker %u: no handshake within %.0f ms",
              c->role == SW_ROLE_PEER_CONNECT ? "to" : "from", (unsigned)c->id,
              SW__PEERS_HANDSHAKE_MS);
      if (c->pend.n > 0)
        result = sw_diag_set(diag, SW_EPEER, "peers: worker %u did not finish the handshake",
                             (unsigned)c->id);
      c->dead = 1;
    }
  }
  /* Closed connections go. */
  int k = 0;
  for (int i = 0; i < p->nc; i++) {
    if (p->c[i]->dead)
      sw__pconn_free(p->c[i]);
    else
      p->c[k++] = p->c[i];
  }
  p->nc = k;
  return result;
}
