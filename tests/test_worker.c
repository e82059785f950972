/* test_worker.c: bin/worker against a fake coordinator on loopback.
 *
 * Each test listens on 127.0.0.1 port 0, starts $SW_BIN/worker with
 * sw_launch_local (coordinator/launch.c, compiled in directly: the test
 * binaries link only libshearwarp) and plays the coordinator's side of the
 * protocol by hand: the handshake, frames built with the library's own
 * coordinator engine (their image must equal the serial renderer's bit for
 * bit), and hostile input (a wrong secret, garbage before and after
 * authentication, messages out of order, a connection closed mid-message).
 * Every wait has a deadline; a worker that overruns it is killed and the
 * test fails.  It also checks the ssh launcher's argv through a fake ssh.
 *
 * SW_WORKER_WRAPPER="valgrind --leak-check=full --error-exitcode=99 -q" runs
 * every worker under that command (timeouts are stretched 20 times).
 */
#define _GNU_SOURCE   /* accept4, pipe2 (launch.c) */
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
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "sw_auth.h"
#include "sw_cpus.h"
#include "sw_cengine.h"
#include "sw_proto.h"
#include "sw_now.h"
#include "sw_test.h"

#include "hosts.h"
#include "launch.h"

static const char *const secret = "0123456789abcdef-test-secret";

static int
scale(void)
{
  const char *w = getenv("SW_WORKER_WRAPPER");
  return w != NULL && w[0] != '\0' ? 20 : 1;
}

/* $SW_BIN/worker, or a script running it under $SW_WORKER_WRAPPER. */
static const char *
worker_path(void)
{
  static char path[4096];
  if (path[0] != '\0')
    return path;
  const char *bin = getenv("SW_BIN");
  char real[4096];
  snprintf(real, sizeof real, "%s/worker", bin != NULL && bin[0] ? bin : "bin");
  const char *wrap = getenv("SW_WORKER_WRAPPER");
  if (wrap == NULL || wrap[0] == '\0') {
    snprintf(path, sizeof path, "%s", real);
  } else {
    snprintf(path, sizeof path, "%s", sw_test_tmp_path(".wrap.sh"));
    char script[9000];
    int n = snprintf(script, sizeof script, "#!/bin/sh\nexec %s '%s' \"$@\"\n", wrap, real);
    sw_test_write_file(path, script, (size_t)n);
    chmod(path, 0700);
  }
  if (access(path, X_OK) != 0)
    fail_msg("%s is not executable (build it with make; SW_BIN names its folder)", path);
  return path;
}

typedef struct fake {
  int lfd, fd;
  pid_t pid;
  char connect[64];
  sw_proto_conn conn;
  sw_proto_stream st;
  uint8_t buf[65536];
  size_t bn, boff;
  int heartbeats;
  int exited;
  uint16_t peer_port;   /* from its PEER_PORT */
  double slow;          /* its --slow (0: 1) */
  int no_peer_timeout;  /* started without the peer timeout the coordinator gives */
  double last_msg;      /* when its last message arrived (0: none yet) */
  double max_gap;       /* the longest time between two of its messages */
} fake;

static void
fake_listen(fake *f)
{
  memset(f, 0, sizeof *f);
  f->fd = -1;
  f->pid = -1;
  f->lfd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  assert_true(f->lfd >= 0);
  struct sockaddr_in a;
  memset(&a, 0, sizeof a);
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  assert_int_equal(bind(f->lfd, (struct sockaddr *)&a, sizeof a), 0);
  assert_int_equal(listen(f->lfd, 4), 0);
  socklen_t al = sizeof a;
  assert_int_equal(getsockname(f->lfd, (struct sockaddr *)&a, &al), 0);
  snprintf(f->connect, sizeof f->connect, "127.0.0.1:%d", ntohs(a.sin_port));
  sw_proto_conn_init(&f->conn, SW_ROLE_COORDINATOR);
  sw_proto_stream_init(&f->st, 0, &f->conn);
}

static void
fake_kill(fake *f)
{
  if (f->pid > 0 && !f->exited) {
    kill(f->pid, SIGKILL);
    int st;
    sw_launch_reap(f->pid, &st, 1);
    f->exited = 1;
  }
}

static void
fake_close(fake *f)
{
  fake_kill(f);
  if (f->fd >= 0)
    close(f->fd);
  if (f->lfd >= 0)
    close(f->lfd);
  f->fd = f->lfd = -1;
  sw_proto_stream_destroy(&f->st);
}

/* Fails the test after killing the worker. */
#define FAKE_FAIL(f, ...)  \
  do {                     \
    fake_kill(f);          \
    fail_msg(__VA_ARGS__); \
  } while (0)

/* Starts the worker with the given secret and accepts its connection. */
static void
fake_start(fake *f, const char *key, const char *name)
{
  sw_diag d = { "" };
  if (f->slow > 1.0 || f->no_peer_timeout) {
    /* Slowed, it renders for seconds while this fake sends nothing: no
     * peer timeout. */
    char sbuf[32];
    snprintf(sbuf, sizeof sbuf, "%g", f->slow > 1.0 ? f->slow : 1.0);
    char *argv[] = { (char *)worker_path(), "--connect", f->connect, "--name", (char *)name,
                     "--threads", "2", "--slow", sbuf, "--peer-timeout-ms", "0", NULL };
    if (sw_launch_argv(&f->pid, argv, key, &d) != 0)
      fail_msg("launch: %s", d.msg);
  } else if (sw_launch_local(&f->pid, worker_path(), f->connect, name, 2, 1.0, key, &d) != 0) {
    fail_msg("launch: %s", d.msg);
  }
  struct pollfd p = { f->lfd, POLLIN, 0 };
  if (poll(&p, 1, 5000 * scale()) != 1)
    FAKE_FAIL(f, "the worker did not connect within 5 s");
  f->fd = accept4(f->lfd, NULL, NULL, SOCK_CLOEXEC);
  assert_true(f->fd >= 0);
}

/* Next message from the worker: 1 with *m decoded, 0 at end of file.
 * Fails on a timeout or a malformed or out-of-order message. */
static int
fake_recv_any(fake *f, sw_msg *m, int timeout_ms)
{
  sw_diag d = { "" };
  memset(m, 0, sizeof *m);
  while (1) {
    if (f->boff < f->bn) {
      size_t used = 0;
      int r = sw_proto_stream_feed(&f->st, f->buf + f->boff, f->bn - f->boff, &used, &d);
      f->boff += used;
      if (r < 0)
        FAKE_FAIL(f, "from the worker: %s", d.msg);
      if (r == 1) {
        static const uint8_t none[1];
        if (sw_proto_decode(m, &f->st.hdr, f->st.buf ? f->st.buf : none, &d) != 0)
          FAKE_FAIL(f, "decoding the worker's %s: %s", sw_wire_type_name(f->st.hdr.type), d.msg);
        double t = sw_now_ms();
        if (f->last_msg > 0 && t - f->last_msg > f->max_gap)
          f->max_gap = t - f->last_msg;
        f->last_msg = t;
        return 1;
      }
      continue;
    }
    struct pollfd p = { f->fd, POLLIN, 0 };
    int pr = poll(&p, 1, timeout_ms * scale());
    if (pr <= 0)
      FAKE_FAIL(f, "no message from the worker within %d ms", timeout_ms * scale());
    ssize_t n = recv(f->fd, f->buf, sizeof f->buf, 0);
    if (n <= 0)
      return 0;
    f->bn = (size_t)n;
    f->boff = 0;
  }
}

/* The next message that is not a HEARTBEAT (those are counted). */
static int
fake_recv(fake *f, sw_msg *m, int timeout_ms)
{
  while (1) {
    int r = fake_recv_any(f, m, timeout_ms);
    if (r == 0 || m->h.type != SW_MSG_HEARTBEAT)
      return r;
    f->heartbeats++;
    sw_proto_msg_free(m);
  }
}

static void
send_raw(fake *f, const void *p, size_t n)
{
  size_t off = 0;
  while (off < n) {
    ssize_t w = send(f->fd, (const uint8_t *)p + off, n - off, MSG_NOSIGNAL);
    if (w < 0 && errno == EINTR)
      continue;
    if (w < 0)
      FAKE_FAIL(f, "send: %s", strerror(errno));
    off += (size_t)w;
  }
}

/* Sends every message in b (advancing the coordinator's state), then empties it. */
static void
fake_send(fake *f, sw_msgbuf *b)
{
  sw_diag d = { "" };
  for (size_t off = 0; off < b->n;) {
    sw_msg_header h;
    assert_int_equal(sw_wire_parse_header(b->p + off, &h, &d), 0);
    if (sw_proto_conn_sending(&f->conn, h.type, &d) != 0)
      FAKE_FAIL(f, "the fake coordinator may not send that: %s", d.msg);
    off += SW_PROTO_HEADER_SIZE + h.length;
  }
  send_raw(f, b->p, b->n);
  sw_msgbuf_clear(b);
}

/* The worker's exit status; kills it and fails after timeout_ms. */
static int
fake_wait(fake *f, int timeout_ms)
{
  double end = sw_now_ms() + (double)timeout_ms * scale();
  while (1) {
    int st;
    int r = sw_launch_reap(f->pid, &st, 0);
    assert_true(r >= 0);
    if (r == 1) {
      f->exited = 1;
      char what[128];
      sw_launch_describe(what, sizeof what, st);
      if (!WIFEXITED(st))
        fail_msg("the worker %s", what);
      return WEXITSTATUS(st);
    }
    if (sw_now_ms() > end)
      FAKE_FAIL(f, "the worker did not exit within %d ms", timeout_ms * scale());
    usleep(5000);
  }
}

/* How the fake coordinator answers a right AUTH: with its own proof, or as
 * a stranger at the coordinator's address would (no proof of its own). */
typedef enum {
  FAKE_PROOF_RIGHT,        /* the coordinator's proof over both nonces */
  FAKE_PROOF_REFLECTED,    /* the worker's own proof sent back */
  FAKE_PROOF_ZERO,         /* 32 zero bytes */
  FAKE_PROOF_SWAPPED,      /* the coordinator's role, the nonces swapped */
  FAKE_PROOF_WORKER_ROLE,  /* right nonces, the worker's role */
  FAKE_CHALLENGE_MIRROR    /* CHALLENGE carries the worker's own nonce back */
} fake_proof;

static int fake_handshake_as(fake *f, const char *key, const char *want_name, fake_proof how);

/* HELLO, CHALLENGE, AUTH, then AUTH_OK when the answer matches `key`
 * (returns 1) or AUTH_FAIL (returns 0). */
static int
fake_handshake(fake *f, const char *key, const char *want_name)
{
  return fake_handshake_as(f, key, want_name, FAKE_PROOF_RIGHT);
}

static int
fake_handshake_as(fake *f, const char *key, const char *want_name, fake_proof how)
{
  sw_diag d = { "" };
  sw_msg m;
  if (fake_recv(f, &m, 3000) != 1)
    FAKE_FAIL(f, "no HELLO");
  assert_int_equal(m.h.type, SW_MSG_HELLO);
  assert_int_equal(m.u.hello.version, SW_PROTO_VERSION);
  assert_int_equal(m.u.hello.threads, 2);
  assert_true(m.u.hello.cores >= 1);
  assert_true(m.u.hello.slow == (f->slow > 0 ? f->slow : 1.0));
  if (want_name != NULL)
    assert_string_equal(m.u.hello.name, want_name);
  else
    assert_non_null(strchr(m.u.hello.name, ':'));   /* hostname:pid */
  uint8_t wn[SW_PROTO_NONCE_SIZE];
  memcpy(wn, m.u.hello.nonce, sizeof wn);
  sw_proto_msg_free(&m);

  sw_msgbuf b;
  sw_msgbuf_init(&b);
  sw_msg_challenge c;
  assert_int_equal(sw_auth_nonce(c.nonce), 0);
  if (how == FAKE_CHALLENGE_MIRROR)
    memcpy(c.nonce, wn, sizeof c.nonce);
  assert_int_equal(sw_proto_encode_challenge(&b, 0, &c, &d), 0);
  fake_send(f, &b);
  if (how == FAKE_CHALLENGE_MIRROR) {
    /* The worker will not prove anything over a pair of equal nonces. */
    if (fake_recv(f, &m, 3000) == 1) {
      assert_int_not_equal(m.h.type, SW_MSG_AUTH);
      sw_proto_msg_free(&m);
    }
    sw_msgbuf_free(&b);
    return 0;
  }
  if (fake_recv(f, &m, 3000) != 1)
    FAKE_FAIL(f, "no AUTH");
  assert_int_equal(m.h.type, SW_MSG_AUTH);
  int ok = sw_auth_check(m.u.auth.mac, key, strlen(key), SW_AUTH_WORKER, wn, c.nonce) == 0;
  sw_msg_auth proof;
  memcpy(proof.mac, m.u.auth.mac, sizeof proof.mac);   /* FAKE_PROOF_REFLECTED */
  sw_proto_msg_free(&m);
  if (how == FAKE_PROOF_RIGHT)
    assert_int_equal(sw_auth_proof(proof.mac, key, strlen(key), SW_AUTH_COORDINATOR, wn,
                                   c.nonce), 0);
  else if (how == FAKE_PROOF_ZERO)
    memset(proof.mac, 0, sizeof proof.mac);
  else if (how == FAKE_PROOF_SWAPPED)
    assert_int_equal(sw_auth_proof(proof.mac, key, strlen(key), SW_AUTH_COORDINATOR, c.nonce,
                                   wn), 0);
  else if (how == FAKE_PROOF_WORKER_ROLE)
    assert_int_equal(sw_auth_proof(proof.mac, key, strlen(key), SW_AUTH_WORKER, wn, c.nonce), 0);
  if (ok)
    assert_int_equal(sw_proto_encode_auth_ok(&b, 0, &proof, &d), 0);
  else
    assert_int_equal(sw_proto_encode_empty(&b, SW_MSG_AUTH_FAIL, 0, &d), 0);
  fake_send(f, &b);
  sw_msgbuf_free(&b);
  if (ok && how != FAKE_PROOF_RIGHT) {
    /* A coordinator that proved nothing gets nothing: no PEER_PORT, no
     * listener, the worker leaves. */
    if (fake_recv(f, &m, 2000) == 1) {
      assert_int_not_equal(m.h.type, SW_MSG_PEER_PORT);
      sw_proto_msg_free(&m);
    }
    return 0;
  }
  if (ok) {
    /* Authenticated, it says where it listens for the other workers. */
    if (fake_recv(f, &m, 3000) != 1)
      FAKE_FAIL(f, "no PEER_PORT");
    assert_int_equal(m.h.type, SW_MSG_PEER_PORT);
    assert_true(m.u.peer_port.port != 0);
    f->peer_port = m.u.peer_port.port;
    sw_proto_msg_free(&m);
  }
  return ok;
}

/* The secret must not be on the worker's command line. */
static void
check_cmdline(fake *f)
{
  char path[64], buf[8192];
  snprintf(path, sizeof path, "/proc/%ld/cmdline", (long)f->pid);
  FILE *fp = fopen(path, "rb");
  if (fp == NULL)
    return;
  size_t n = fread(buf, 1, sizeof buf - 1, fp);
  fclose(fp);
  for (size_t i = 0; i < n; i++)
    if (buf[i] == '\0')
      buf[i] = ' ';
  buf[n] = '\0';
  assert_non_null(strstr(buf, "--connect"));
  assert_null(strstr(buf, secret));
}

/* ---- The renderer side ---------------------------------------------------- */

#define NW 2   /* workers in the frame test */

typedef struct scene {
  sw_volume *vol;
  sw_tf *tf;
  sw_renderer *serial, *coord;
  sw_cengine *ce;
  int id[NW];
} scene;

/* The coordinator engine with nw workers (f[0..nw)), each sent the SCENE. */
static void
scene_init(scene *s, fake *f, int nw)
{
  memset(s, 0, sizeof *s);
  sw_diag d = { "" };
  assert_int_equal(sw_volume_phantom(&s->vol, 40, &d), 0);
  const char *t = "0 0 0 0 0\n30 0 0.2 0.3 0.9\n60 0.1 1 0.7 0.3\n255 0.6 1 1 1\n";
  assert_int_equal(sw_tf_parse(&s->tf, t, strlen(t), "t.tf", &d), 0);
  sw_render_opts o = { .shade = 1, .substeps = 1, .supersample = 1.5, .threads = 2 };
  assert_int_equal(sw_renderer_create(&s->serial, s->vol, s->tf, &o, &d), 0);
  assert_int_equal(sw_renderer_create(&s->coord, s->vol, s->tf, &o, &d), 0);
  assert_int_equal(sw_cengine_create(&s->ce, s->coord, SW_PARTITION_WEIGHTED, NULL, &d), 0);
  for (int k = 0; k < nw; k++) {
    s->id[k] = sw_cengine_add_worker(s->ce, 0.0);
    assert_true(s->id[k] >= 0);
    sw_msgbuf b;
    sw_msgbuf_init(&b);
    assert_int_equal(sw_cengine_scene(s->ce, &b, &d), 0);
    fake_send(&f[k], &b);
    sw_msgbuf_free(&b);
  }
}

static void
scene_free(scene *s)
{
  sw_cengine_free(s->ce);
  sw_renderer_free(s->serial);
  sw_renderer_free(s->coord);
  sw_tf_free(s->tf);
  sw_volume_free(s->vol);
}

/* One frame through nw workers; the image must be the serial one. */
static void
scene_frame(scene *s, fake *f, int nw, const sw_view *v, uint32_t frame)
{
  sw_diag d = { "" };
  assert_int_equal(sw_cengine_begin(s->ce, v, frame, &d), 0);
  size_t bytes = 0;
  int want[NW] = { 0 };
  for (int k = 0; k < nw; k++) {
    sw_msgbuf b;
    sw_msgbuf_init(&b);
    assert_int_equal(sw_cengine_messages(s->ce, s->id[k], &b, &bytes, &d), 0);
    /* The FRAME is the last message; count the strips it asks for. */
    for (size_t off = 0; off < b.n;) {
      sw_msg_header h;
      assert_int_equal(sw_wire_parse_header(b.p + off, &h, &d), 0);
      if (h.type == SW_MSG_FRAME) {
        sw_msg_frame fr;
        assert_int_equal(sw_proto_decode_frame(&fr, b.p + off + SW_PROTO_HEADER_SIZE, h.length,
                                               &d), 0);
        want[k] += (int)fr.nstrips;
        sw_proto_frame_free(&fr);
      }
      off += SW_PROTO_HEADER_SIZE + h.length;
    }
    fake_send(&f[k], &b);
    sw_msgbuf_free(&b);
  }
  int done = 0, strips = 0;
  for (int k = 0; k < nw; k++) {
    for (int i = 0; i < want[k]; i++) {
      sw_msg m;
      if (fake_recv(&f[k], &m, 5000) != 1)
        FAKE_FAIL(&f[k], "the worker closed the connection mid-frame");
      if (m.h.type != SW_MSG_STRIP)
        FAKE_FAIL(&f[k], "expected a STRIP, got %s (%s)", sw_wire_type_name(m.h.type),
                  m.h.type == SW_MSG_ERROR ? m.u.error.text : "");
      assert_int_equal(m.h.id, frame);
      int r = sw_cengine_strip(s->ce, s->id[k], m.h.id, &m.u.strip, &d);
      sw_proto_msg_free(&m);
      if (r < 0)
        FAKE_FAIL(&f[k], "strip: %s", d.msg);
      done |= r;
      strips++;
    }
  }
  assert_true(done);
  sw_image *img = NULL, *ref = NULL;
  assert_int_equal(sw_cengine_finish(s->ce, &img, &d), 0);
  assert_int_equal(sw_renderer_render(s->serial, v, &ref, &d), 0);
  assert_int_equal(img->width, ref->width);
  assert_int_equal(img->height, ref->height);
  assert_int_equal(img->channels, ref->channels);
  assert_memory_equal(img->px, ref->px,
                      sizeof(float) * (size_t)img->width * (size_t)img->height *
                          (size_t)img->channels);
  print_message("  frame %u: %d strips from %d workers, %zu bytes sent, image identical\n",
                (unsigned)frame, strips, nw, bytes);
  sw_image_free(img);
  sw_image_free(ref);
}

static void
send_bye(fake *f)
{
  sw_diag d = { "" };
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  assert_int_equal(sw_proto_encode_empty(&b, SW_MSG_BYE, 0, &d), 0);
  fake_send(f, &b);
  sw_msgbuf_free(&b);
}

/* ---- Tests ---------------------------------------------------------------- */

static void
test_frames_bit_identical(void **state)
{
  (void)state;
  fake f[NW];
  char name[NW][32];
  for (int k = 0; k < NW; k++) {
    snprintf(name[k], sizeof name[k], "test-worker-%d", k);
    fake_listen(&f[k]);
    fake_start(&f[k], secret, name[k]);
    check_cmdline(&f[k]);
  }
  for (int k = 0; k < NW; k++)
    assert_int_equal(fake_handshake(&f[k], secret, name[k]), 1);

  /* Idle: a heartbeat within a few of its 250 ms periods. */
  sw_msg m;
  assert_int_equal(fake_recv_any(&f[0], &m, 2000), 1);
  assert_int_equal(m.h.type, SW_MSG_HEARTBEAT);
  sw_proto_msg_free(&m);

  scene s;
  scene_init(&s, f, NW);
  sw_view v1 = { 30, 20, 64, 48, 1.0 };
  scene_frame(&s, f, NW, &v1, 1);
  sw_view v2 = { 31, 20, 64, 48, 1.0 };
  scene_frame(&s, f, NW, &v2, 2);
  sw_view v3 = { 135, -50, 40, 56, 1.3 };
  scene_frame(&s, f, NW, &v3, 3);

  /* A heartbeat is echoed. */
  sw_diag d = { "" };
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  sw_msg_heartbeat hb = { 1234.5, 0 };
  assert_int_equal(sw_proto_encode_heartbeat(&b, 7, &hb, &d), 0);
  fake_send(&f[0], &b);
  int echoed = 0;
  for (int i = 0; i < 20 && !echoed; i++) {
    assert_int_equal(fake_recv_any(&f[0], &m, 2000), 1);
    assert_int_equal(m.h.type, SW_MSG_HEARTBEAT);
    echoed = m.u.heartbeat.echo_ms == 1234.5;
    sw_proto_msg_free(&m);
  }
  assert_true(echoed);

  /* An engine error (a frame factored to the wrong axis) is answered with
   * an ERROR, and the worker goes on. */
  sw_factor fac;
  assert_int_equal(sw_renderer_factor(s.coord, &v1, &fac, NULL, &d), 0);
  sw_msg_frame bad;
  memset(&bad, 0, sizeof bad);
  bad.view = v1;
  bad.axis = (fac.axis + 1) % 3;
  sw_strip_range one = { 0, 1 };
  bad.nstrips = 1;
  bad.strips = &one;
  assert_int_equal(sw_proto_encode_frame(&b, 99, &bad, &d), 0);
  fake_send(&f[1], &b);
  assert_int_equal(fake_recv(&f[1], &m, 3000), 1);
  assert_int_equal(m.h.type, SW_MSG_ERROR);
  assert_int_equal(m.h.id, 99);
  assert_int_equal(m.u.error.code, SW_EPROTO);
  print_message("  engine error answered: %s\n", m.u.error.text);
  sw_proto_msg_free(&m);
  sw_view v4 = { 200, 10, 64, 64, 1.0 };
  scene_frame(&s, f, NW, &v4, 4);
  sw_msgbuf_free(&b);

  for (int k = 0; k < NW; k++) {
    send_bye(&f[k]);
    assert_int_equal(fake_wait(&f[k], 3000), 0);
  }
  scene_free(&s);
  for (int k = 0; k < NW; k++)
    fake_close(&f[k]);
}

/* A worker keeps sending heartbeats while it renders (issue 11): a FRAME
 * that takes most of a second still leaves no gap in its messages longer than
 * the coordinator's 500 ms silence rule. */
static void
test_heartbeats_while_rendering(void **state)
{
  (void)state;
  fake f[1];
  fake_listen(&f[0]);
  f[0].slow = 1000.0;
  fake_start(&f[0], secret, "slow-worker");
  assert_int_equal(fake_handshake(&f[0], secret, "slow-worker"), 1);
  scene s;
  scene_init(&s, f, 1);
  sw_view v = { 30, 20, 64, 48, 1.0 };
  double t0 = sw_now_ms();
  f[0].max_gap = 0;
  f[0].last_msg = t0;
  scene_frame(&s, f, 1, &v, 1);
  double took = sw_now_ms() - t0;
  print_message("  frame took %.0f ms; longest silence %.0f ms\n", took, f[0].max_gap);
  /* Longer than the silence rule by far (it was over 1000 ms until the
   * renderer got faster: 924-991 ms now), yet no gap near it. */
  assert_true(took > 700.0);
  assert_true(f[0].max_gap < 450.0 * scale());
  send_bye(&f[0]);
  assert_int_equal(fake_wait(&f[0], 3000), 0);
  scene_free(&s);
  fake_close(&f[0]);
}

/* A worker we start is given a peer timeout (issue 11): cut off from its
 * coordinator (this fake goes silent after the handshake), it exits 1 on
 * its own within a few seconds, not when the link comes back. */
static void
test_peer_timeout_given(void **state)
{
  (void)state;
  fake f;
  fake_listen(&f);
  double t0 = sw_now_ms();
  fake_start(&f, secret, "cut-off");
  assert_int_equal(fake_handshake(&f, secret, "cut-off"), 1);
  assert_int_equal(fake_wait(&f, 8000), 1);
  double took = sw_now_ms() - t0;
  print_message("  silent coordinator: the worker left after %.0f ms\n", took);
  assert_true(took > 2500.0);
  fake_close(&f);
}

static void
test_wrong_secret(void **state)
{
  (void)state;
  fake f;
  fake_listen(&f);
  fake_start(&f, secret, "w");
  assert_int_equal(fake_handshake(&f, "a different secret", "w"), 0);
  assert_int_equal(fake_wait(&f, 3000), 1);
  fake_close(&f);
}

/* A party at the coordinator's address that does not hold the secret: it
 * cannot get a proof over equal nonces, and whatever it sends as AUTH_OK
 * (the worker's own proof reflected, zeros, the right role over swapped
 * nonces, the worker's role) is refused: the worker exits 1 without
 * opening its peer port. */
static void
test_coordinator_proof(void **state)
{
  (void)state;
  const fake_proof hows[] = { FAKE_PROOF_REFLECTED, FAKE_PROOF_ZERO, FAKE_PROOF_SWAPPED,
                              FAKE_PROOF_WORKER_ROLE, FAKE_CHALLENGE_MIRROR };
  for (size_t i = 0; i < sizeof hows / sizeof hows[0]; i++) {
    fake f;
    fake_listen(&f);
    fake_start(&f, secret, "p");
    assert_int_equal(fake_handshake_as(&f, secret, "p", hows[i]), 0);
    assert_int_equal(fake_wait(&f, 3000), 1);
    fake_close(&f);
  }
}

static void
test_garbage_before_auth(void **state)
{
  (void)state;
  uint8_t junk[256];
  for (size_t i = 0; i < sizeof junk; i++)
    junk[i] = (uint8_t)(i * 37 + 11);
  /* Garbage at once, then after the HELLO, then a well-formed message out
   * of order (AUTH_OK before any challenge). */
  for (int round = 0; round < 3; round++) {
    fake f;
    fake_listen(&f);
    fake_start(&f, secret, "g");
    if (round >= 1) {
      sw_msg m;
      assert_int_equal(fake_recv(&f, &m, 3000), 1);
      assert_int_equal(m.h.type, SW_MSG_HELLO);
      sw_proto_msg_free(&m);
    }
    if (round < 2) {
      send_raw(&f, junk, sizeof junk);
    } else {
      sw_diag d = { "" };
      sw_msgbuf b;
      sw_msgbuf_init(&b);
      sw_msg_auth ok = { { 0 } };
      assert_int_equal(sw_proto_encode_auth_ok(&b, 0, &ok, &d), 0);
      send_raw(&f, b.p, b.n);   /* AUTH_OK with no CHALLENGE, no AUTH */
      sw_msgbuf_free(&b);
    }
    assert_int_equal(fake_wait(&f, 3000), 1);
    fake_close(&f);
  }
}

static void
test_hostile_after_auth(void **state)
{
  (void)state;
  for (int round = 0; round < 3; round++) {
    fake f;
    fake_listen(&f);
    fake_start(&f, secret, "h");
    assert_int_equal(fake_handshake(&f, secret, "h"), 1);
    sw_diag d = { "" };
    if (round == 0) {
      /* Garbage: a foreign magic. */
      static const uint8_t junk[40] = "GET / HTTP/1.1\r\nHost: x\r\n\r\n";
      send_raw(&f, junk, sizeof junk);
    } else if (round == 1) {
      /* A FRAME before any SCENE (the worker's state machine refuses it). */
      sw_msgbuf b;
      sw_msgbuf_init(&b);
      sw_msg_frame fr;
      memset(&fr, 0, sizeof fr);
      fr.view = (sw_view){ 0, 0, 8, 8, 1.0 };
      sw_strip_range one = { 0, 1 };
      fr.nstrips = 1;
      fr.strips = &one;
      assert_int_equal(sw_proto_encode_frame(&b, 1, &fr, &d), 0);
      send_raw(&f, b.p, b.n);
      sw_msgbuf_free(&b);
    } else {
      /* A SCENE header declaring more than a SCENE may carry. */
      uint8_t hdr[SW_PROTO_HEADER_SIZE] = { 0x53, 0x57, 0x50, 0x31, 1, 0, SW_MSG_SCENE, 0,
                                            0, 0, 0x30, 0 /* 3 MiB */ };
      send_raw(&f, hdr, sizeof hdr);
    }
    /* The worker says why (an ERROR) before it closes, then exits 1. */
    sw_msg m;
    int r = fake_recv(&f, &m, 3000);
    if (r == 1) {
      assert_int_equal(m.h.type, SW_MSG_ERROR);
      print_message("  round %d: the worker says: %s\n", round, m.u.error.text);
      sw_proto_msg_free(&m);
    }
    assert_int_equal(fake_wait(&f, 3000), 1);
    fake_close(&f);
  }
}

static void
test_close_mid_message(void **state)
{
  (void)state;
  fake f;
  fake_listen(&f);
  fake_start(&f, secret, "c");
  assert_int_equal(fake_handshake(&f, secret, "c"), 1);
  sw_diag d = { "" };
  scene s;
  memset(&s, 0, sizeof s);
  assert_int_equal(sw_volume_phantom(&s.vol, 16, &d), 0);
  const char *t = "0 0 0\n255 1 1\n";
  assert_int_equal(sw_tf_parse(&s.tf, t, strlen(t), "t.tf", &d), 0);
  sw_render_opts o = { .threads = 1 };
  assert_int_equal(sw_renderer_create(&s.coord, s.vol, s.tf, &o, &d), 0);
  assert_int_equal(sw_cengine_create(&s.ce, s.coord, SW_PARTITION_M3, NULL, &d), 0);
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  assert_int_equal(sw_cengine_scene(s.ce, &b, &d), 0);
  assert_true(b.n > SW_PROTO_HEADER_SIZE + 8);
  send_raw(&f, b.p, b.n / 2);   /* half a SCENE, then the coordinator goes away */
  sw_msgbuf_free(&b);
  usleep(20000);
  close(f.fd);
  f.fd = -1;
  assert_int_equal(fake_wait(&f, 3000), 0);
  scene_free(&s);
  fake_close(&f);
}

static void
test_bye_and_eof(void **state)
{
  (void)state;
  /* BYE right after authentication, then EOF with nothing pending: both
   * end the worker with status 0; EOF during the handshake is a failure. */
  for (int round = 0; round < 3; round++) {
    fake f;
    fake_listen(&f);
    fake_start(&f, secret, NULL);
    if (round < 2) {
      assert_int_equal(fake_handshake(&f, secret, NULL), 1);
      if (round == 0)
        send_bye(&f);
      else
        shutdown(f.fd, SHUT_WR);
      assert_int_equal(fake_wait(&f, 3000), 0);
    } else {
      sw_msg m;
      assert_int_equal(fake_recv(&f, &m, 3000), 1);
      sw_proto_msg_free(&m);
      shutdown(f.fd, SHUT_WR);
      assert_int_equal(fake_wait(&f, 3000), 1);
    }
    fake_close(&f);
  }
}

/* ---- m1's peer port: only a worker with the secret gets in ---- */

static int
peer_connect(uint16_t port)
{
  int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  assert_true(fd >= 0);
  struct sockaddr_in a;
  memset(&a, 0, sizeof a);
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(port);
  assert_int_equal(connect(fd, (struct sockaddr *)&a, sizeof a), 0);
  return fd;
}

static void
peer_send(int fd, sw_msgbuf *b)
{
  assert_int_equal(send(fd, b->p, b->n, MSG_NOSIGNAL), (ssize_t)b->n);
  sw_msgbuf_clear(b);
}

/* 1 when the worker closed fd within timeout_ms (EOF or reset), having
 * sent nothing more; 0 when it is still open. */
static int
peer_closed(int fd, int timeout_ms)
{
  struct pollfd p = { fd, POLLIN, 0 };
  if (poll(&p, 1, timeout_ms * scale()) <= 0)
    return 0;
  uint8_t b[256];
  ssize_t n = recv(fd, b, sizeof b, 0);
  return n <= 0;
}

/* One message from the worker's end of a peer connection. */
static void
peer_recv(int fd, sw_msg *m)
{
  sw_proto_stream st;
  sw_proto_stream_init(&st, 0, NULL);
  sw_diag d = { "" };
  uint8_t b;
  for (;;) {
    struct pollfd p = { fd, POLLIN, 0 };
    assert_int_equal(poll(&p, 1, 3000 * scale()), 1);
    assert_int_equal(recv(fd, &b, 1, 0), 1);
    size_t used;
    int r = sw_proto_stream_feed(&st, &b, 1, &used, &d);
    assert_true(r >= 0);
    if (r == 1)
      break;
  }
  memset(m, 0, sizeof *m);
  assert_int_equal(sw_proto_decode(m, &st.hdr, st.buf, &d), 0);
  sw_proto_stream_destroy(&st);
}

/* Strangers on a worker's peer port: garbage, a STRIP before the
 * handshake, a wrong answer to its nonce, and a PEER_HELLO before the
 * worker knows its own id; each is closed (or held) and the worker goes on.
 * A peer with the secret completes the handshake; the worker's own answer
 * checks out against the secret. */
static void
test_peer_intruders(void **state)
{
  (void)state;
  fake f;
  fake_listen(&f);
  f.no_peer_timeout = 1;   /* this fake stays silent for over 5 s */
  fake_start(&f, secret, "peer-test");
  assert_int_equal(fake_handshake(&f, secret, "peer-test"), 1);
  sw_diag d = { "" };
  sw_msgbuf b;
  sw_msgbuf_init(&b);

  /* A stranger that says nothing (checked at the end). */
  int silent = peer_connect(f.peer_port);
  double silent_t0 = sw_now_ms();

  /* A PEER_HELLO before PEERS is held, and answered once PEERS comes. */
  int early = peer_connect(f.peer_port);
  sw_msg_peer_hello h = { .id = 9 };
  assert_int_equal(sw_auth_nonce(h.nonce), 0);
  assert_int_equal(sw_proto_encode_peer_hello(&b, 0, &h, &d), 0);
  peer_send(early, &b);
  assert_int_equal(peer_closed(early, 200), 0);
  sw_msg_peers pm = { .self = 5, .n = 0, .peers = NULL };
  assert_int_equal(sw_proto_encode_peers(&b, 0, &pm, &d), 0);
  fake_send(&f, &b);
  sw_msg m;
  peer_recv(early, &m);
  /* Its answer is a challenge: its id and a nonce, and no proof of its
   * own to a party that has not proved itself... */
  assert_int_equal(m.h.type, SW_MSG_PEER_CHALLENGE);
  assert_int_equal(m.u.peer_hello.id, 5);
  /* ... and a proof that is not ours (its own nonce sent back) closes it. */
  sw_msg_peer_auth bad = { .id = 9 };
  memcpy(bad.mac, m.u.peer_hello.nonce, sizeof bad.mac);
  sw_proto_msg_free(&m);
  assert_int_equal(sw_proto_encode_peer_auth(&b, 0, &bad, &d), 0);
  peer_send(early, &b);
  assert_int_equal(peer_closed(early, 2000), 1);
  close(early);

  /* Garbage, and a STRIP before any handshake. */
  int g = peer_connect(f.peer_port);
  static const char http[] = "GET / HTTP/1.0\r\n\r\n";
  assert_int_equal(send(g, http, sizeof http - 1, MSG_NOSIGNAL), (ssize_t)(sizeof http - 1));
  assert_int_equal(peer_closed(g, 2000), 1);
  close(g);
  int s = peer_connect(f.peer_port);
  float px[4] = { 0, 0, 0, 0 };
  sw_msg_strip sm = { .v0 = 0, .v1 = 1, .width = 2, .channels = 2, .data = px };
  assert_int_equal(sw_proto_encode_strip(&b, 1, &sm, 1, &d), 0);
  peer_send(s, &b);
  assert_int_equal(peer_closed(s, 2000), 1);
  close(s);

  /* A peer with the secret gets through the handshake. */
  int ok = peer_connect(f.peer_port);
  h.id = 7;
  assert_int_equal(sw_auth_nonce(h.nonce), 0);
  assert_int_equal(sw_proto_encode_peer_hello(&b, 0, &h, &d), 0);
  peer_send(ok, &b);
  peer_recv(ok, &m);
  assert_int_equal(m.h.type, SW_MSG_PEER_CHALLENGE);
  assert_int_equal(m.u.peer_hello.id, 5);
  uint8_t nb[SW_PROTO_NONCE_SIZE];
  memcpy(nb, m.u.peer_hello.nonce, sizeof nb);
  sw_proto_msg_free(&m);
  sw_msg_peer_auth good = { .id = 7 };
  assert_int_equal(sw_auth_proof(good.mac, secret, strlen(secret), SW_AUTH_PEER_CONNECTOR,
                                 h.nonce, nb), 0);
  assert_int_equal(sw_proto_encode_peer_auth(&b, 0, &good, &d), 0);
  peer_send(ok, &b);
  /* Then, and only then, the worker proves itself, as the acceptor. */
  peer_recv(ok, &m);
  assert_int_equal(m.h.type, SW_MSG_PEER_AUTH);
  assert_int_equal(m.u.peer_auth.id, 5);
  assert_int_equal(sw_auth_check(m.u.peer_auth.mac, secret, strlen(secret),
                                 SW_AUTH_PEER_ACCEPTOR, h.nonce, nb), 0);
  sw_proto_msg_free(&m);
  assert_int_equal(peer_closed(ok, 300), 0);
  close(ok);

  /* The worker is still there: it echoes the coordinator's heartbeat. */
  sw_msg_heartbeat hb = { sw_now_ms(), 0 };
  assert_int_equal(sw_proto_encode_heartbeat(&b, 0, &hb, &d), 0);
  fake_send(&f, &b);
  int echoed = 0;
  for (int i = 0; i < 10 && !echoed; i++) {
    assert_int_equal(fake_recv_any(&f, &m, 2000), 1);
    echoed = m.h.type == SW_MSG_HEARTBEAT && m.u.heartbeat.echo_ms == hb.time_ms;
    sw_proto_msg_free(&m);
  }
  assert_true(echoed);
  /* The silent one is closed once its handshake is 5 s overdue. */
  assert_int_equal(peer_closed(silent, 8000), 1);
  double waited = sw_now_ms() - silent_t0;
  print_message("  a silent stranger was closed after %.1f s\n", waited / 1000.0);
  assert_true(waited >= 4900);
  close(silent);
  sw_msgbuf_free(&b);
  fake_kill(&f);
  fake_close(&f);
}

static void
test_launch_errors(void **state)
{
  (void)state;
  pid_t pid;
  sw_diag d = { "" };
  assert_int_equal(sw_launch_local(&pid, "/nonexistent/worker", "127.0.0.1:9", NULL, 0, 1.0,
                                   secret, &d),
                   SW_ENOTFOUND);
  assert_int_equal(pid, -1);
  assert_non_null(strstr(d.msg, "cannot run /nonexistent/worker"));
  /* A file that is not executable: the exec fails in the child. */
  const char *path = sw_test_tmp_path(".noexec");
  sw_test_write_file(path, "x", 1);
  assert_int_equal(sw_launch_local(&pid, path, "127.0.0.1:9", NULL, 0, 1.0, secret, &d), SW_EIO);
  assert_non_null(strstr(d.msg, "cannot run"));
  remove(path);
  /* Bad arguments never reach a fork. */
  assert_int_equal(sw_launch_local(&pid, worker_path(), "127.0.0.1:9", NULL, 0, 1.0, "", &d),
                   SW_EINVAL);
  assert_int_equal(sw_launch_local(&pid, worker_path(), "127.0.0.1:9", NULL, 0, 1.0,
                                   "two\nlines", &d),
                   SW_EINVAL);
  assert_int_equal(sw_launch_local(&pid, worker_path(), "x;y", NULL, 0, 1.0, secret, &d),
                   SW_EINVAL);
  assert_int_equal(sw_launch_reap(getpid(), NULL, 0), SW_ENOTFOUND);

  /* The worker's own usage errors exit 2. */
  const char *bad[][3] = { { "--bogus", NULL, NULL },
                           { "--connect", "127.0.0.1:1", "--strip-level=10" },
                           { "--connect", "127.0.0.1:1", "--strip-level=fast" } };
  int st;
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    char *argv[] = { (char *)worker_path(), (char *)bad[i][0], (char *)bad[i][1],
                     (char *)bad[i][2], NULL };
    assert_int_equal(sw_launch_argv(&pid, argv, secret, &d), 0);
    assert_int_equal(sw_launch_reap(pid, &st, 1), 1);
    assert_true(WIFEXITED(st));
    assert_int_equal(WEXITSTATUS(st), 2);
  }

  /* The worker path: option, then $SHEARWARP_WORKER, then beside the
   * running program (here the test binary, which has no worker beside it). */
  char out[4096];
  assert_int_equal(sw_launch_worker_path(out, sizeof out, worker_path(), &d), 0);
  assert_string_equal(out, worker_path());
  setenv("SHEARWARP_WORKER", worker_path(), 1);
  assert_int_equal(sw_launch_worker_path(out, sizeof out, NULL, &d), 0);
  assert_string_equal(out, worker_path());
  setenv("SHEARWARP_WORKER", "/nonexistent/w", 1);
  assert_int_equal(sw_launch_worker_path(out, sizeof out, NULL, &d), SW_ENOTFOUND);
  assert_non_null(strstr(d.msg, "$SHEARWARP_WORKER"));
  unsetenv("SHEARWARP_WORKER");
  int r = sw_launch_worker_path(out, sizeof out, NULL, &d);
  assert_true(strlen(out) > 7 && strcmp(out + strlen(out) - 7, "/worker") == 0);
  if (r != 0)
    assert_non_null(strstr(d.msg, "beside the coordinator"));
}

static char *
slurp(const char *path)
{
  FILE *fp = fopen(path, "rb");
  assert_non_null(fp);
  char *buf = calloc(1, 65536);
  assert_non_null(buf);
  size_t n = fread(buf, 1, 65535, fp);
  buf[n] = '\0';
  fclose(fp);
  return buf;
}

/* sw_launch_ssh through a fake ssh that records its arguments, its
 * standard input and how a shell splits the remote command. */
static void
test_ssh_argv(void **state)
{
  (void)state;
  char out[4096], script_path[4096], script[16384];
  snprintf(out, sizeof out, "%s", sw_test_tmp_path(".ssh-out"));
  snprintf(script_path, sizeof script_path, "%s", sw_test_tmp_path(".fake-ssh"));
  int n = snprintf(script, sizeof script,
                   "#!/bin/sh\n"
                   "printf '%%s\\n' \"$@\" > '%s.args'\n"
                   "cat > '%s.stdin'\n"
                   "for last; do :; done\n"
                   "eval \"set -- $last\"\n"
                   "printf '%%s\\n' \"$@\" > '%s.words'\n",
                   out, out, out);
  sw_test_write_file(script_path, script, (size_t)n);
  chmod(script_path, 0700);
  setenv("SHEARWARP_SSH", script_path, 1);

  sw_host h = { "lab-ws01", "viz", 2 };
  pid_t pid;
  sw_diag d = { "" };
  assert_int_equal(sw_launch_ssh(&pid, &h, 1, "/opt/it's here/worker", "10.0.0.1:7000", 3,
                                 secret, &d), 0);
  int st;
  assert_int_equal(sw_launch_reap(pid, &st, 1), 1);
  assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
  char p[4200];
  snprintf(p, sizeof p, "%s.args", out);
  char *args = slurp(p);
  assert_string_equal(args, "-o\nBatchMode=yes\n-o\nConnectTimeout=10\n-o\nServerAliveInterval=2\n-o\nServerAliveCountMax=3\n-l\nviz\n--\nlab-ws01\n"
                            "'/opt/it'\\''s here/worker' '--connect' '10.0.0.1:7000' "
                            "'--heartbeat-ms' '100' '--peer-timeout-ms' '4000' "
                            "'--name' 'lab-ws01#1' '--threads' '3'\n");
  assert_null(strstr(args, secret));
  free(args);
  remove(p);
  snprintf(p, sizeof p, "%s.stdin", out);
  char *in = slurp(p);
  char want[256];
  snprintf(want, sizeof want, "%s\n", secret);
  assert_string_equal(in, want);
  free(in);
  remove(p);
  snprintf(p, sizeof p, "%s.words", out);
  char *words = slurp(p);
  assert_string_equal(words, "/opt/it's here/worker\n--connect\n10.0.0.1:7000\n"
                             "--heartbeat-ms\n100\n--peer-timeout-ms\n4000\n--name\n"
                             "lab-ws01#1\n--threads\n3\n");
  free(words);
  remove(p);

  /* No user, IPv6, default threads. */
  sw_host h6 = { "fe80::1", "", 1 };
  assert_int_equal(sw_launch_ssh(&pid, &h6, 0, "worker", "[fe80::2]:7000", 0, secret, &d), 0);
  assert_int_equal(sw_launch_reap(pid, &st, 1), 1);
  snprintf(p, sizeof p, "%s.args", out);
  args = slurp(p);
  assert_string_equal(args, "-o\nBatchMode=yes\n-o\nConnectTimeout=10\n-o\nServerAliveInterval=2\n-o\nServerAliveCountMax=3\n--\nfe80::1\n"
                            "'worker' '--connect' '[fe80::2]:7000' '--heartbeat-ms' '100' "
                            "'--peer-timeout-ms' '4000' '--name' 'fe80::1#0'\n");
  free(args);
  remove(p);
  snprintf(p, sizeof p, "%s.stdin", out);
  remove(p);
  snprintf(p, sizeof p, "%s.words", out);
  remove(p);

  /* Hosts and users that could reach a shell or ssh's options are refused. */
  sw_host bad1 = { "a;reboot", "", 1 }, bad2 = { "-oProxyCommand=x", "", 1 },
          bad3 = { "ok", "x y", 1 };
  assert_int_equal(sw_launch_ssh(&pid, &bad1, 0, "w", "1.2.3.4:5", 0, secret, &d), SW_EINVAL);
  assert_int_equal(sw_launch_ssh(&pid, &bad2, 0, "w", "1.2.3.4:5", 0, secret, &d), SW_EINVAL);
  assert_int_equal(sw_launch_ssh(&pid, &bad3, 0, "w", "1.2.3.4:5", 0, secret, &d), SW_EINVAL);
  assert_int_equal(sw_launch_ssh(&pid, &h, 0, "w\nx", "1.2.3.4:5", 0, secret, &d), SW_EINVAL);
  assert_int_equal(sw_launch_ssh(&pid, &h, 0, "w", "$(id):5", 0, secret, &d), SW_EINVAL);
  unsetenv("SHEARWARP_SSH");
  remove(script_path);
}

/* A worker's default threads follow its CPU quota (issue 11): cgroup v2
 * cpu.max and v1 cpu.cfs_quota_us / cpu.cfs_period_us of its own cgroup
 * and its parents, rounded up, never above the CPUs it has, at least 1. */
static void
mkdirs(const char *root, const char *rel)
{
  char p[8400], cmd[8500];
  snprintf(p, sizeof p, "%s/%s", root, rel);
  snprintf(cmd, sizeof cmd, "mkdir -p '%s'", p);
  assert_int_equal(system(cmd), 0);
}

static void
put(const char *root, const char *rel, const char *text)
{
  char p[8400];
  snprintf(p, sizeof p, "%s/%s", root, rel);
  sw_test_write_file(p, text, strlen(text));
}

static void
test_cpu_quota_threads(void **state)
{
  (void)state;
  long cores = sysconf(_SC_NPROCESSORS_ONLN);
  char root[4096];
  snprintf(root, sizeof root, "%s", sw_test_tmp_path(".cgroot"));
  mkdirs(root, "proc/self");
  /* No cgroup file: the cores, and no quota to report. */
  assert_int_equal(sw_cpus_allowed(root), (int)cores);
  assert_true(sw_cpus_quota(root) == 0.0);
  /* v2, half a core: 1. */
  mkdirs(root, "sys/fs/cgroup/lab/ws1");
  put(root, "proc/self/cgroup", "0::/lab/ws1\n");
  put(root, "sys/fs/cgroup/lab/ws1/cpu.max", "50000 100000\n");
  assert_int_equal(sw_cpus_allowed(root), 1);
  assert_true(fabs(sw_cpus_quota(root) - 0.5) < 1e-12);
  /* No limit there, but 1.5 cores on the parent: 2 (or the cores). */
  put(root, "sys/fs/cgroup/lab/ws1/cpu.max", "max 100000\n");
  put(root, "sys/fs/cgroup/lab/cpu.max", "150000 100000\n");
  assert_int_equal(sw_cpus_allowed(root), cores < 2 ? (int)cores : 2);
  assert_true(fabs(sw_cpus_quota(root) - 1.5) < 1e-12);
  /* v1 (the lab test bed's): 25% over a 4 ms period. */
  mkdirs(root, "sys/fs/cgroup/cpu/swlab1");
  put(root, "proc/self/cgroup", "4:memory:/x\n1:cpu:/swlab1\n0::/\n");
  put(root, "sys/fs/cgroup/cpu/swlab1/cpu.cfs_quota_us", "1000\n");
  put(root, "sys/fs/cgroup/cpu/swlab1/cpu.cfs_period_us", "4000\n");
  assert_int_equal(sw_cpus_allowed(root), 1);
  assert_true(fabs(sw_cpus_quota(root) - 0.25) < 1e-12);
  /* Changed mid-run (scripts/lab set): the next read sees it, also
   * through the files a worker keeps open (a FRAME's read is a pread). */
  sw_cpus_quota_files kept;
  sw_cpus_quota_open(&kept, root);
  assert_int_equal(kept.n, 1);
  assert_true(fabs(sw_cpus_quota_read(&kept) - 0.25) < 1e-12);
  put(root, "sys/fs/cgroup/cpu/swlab1/cpu.cfs_quota_us", "3000\n");
  assert_true(fabs(sw_cpus_quota(root) - 0.75) < 1e-12);
  assert_true(fabs(sw_cpus_quota_read(&kept) - 0.75) < 1e-12);
  put(root, "sys/fs/cgroup/cpu/swlab1/cpu.cfs_quota_us", "\n");
  assert_true(sw_cpus_quota_read(&kept) == 0.0);   /* unreadable: no quota, no crash */
  put(root, "sys/fs/cgroup/cpu/swlab1/cpu.cfs_quota_us", "3000\n");
  sw_cpus_quota_close(&kept);
  assert_int_equal(kept.n, 0);
  /* A garbled file is no quota, not a crash. */
  put(root, "sys/fs/cgroup/cpu/swlab1/cpu.cfs_quota_us", "lots\n");
  assert_true(sw_cpus_quota(root) == 0.0);
  put(root, "sys/fs/cgroup/cpu/swlab1/cpu.cfs_quota_us", "1000\n");
  /* v1 "cpu,cpuacct", no quota (-1): the cores. */
  mkdirs(root, "sys/fs/cgroup/cpu,cpuacct/a");
  put(root, "proc/self/cgroup", "2:cpu,cpuacct:/a\n");
  put(root, "sys/fs/cgroup/cpu,cpuacct/a/cpu.cfs_quota_us", "-1\n");
  put(root, "sys/fs/cgroup/cpu,cpuacct/a/cpu.cfs_period_us", "100000\n");
  assert_int_equal(sw_cpus_allowed(root), (int)cores);
  /* This process, for real: at least 1, at most the cores. */
  int n = sw_cpus_allowed(NULL);
  assert_true(n >= 1 && n <= cores);
  char cmd[8300];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", root);
  assert_int_equal(system(cmd), 0);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_frames_bit_identical),
    cmocka_unit_test(test_heartbeats_while_rendering),
    cmocka_unit_test(test_peer_timeout_given),
    cmocka_unit_test(test_wrong_secret),
    cmocka_unit_test(test_garbage_before_auth),
    cmocka_unit_test(test_hostile_after_auth),
    cmocka_unit_test(test_close_mid_message),
    cmocka_unit_test(test_bye_and_eof),
    cmocka_unit_test(test_peer_intruders),
    cmocka_unit_test(test_coordinator_proof),
    cmocka_unit_test(test_launch_errors),
    cmocka_unit_test(test_ssh_argv),
    cmocka_unit_test(test_cpu_quota_threads),
  };
  return cmocka_run_group_tests_name("worker (bin/worker over loopback)", tests, NULL, NULL);
}
