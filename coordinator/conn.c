/* conn.c: the coordinator's libuv TCP connection object (conn.h). */
#include "conn.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>

#define SW__READ_CHUNK (64 * 1024)

typedef struct sw__wreq {
  uv_write_t req;
  sw_conn *c;
  uint8_t *data;            /* a sw_msgbuf's memory, taken over */
  size_t len;
  int strips;               /* handed back in `written` */
  double expected;
} sw__wreq;

int
sw_conn_init(sw_conn *c, uv_loop_t *loop, const sw_conn_cbs *cb, void *data, sw_proto_role role,
             size_t read_cap, size_t write_cap)
{
  memset(c, 0, sizeof *c);
  c->cb = cb;
  c->data = data;
  c->write_cap = write_cap;
  snprintf(c->peer, sizeof c->peer, "?");
  sw_proto_conn_init(&c->pc, role);
  sw_proto_stream_init(&c->ps, read_cap, &c->pc);
  int r = uv_tcp_init(loop, &c->tcp);
  if (r != 0)
    return r;
  c->tcp.data = c;
  return 0;
}

static void
sw__on_close(uv_handle_t *h)
{
  sw_conn *c = h->data;
  sw_proto_stream_destroy(&c->ps);
  free(c->rbuf);
  c->rbuf = NULL;
  c->cb->closed(c);
}

int
sw_conn_accept(sw_conn *c, uv_stream_t *server, const char **why)
{
  int r = uv_accept(server, (uv_stream_t *)&c->tcp);
  c->rbuf = malloc(SW__READ_CHUNK);
  if (r != 0 || c->rbuf == NULL) {
    *why = r ? uv_strerror(r) : "out of memory";
    return r ? r : UV_ENOMEM;
  }
  struct sockaddr_storage peer;
  int len = (int)sizeof peer;
  if (uv_tcp_getpeername(&c->tcp, (struct sockaddr *)&peer, &len) == 0) {
    char ip[64] = "?";
    if (peer.ss_family == AF_INET) {
      uv_ip4_name((const struct sockaddr_in *)&peer, ip, sizeof ip);
      snprintf(c->peer, sizeof c->peer, "%s:%d", ip,
               ntohs(((const struct sockaddr_in *)&peer)->sin_port));
      snprintf(c->ip, sizeof c->ip, "%s", ip);
    } else if (peer.ss_family == AF_INET6) {
      uv_ip6_name((const struct sockaddr_in6 *)&peer, ip, sizeof ip);
      snprintf(c->peer, sizeof c->peer, "[%s]:%d", ip,
               ntohs(((const struct sockaddr_in6 *)&peer)->sin6_port));
      snprintf(c->ip, sizeof c->ip, "%s", ip);
    }
  }
  return 0;
}

/* ---- reading ---- */

static void
sw__alloc(uv_handle_t *h, size_t suggested, uv_buf_t *buf)
{
  (void)suggested;
  sw_conn *c = h->data;
  *buf = uv_buf_init((char *)c->rbuf, SW__READ_CHUNK);
}

static int
sw__on_msg(void *arg, sw_msg *m, sw_diag *d)
{
  (void)d;
  sw_conn *c = arg;
  c->cb->message(c, m);
  return c->closing;   /* what a closing connection sends is not read */
}

static void
sw__on_read(uv_stream_t *s, ssize_t nread, const uv_buf_t *buf)
{
  sw_conn *c = s->data;
  char why[1200];
  if (c->closing) {
    if (c->draining && nread < 0 && !uv_is_closing((uv_handle_t *)&c->tcp))
      uv_close((uv_handle_t *)&c->tcp, sw__on_close);
    return;   /* what a closing connection sends is not read */
  }
  if (nread == 0)
    return;   /* nothing read this time (EAGAIN) */
  if (nread < 0) {
    int partial = c->ps.hn > 0 && !c->ps.ready;
    if (nread == UV_EOF)
      snprintf(why, sizeof why, "connection closed%s%s", partial ? " in the middle of a " : "",
               partial ? (c->ps.have_header ? sw_wire_type_name(c->ps.hdr.type)
                                            : "message header")
                       : "");
    else
      snprintf(why, sizeof why, "read failed: %s", uv_strerror((int)nread));
    c->cb->failed(c, why);
    return;
  }
  c->cb->received(c, (size_t)nread);
  sw_diag d = { "" };
  if (sw_proto_stream_feed_all(&c->ps, buf->base, (size_t)nread, sw__on_msg, c, &d) != 0) {
    if (c->ps.ready)   /* the message arrived whole but does not decode */
      snprintf(why, sizeof why, "malformed %s: %s", sw_wire_type_name(c->ps.hdr.type), d.msg);
    else
      snprintf(why, sizeof why, "%s", d.msg);
    c->cb->failed(c, why);
  }
}

int
sw_conn_start(sw_conn *c, const char **why)
{
  uv_tcp_nodelay(&c->tcp, 1);
  int r = uv_read_start((uv_stream_t *)&c->tcp, sw__alloc, sw__on_read);
  if (r != 0)
    *why = uv_strerror(r);
  return r;
}

int
sw_conn_unread(const sw_conn *c)
{
  uv_os_fd_t fd;
  int n = 0;
  if (uv_fileno((const uv_handle_t *)&c->tcp, &fd) != 0 || ioctl(fd, FIONREAD, &n) != 0)
    return 0;
  return n > 0;
}

/* ---- writing ---- */

static void
sw__on_write(uv_write_t *req, int status)
{
  sw__wreq *w = (sw__wreq *)req;
  sw_conn *c = w->c;
  int strips = w->strips;
  double expected = w->expected;
  size_t len = w->len;
  c->inflight -= w->len;
  free(w->data);
  free(w);
  c->cb->written(c, status == 0 && !c->closing, len, strips, expected);
  if (status < 0 && status != UV_ECANCELED) {
    char why[256];
    snprintf(why, sizeof why, "write failed: %s", uv_strerror(status));
    c->cb->failed(c, why);
  }
}

int
sw_conn_write(sw_conn *c, sw_msgbuf *b, int strips, double expected)
{
  char why[256];
  if (b->n == 0 || c->closing) {
    sw_msgbuf_clear(b);
    return 0;
  }
  if (c->inflight + b->n > c->write_cap) {
    snprintf(why, sizeof why, "write queue over its cap: %zu bytes in flight, %zu more, cap %zu",
             c->inflight, b->n, c->write_cap);
    sw_msgbuf_clear(b);
    c->cb->failed(c, why);
    return SW_ETOOBIG;
  }
  sw__wreq *w = malloc(sizeof *w);
  if (w == NULL) {
    sw_msgbuf_clear(b);
    c->cb->failed(c, "out of memory for a write");
    return SW_ENOMEM;
  }
  w->c = c;
  w->data = b->p;
  w->len = b->n;
  w->strips = strips;
  w->expected = expected;
  sw_msgbuf_init(b);
  uv_buf_t buf = uv_buf_init((char *)w->data, (unsigned)w->len);
  int r = uv_write(&w->req, (uv_stream_t *)&c->tcp, &buf, 1, sw__on_write);
  if (r != 0) {
    free(w->data);
    free(w);
    snprintf(why, sizeof why, "write failed: %s", uv_strerror(r));
    c->cb->failed(c, why);
    return SW_EIO;
  }
  c->inflight += w->len;
  return 0;
}

size_t
sw_conn_write_queue(const sw_conn *c)
{
  return uv_stream_get_write_queue_size((const uv_stream_t *)&c->tcp);
}

/* ---- closing ---- */

void
sw_conn_force_close(sw_conn *c)
{
  c->closing = 1;
  if (!uv_is_closing((uv_handle_t *)&c->tcp))
    uv_close((uv_handle_t *)&c->tcp, sw__on_close);
}

void
sw_conn_close(sw_conn *c)
{
  c->closing = 1;
  uv_read_stop((uv_stream_t *)&c->tcp);
  sw_conn_force_close(c);
}

static void
sw__on_shutdown(uv_shutdown_t *req, int status)
{
  sw_conn *c = req->data;
  free(req);
  if (status < 0)
    sw_conn_force_close(c);
}

void
sw_conn_shutdown(sw_conn *c)
{
  c->closing = 1;
  c->draining = 1;
  uv_shutdown_t *req = malloc(sizeof *req);
  if (req != NULL) {
    req->data = c;
    if (uv_shutdown(req, (uv_stream_t *)&c->tcp, sw__on_shutdown) == 0)
      return;
    free(req);
  }
  sw_conn_force_close(c);
}
