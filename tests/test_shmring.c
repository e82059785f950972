/* test_shmring.c: the shared-memory ring of strip bodies (sw_shmring.h)
 * and the STRIP and BAND messages that point into it (sw_proto_frame.h).
 * A body written on one side reads back the same on the other through a
 * second mapping of the same memfd (as a forked worker maps it); a full
 * ring refuses a body instead of overwriting one not yet read, and starts
 * again at the front once emptied; every position a lying worker could
 * claim (outside the ring, before the last body, not written yet) is an
 * error naming it; a fd that holds no ring is refused; non-finite floats
 * are found; the messages round trip and refuse a byte count that is not
 * their fields', and an unknown body kind. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "sw_proto.h"
#include "sw_shmring.h"
#include "sw_test.h"

/* The coordinator's ring and a worker's mapping of it (through a dup of
 * the fd, as the child inherits it). */
static void
pair(sw_shmring **coord, sw_shmring **worker, size_t size)
{
  sw_diag d = { "" };
  assert_int_equal(sw_shmring_create(coord, size, &d), 0);
  int fd = dup(sw_shmring_fd(*coord));
  assert_true(fd > 2);
  assert_int_equal(sw_shmring_attach(worker, fd, &d), 0);
  sw_shmring_close_fd(*coord);
  assert_int_equal(sw_shmring_size(*worker), sw_shmring_size(*coord));
}

static void
test_round_trip(void **state)
{
  (void)state;
  sw_shmring *c, *w;
  pair(&c, &w, 8192);
  const size_t size = sw_shmring_size(c);
  assert_true(size >= 8192);
  sw_diag d = { "" };
  /* Bodies of several sizes, each read back as written, in order; the
   * ring goes round many times. */
  uint64_t last = 0;
  for (int i = 0; i < 200; i++) {
    size_t n = 4 * (size_t)(1 + (i * 37) % 700);
    uint64_t pos;
    void *p;
    assert_int_equal(sw_shmring_reserve(w, n, &pos, &p), 0);
    assert_true(pos >= last);
    assert_int_equal((uintptr_t)p % 16, 0);
    for (size_t k = 0; k < n; k++)
      ((uint8_t *)p)[k] = (uint8_t)(i + k);
    sw_shmring_commit(w, pos + n);
    const void *q;
    assert_int_equal(sw_shmring_read(c, pos, n, &q, "STRIP", &d), 0);
    for (size_t k = 0; k < n; k++)
      assert_int_equal(((const uint8_t *)q)[k], (uint8_t)(i + k));
    sw_shmring_release(c, pos + n);
    last = pos + n;
    /* Emptied: the next body starts at the front again. */
    uint64_t next;
    assert_int_equal(sw_shmring_reserve(w, 4, &next, &p), 0);
    assert_int_equal(next % size, 0);
    sw_shmring_commit(w, next + 4);
    assert_int_equal(sw_shmring_read(c, next, 4, &q, "STRIP", &d), 0);
    sw_shmring_release(c, next + 4);
    last = next + 4;
  }
  assert_int_equal(sw_shmring_reads(c), 400);
  sw_shmring_free(w);
  sw_shmring_free(c);
  sw_shmring_free(NULL);
}

/* Bodies not yet read are never overwritten: a full ring says no (the
 * worker sends that body over TCP), and room comes back as bodies are
 * released. */
static void
test_full(void **state)
{
  (void)state;
  sw_shmring *c, *w;
  pair(&c, &w, 4096);
  const size_t size = sw_shmring_size(c);
  sw_diag d = { "" };
  uint64_t pos[64];
  void *p;
  int k = 0;
  while (k < 64 && sw_shmring_reserve(w, 1000, &pos[k], &p) == 0) {
    memset(p, k + 1, 1000);
    sw_shmring_commit(w, pos[k] + 1000);
    k++;
  }
  assert_true(k >= 1 && k < 64);
  assert_true((size_t)k * 1000 <= size);
  assert_int_equal(sw_shmring_reserve(w, size + 1, &pos[63], &p), 1);   /* never fits */
  /* Releasing the first makes room for one more, which does not touch the
   * bodies still unread. */
  const void *q;
  assert_int_equal(sw_shmring_read(c, pos[0], 1000, &q, "STRIP", &d), 0);
  sw_shmring_release(c, pos[0] + 1000);
  uint64_t more;
  assert_int_equal(sw_shmring_reserve(w, 1000, &more, &p), 0);
  memset(p, 0xee, 1000);
  sw_shmring_commit(w, more + 1000);
  for (int i = 1; i < k; i++) {
    assert_int_equal(sw_shmring_read(c, pos[i], 1000, &q, "STRIP", &d), 0);
    for (int b = 0; b < 1000; b++)
      assert_int_equal(((const uint8_t *)q)[b], (uint8_t)(i + 1));
    sw_shmring_release(c, pos[i] + 1000);
  }
  assert_int_equal(sw_shmring_read(c, more, 1000, &q, "STRIP", &d), 0);
  assert_int_equal(((const uint8_t *)q)[999], 0xee);
  sw_shmring_free(w);
  sw_shmring_free(c);
}

/* What a lying or broken worker could claim: each refused with a message,
 * nothing read. */
static void
test_lies(void **state)
{
  (void)state;
  sw_shmring *c, *w;
  pair(&c, &w, 4096);
  const uint64_t size = sw_shmring_size(c);
  sw_diag d = { "" };
  const void *q = (const void *)1;
  uint64_t pos;
  void *p;
  assert_int_equal(sw_shmring_reserve(w, 256, &pos, &p), 0);
  sw_shmring_commit(w, pos + 256);
  /* Outside the ring: past its end, wrapping, larger than it, empty. */
  assert_int_equal(sw_shmring_read(c, size - 8, 16, &q, "STRIP", &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "outside"));
  assert_null(q);
  assert_int_equal(sw_shmring_read(c, 5 * size - 4, 8, &q, "BAND", &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "BAND"));
  assert_int_equal(sw_shmring_read(c, 0, size + 4, &q, "STRIP", &d), SW_EPROTO);
  assert_int_equal(sw_shmring_read(c, 0, 0, &q, "STRIP", &d), SW_EPROTO);
  assert_int_equal(sw_shmring_read(c, UINT64_MAX - 3, 4, &q, "STRIP", &d), SW_EPROTO);
  /* Not written yet. */
  assert_int_equal(sw_shmring_read(c, pos, 512, &q, "STRIP", &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "not written"));
  assert_int_equal(sw_shmring_read(c, pos + 256, 4, &q, "STRIP", &d), SW_EPROTO);
  /* The true one reads; then one before its end is out of order. */
  assert_int_equal(sw_shmring_read(c, pos, 256, &q, "STRIP", &d), 0);
  sw_shmring_release(c, pos + 256);
  assert_int_equal(sw_shmring_read(c, pos, 256, &q, "STRIP", &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "before"));
  sw_shmring_free(w);
  sw_shmring_free(c);
}

/* A fd that is not a ring: refused (and closed), never mapped as one. */
static void
test_attach_refused(void **state)
{
  (void)state;
  sw_diag d = { "" };
  sw_shmring *r = (sw_shmring *)1;
  int fd = open("/dev/null", O_RDWR);
  assert_true(fd >= 0);
  assert_int_equal(sw_shmring_attach(&r, fd, &d), SW_EINVAL);
  assert_null(r);
  assert_int_equal(fcntl(fd, F_GETFD), -1);   /* closed */
  const char *path = sw_test_tmp_path(".notaring");
  static uint8_t junk[3 * 4096];
  memset(junk, 0x5a, sizeof junk);
  sw_test_write_file(path, junk, sizeof junk);
  fd = open(path, O_RDWR);
  assert_true(fd >= 0);
  assert_int_equal(sw_shmring_attach(&r, fd, &d), SW_EINVAL);
  assert_non_null(strstr(d.msg, "no strip ring"));
  unlink(path);
  assert_int_equal(sw_shmring_attach(&r, 1000, &d), SW_EIO);   /* no such fd */
  assert_int_equal(sw_shmring_create(&r, 16, &d), SW_ERANGE);
}

static void
test_finite(void **state)
{
  (void)state;
  float v[301];
  for (int i = 0; i < 301; i++)
    v[i] = (float)i * -1.5f + 1e-40f;
  assert_true(sw_shmring_finite(v, 301));
  assert_true(sw_shmring_finite(v, 0));
  const float bad[] = { INFINITY, -INFINITY, NAN };
  for (int b = 0; b < 3; b++)
    for (int at = 0; at < 301; at += 100) {
      float keep = v[at];
      v[at] = bad[b];
      assert_false(sw_shmring_finite(v, 301));
      v[at] = keep;
    }
  v[0] = 3.4028235e38f;   /* FLT_MAX is finite */
  assert_true(sw_shmring_finite(v, 301));
}

/* STRIP and BAND with their bodies in a ring: the fields round trip, the
 * body's place comes back, and a byte count that is not the fields' or an
 * unknown body kind is refused. */
static void
test_messages(void **state)
{
  (void)state;
  sw_diag d = { "" };
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  sw_msg_strip st = { .v0 = 3, .v1 = 9, .width = 17, .channels = 3, .render_ms = 1.5,
                      .samples = 99, .cpu_ms = 1.25, .cpu_share = 1.0 };
  assert_int_equal(sw_proto_strip_bytes(&st, &d), 4 * 6 * 17 * 3);
  assert_int_equal(sw_proto_encode_strip_shm(&b, 42, &st, 123456, &d), 0);
  sw_msg_header h;
  assert_int_equal(sw_wire_parse_header(b.p, &h, &d), 0);
  const uint8_t *pl = b.p + SW_PROTO_HEADER_SIZE;
  sw_msg_strip out;
  assert_int_equal(sw_proto_decode_strip(&out, pl, h.length, &d), 0);
  assert_int_equal(out.body, SW_STRIP_BODY_SHM);
  assert_int_equal(out.shm_pos, 123456);
  assert_null(out.data);
  assert_int_equal(out.v0, 3);
  assert_int_equal(out.v1, 9);
  assert_int_equal(out.samples, 99);
  sw_proto_strip_free(&out);
  /* The byte count (the last 8 bytes) off by 4, and a body coding of 4
   * (3 is run-coded since protocol 7). */
  uint8_t *copy = malloc(h.length);
  memcpy(copy, pl, h.length);
  copy[h.length - 8] ^= 4;
  assert_int_equal(sw_proto_decode_strip(&out, copy, h.length, &d), SW_EPARSE);
  assert_non_null(strstr(d.msg, "body of"));
  memcpy(copy, pl, h.length);
  copy[13] = 4;
  assert_int_equal(sw_proto_decode_strip(&out, copy, h.length, &d), SW_EPARSE);
  assert_non_null(strstr(d.msg, "body coding 4"));
  assert_int_equal(sw_proto_decode_strip(&out, pl, h.length - 1, &d) != 0, 1);
  free(copy);
  sw_msgbuf_clear(&b);

  /* A BAND: its body written by sw_proto_band_body is its border rows then
   * each row's run, as the TCP body is. */
  enum { W = 8, H = 5, CH = 2 };
  float image[W * H * CH], border[2 * 6 * CH];
  for (int i = 0; i < W * H * CH; i++)
    image[i] = (float)i;
  for (int i = 0; i < 2 * 6 * CH; i++)
    border[i] = -(float)i;
  sw_band_run runs[2] = { { 1, 4 }, { 0, 8 } };
  sw_msg_band bm = { .strip = { .v0 = 2, .v1 = 5, .width = 6, .channels = CH },
                     .image_width = W, .image_height = H, .y0 = 2, .y1 = 4, .runs = runs,
                     .border = border, .image = image };
  size_t nb = sw_proto_band_bytes(&bm, &d);
  assert_int_equal(nb, 4 * (2 * 6 * CH + (3 + 8) * CH));
  float body[(2 * 6 + 3 + 8) * CH];
  sw_proto_band_body(&bm, body);
  assert_memory_equal(body, border, sizeof border);
  assert_memory_equal(body + 2 * 6 * CH, image + (2 * W + 1) * CH, 3 * CH * sizeof(float));
  assert_memory_equal(body + (2 * 6 + 3) * CH, image + 3 * W * CH, 8 * CH * sizeof(float));
  assert_int_equal(sw_proto_encode_band_shm(&b, 7, &bm, 4096, &d), 0);
  assert_int_equal(sw_wire_parse_header(b.p, &h, &d), 0);
  sw_msg_band bo;
  assert_int_equal(sw_proto_decode_band(&bo, b.p + SW_PROTO_HEADER_SIZE, h.length, &d), 0);
  assert_int_equal(bo.strip.body, SW_STRIP_BODY_SHM);
  assert_int_equal(bo.strip.shm_pos, 4096);
  assert_null(bo.border);
  assert_int_equal(bo.y1 - bo.y0, 2);
  assert_int_equal(bo.runs[1].x1, 8);
  sw_proto_band_free(&bo);
  sw_msgbuf_free(&b);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_round_trip),   cmocka_unit_test(test_full),
    cmocka_unit_test(test_lies),         cmocka_unit_test(test_attach_refused),
    cmocka_unit_test(test_finite),       cmocka_unit_test(test_messages),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
