/* worker/heartbeat.c: the heartbeat thread, so heartbeats go on while the
 * main thread renders a FRAME or inflates ROWS, and the peer timeout.  Its
 * writes share the main thread's write lock (sw_worker.wlock).
 */
#include <errno.h>
#include <poll.h>
#include <pthread.h>
#include <stdint.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <time.h>

#include "sw_now.h"
#include "sw_proto.h"

#include "worker.h"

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
void *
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
