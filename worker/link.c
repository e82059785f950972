/* worker/link.c: the worker's connection to the coordinator: connecting
 * (each address in turn, within a timeout), whether it is on this machine,
 * and the writes (sw__flush checks them against the conversation and holds
 * the write lock the heartbeat thread shares).
 */
#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/types.h>
#include <unistd.h>

#include "sw_error.h"
#include "sw_proto.h"

#include "worker.h"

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
int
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
int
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
int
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
int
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

/* Sends what is in w->out after checking it against the conversation. */
int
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
