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
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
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
#include "worker.h"

static void
sw__finish(sw_worker *w, int status)
{
  w->done = 1;
  w->status = status;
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
  if (w.o.shm_fd >= 0) {
    /* Mapped before connecting, so a bad fd fails at once; the fd is
     * closed either way (the mapping is what it keeps). */
    if (sw_shmring_attach(&w.ring, w.o.shm_fd, &d) != 0) {
      sw__err("--shm-fd %d: %s", w.o.shm_fd, d.msg);
      goto done;
    }
    sw_wengine_set_ring(w.engine, w.ring);
  }
  if ((w.fd = sw__connect(w.o.connect, SW_WORKER_CONNECT_MS, &d)) < 0) {
    sw__err("%s", d.msg);
    goto done;
  }
  sw_wengine_set_strip_level(w.engine, w.o.strip_level != -1 ? w.o.strip_level
                                       : sw__loopback(w.fd) ? 0 : 1);
  /* auto: the coordinator, which measures the link, may ask for stored. */
  sw_wengine_set_strip_auto(w.engine, w.o.strip_level == -1);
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
  sw_shmring_free(w.ring);
  sw_proto_stream_destroy(&w.stream);
  sw_msgbuf_free(&w.out);
  sw_msgbuf_free(&w.peer_msg);
  free(w.rbuf);
  sw__info("exiting with status %d", status);
  return status;
}
