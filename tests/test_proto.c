/* test_proto.c: the wire protocol (sw_proto.h).  Every message type round
 * trips (ROWS with real rows of a phantom's encodings, shaded and not, depth
 * 1 and 2); every truncation of every message fails cleanly; oversized,
 * foreign and unknown headers are refused from the header alone; corrupt and
 * over-inflating ("zip bomb") bodies are refused; field validation; the
 * stream decoder gives the same messages whatever the chunking; the
 * connection state machine refuses out-of-order and unauthenticated
 * messages. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <zlib.h>

#include "sw_test.h"
#include "sw_classify.h"
#include "sw_le.h"
#include "sw_proto.h"
#include "sw_tf.h"
#include "sw_volume.h"

/* ---- Fixtures -------------------------------------------------------------- */

typedef struct fixture {
  sw_volume *vol;
  sw_tf *tf;
  sw_classifier cls;
} fixture;

static const char tf_text[] = "0 0 0\n40 0 0.1\n90 0.3 0.6\n180 0.8 0.9\n255 1 1\n";

static void
fixture_init(fixture *fx, size_t n)
{
  sw_diag d = { "" };
  memset(fx, 0, sizeof *fx);
  assert_int_equal(sw_volume_phantom(&fx->vol, n, &d), 0);
  assert_int_equal(sw_tf_parse(&fx->tf, tf_text, strlen(tf_text), "t.tf", &d), 0);
  assert_int_equal(sw_classifier_init(&fx->cls, fx->vol, fx->tf, 256, &d), 0);
}

static void
fixture_free(fixture *fx)
{
  sw_classifier_destroy(&fx->cls);
  sw_tf_free(fx->tf);
  sw_volume_free(fx->vol);
}

static void
scene_of(sw_msg_scene *m, const fixture *fx, int shade, int depth)
{
  memset(m, 0, sizeof *m);
  for (int a = 0; a < 3; a++) {
    m->dims[a] = (uint32_t)fx->vol->dims[a];
    m->spacing[a] = 1.0 + 0.25 * a;
  }
  m->type = fx->vol->type;
  sw_proto_scene_set_classifier(m, &fx->cls);
  m->shade = shade;
  m->depth = depth;
  m->substeps = depth == 2 ? 3 : 1;
  m->stop_alpha = 0.995;
  m->supersample = 1.5;
}

/* The payload of the single message in b, checked through the header. */
static const uint8_t *
only_message(const sw_msgbuf *b, sw_msg_header *h)
{
  sw_diag d = { "" };
  assert_true(b->n >= SW_PROTO_HEADER_SIZE);
  int err = sw_wire_parse_header(b->p, h, &d);
  if (err)
    fail_msg("header: %s", d.msg);
  assert_int_equal(b->n, SW_PROTO_HEADER_SIZE + h->length);
  return b->p + SW_PROTO_HEADER_SIZE;
}

static void
decode_ok(const sw_msgbuf *b, sw_msg *m)
{
  sw_msg_header h;
  const uint8_t *p = only_message(b, &h);
  sw_diag d = { "" };
  int err = sw_proto_decode(m, &h, p, &d);
  if (err)
    fail_msg("decode %s: %s (%s)", sw_wire_type_name(h.type), sw_err_name(err), d.msg);
}

/* Decodes the payload of b cut to every shorter length, each prefix in its
 * own exact-size allocation (so that a sanitizer sees any over-read); each
 * must fail with SW_ETRUNC or SW_EPARSE. */
static void
check_truncations(const sw_msgbuf *b, size_t step)
{
  sw_msg_header h;
  const uint8_t *p = only_message(b, &h);
  for (size_t len = 0; len < h.length; len += (len + step < h.length ? step : 1)) {
    uint8_t *cut = malloc(len ? len : 1);
    assert_non_null(cut);
    memcpy(cut, p, len);
    sw_msg_header hc = h;
    hc.length = (uint32_t)len;
    sw_msg m;
    sw_diag d = { "" };
    int err = sw_proto_decode(&m, &hc, cut, &d);
    if (err != SW_ETRUNC && err != SW_EPARSE)
      fail_msg("%s cut to %zu of %lu bytes: %s (%s)", sw_wire_type_name(h.type), len,
               (unsigned long)h.length, sw_err_name(err), d.msg);
    free(cut);
  }
}

/* ---- Framing --------------------------------------------------------------- */

static void
put_header(uint8_t hdr[16], uint32_t magic, uint16_t version, uint16_t type, uint32_t length)
{
  for (int i = 0; i < 4; i++) {
    hdr[i] = (uint8_t)(magic >> (8 * i));
    hdr[8 + i] = (uint8_t)(length >> (8 * i));
    hdr[12 + i] = (uint8_t)(7u >> (8 * i));
  }
  hdr[4] = (uint8_t)version;
  hdr[5] = (uint8_t)(version >> 8);
  hdr[6] = (uint8_t)type;
  hdr[7] = (uint8_t)(type >> 8);
}

static void
test_header(void **state)
{
  (void)state;
  uint8_t hdr[16];
  sw_msg_header h;
  sw_diag d = { "" };
  /* The magic is "SWP1" on the wire. */
  put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, SW_MSG_BYE, 0);
  assert_memory_equal(hdr, "SWP1", 4);
  assert_int_equal(sw_wire_parse_header(hdr, &h, &d), 0);
  assert_int_equal(h.type, SW_MSG_BYE);
  assert_int_equal(h.id, 7);

  put_header(hdr, 0x31505754, 1, SW_MSG_BYE, 0);
  assert_int_equal(sw_wire_parse_header(hdr, &h, &d), SW_EPROTO);
  put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION + 1, SW_MSG_BYE, 0);
  assert_int_equal(sw_wire_parse_header(hdr, &h, &d), SW_EPROTO);
  /* Version 1 (the handshake whose proofs could be reflected) is refused. */
  put_header(hdr, SW_PROTO_MAGIC, 1, SW_MSG_BYE, 0);
  assert_int_equal(sw_wire_parse_header(hdr, &h, &d), SW_EPROTO);
  put_header(hdr, SW_PROTO_MAGIC, 0, SW_MSG_BYE, 0);
  assert_int_equal(sw_wire_parse_header(hdr, &h, &d), SW_EPROTO);
  const uint16_t bad_types[] = { SW_MSG_UNKNOWN, SW_MSG_LAST, SW_MSG_LAST + 1, 0xffff };
  for (size_t i = 0; i < sizeof bad_types / sizeof *bad_types; i++) {
    put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, bad_types[i], 0);
    assert_int_equal(sw_wire_parse_header(hdr, &h, &d), SW_EPARSE);
  }
  /* Each type's maximum is accepted and one more byte is not; lengths under
   * the minimum (a short AUTH) are refused too. */
  for (int t = SW_MSG_UNKNOWN + 1; t < SW_MSG_LAST; t++) {
    uint32_t max = sw_wire_max_payload(t);
    put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, (uint16_t)t, max);
    assert_int_equal(sw_wire_parse_header(hdr, &h, &d), 0);
    put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, (uint16_t)t, max + 1);
    assert_int_equal(sw_wire_parse_header(hdr, &h, &d), SW_ETOOBIG);
    put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, (uint16_t)t, 0xffffffffu);
    assert_int_equal(sw_wire_parse_header(hdr, &h, &d), SW_ETOOBIG);
    if (sw_wire_min_payload(t) > 0) {
      put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, (uint16_t)t, sw_wire_min_payload(t) - 1);
      assert_int_equal(sw_wire_parse_header(hdr, &h, &d), SW_EPARSE);
    }
    assert_string_not_equal(sw_wire_type_name(t), "UNKNOWN");
  }
  assert_true(sw_wire_max_payload(SW_MSG_HELLO) <= 256);
  assert_true(sw_wire_max_payload(SW_MSG_FRAME) <= 1024 * 1024);
  assert_true(sw_wire_max_payload(SW_MSG_STRIP) <= 256u * 1024 * 1024);
  assert_true(sw_wire_max_payload(SW_MSG_ROWS) <= 1024u * 1024 * 1024);
  assert_int_equal(sw_wire_max_payload(SW_MSG_LAST), 0);
  assert_string_equal(sw_wire_type_name(-1), "UNKNOWN");
}

static void
test_writer_reader(void **state)
{
  (void)state;
  sw_msgbuf b;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);
  /* A put outside a message is an error; so is finish without begin. */
  assert_int_equal(sw_msgbuf_put_u8(&b, 1), SW_EINVAL);
  b.err = 0;
  assert_int_equal(sw_msgbuf_finish(&b, &d), SW_EINVAL);
  assert_int_equal(sw_msgbuf_begin(&b, SW_MSG_LAST, 0), SW_EINVAL);

  /* A payload over the type's bounds is refused and leaves nothing behind. */
  assert_int_equal(sw_proto_encode_empty(&b, SW_MSG_BYE, 1, &d), 0);
  size_t one = b.n;
  assert_int_equal(sw_msgbuf_begin(&b, SW_MSG_AUTH_FAIL, 2), 0);
  sw_msgbuf_put_u32(&b, 5);
  assert_int_equal(sw_msgbuf_finish(&b, &d), SW_ETOOBIG);
  assert_int_equal(b.n, one);
  assert_int_equal(sw_msgbuf_begin(&b, SW_MSG_AUTH, 3), 0);
  sw_msgbuf_put_u32(&b, 5);
  assert_int_equal(sw_msgbuf_finish(&b, &d), SW_EINVAL);
  assert_int_equal(b.n, one);

  /* Values round trip through put and get, little-endian. */
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_msgbuf_begin(&b, SW_MSG_ROWS, 9), 0);
  sw_msgbuf_put_u8(&b, 0xab);
  sw_msgbuf_put_u16(&b, 0x1234);
  sw_msgbuf_put_u32(&b, 0xdeadbeef);
  sw_msgbuf_put_u64(&b, 0x0102030405060708ull);
  sw_msgbuf_put_i32(&b, -5);
  sw_msgbuf_put_f32(&b, -1.5f);
  sw_msgbuf_put_f64(&b, 3.25);
  sw_msgbuf_put_bytes(&b, "xyz", 3);
  assert_int_equal(sw_msgbuf_finish(&b, &d), 0);
  assert_int_equal(b.p[16 + 1], 0x34);
  assert_int_equal(b.p[16 + 3], 0xef);
  sw_rd r;
  sw_rd_init(&r, b.p + 16, b.n - 16);
  uint8_t u8;
  uint16_t u16;
  uint32_t u32;
  uint64_t u64;
  int32_t i32;
  float f32;
  double f64;
  char xyz[3];
  sw_rd_get_u8(&r, &u8);
  sw_rd_get_u16(&r, &u16);
  sw_rd_get_u32(&r, &u32);
  sw_rd_get_u64(&r, &u64);
  sw_rd_get_i32(&r, &i32);
  sw_rd_get_f32(&r, &f32);
  sw_rd_get_f64(&r, &f64);
  sw_rd_get_bytes(&r, xyz, 3);
  assert_int_equal(r.err, 0);
  assert_int_equal(sw_rd_left(&r), 0);
  assert_true(u8 == 0xab && u16 == 0x1234 && u32 == 0xdeadbeef);
  assert_true(u64 == 0x0102030405060708ull && i32 == -5 && f32 == -1.5f && f64 == 3.25);
  assert_memory_equal(xyz, "xyz", 3);
  /* Past the end: SW_ETRUNC, zero, and it sticks. */
  assert_int_equal(sw_rd_get_u32(&r, &u32), SW_ETRUNC);
  assert_int_equal(u32, 0);
  assert_null(sw_rd_get_ptr(&r, 0));
  sw_rd_init(&r, b.p + 16, 3);
  assert_int_equal(sw_rd_get_u32(&r, &u32), SW_ETRUNC);
  assert_int_equal(sw_rd_get_u8(&r, &u8), SW_ETRUNC);
  assert_int_equal(u8, 0);
  sw_msgbuf_free(&b);
}

/* ---- Round trips ----------------------------------------------------------- */

static void
test_small_messages(void **state)
{
  (void)state;
  sw_msgbuf b;
  sw_msg m;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);

  sw_msg_hello hello = { SW_PROTO_VERSION, "lab-pc-07:2", 4, 8, 2.5, { 0 } };
  for (int i = 0; i < SW_PROTO_NONCE_SIZE; i++)
    hello.nonce[i] = (uint8_t)(11 * i + 5);
  assert_int_equal(sw_proto_encode_hello(&b, 1, &hello, &d), 0);
  decode_ok(&b, &m);
  assert_int_equal(m.h.type, SW_MSG_HELLO);
  assert_string_equal(m.u.hello.name, "lab-pc-07:2");
  assert_true(m.u.hello.cores == 4 && m.u.hello.threads == 8 && m.u.hello.slow == 2.5);
  assert_memory_equal(m.u.hello.nonce, hello.nonce, SW_PROTO_NONCE_SIZE);
  check_truncations(&b, 1);
  sw_proto_msg_free(&m);
  sw_msgbuf_clear(&b);
  /* A longest name fits the HELLO bound. */
  memset(hello.name, 'n', SW_PROTO_NAME_MAX);
  hello.name[SW_PROTO_NAME_MAX] = '\0';
  assert_int_equal(sw_proto_encode_hello(&b, 1, &hello, &d), 0);
  decode_ok(&b, &m);
  assert_int_equal(strlen(m.u.hello.name), SW_PROTO_NAME_MAX);
  sw_msgbuf_clear(&b);
  strcpy(hello.name, "");
  assert_int_equal(sw_proto_encode_hello(&b, 1, &hello, &d), SW_EINVAL);
  strcpy(hello.name, "tab\there");
  assert_int_equal(sw_proto_encode_hello(&b, 1, &hello, &d), SW_EINVAL);
  assert_int_equal(b.n, 0);

  sw_msg_challenge ch;
  for (int i = 0; i < 32; i++)
    ch.nonce[i] = (uint8_t)(i * 7 + 1);
  assert_int_equal(sw_proto_encode_challenge(&b, 2, &ch, &d), 0);
  decode_ok(&b, &m);
  assert_memory_equal(m.u.challenge.nonce, ch.nonce, 32);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);

  sw_msg_auth au;
  for (int i = 0; i < 32; i++)
    au.mac[i] = (uint8_t)(255 - i);
  assert_int_equal(sw_proto_encode_auth(&b, 3, &au, &d), 0);
  decode_ok(&b, &m);
  assert_memory_equal(m.u.auth.mac, au.mac, 32);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);

  const int empties[] = { SW_MSG_AUTH_FAIL, SW_MSG_BYE };
  for (int i = 0; i < 2; i++) {
    assert_int_equal(sw_proto_encode_empty(&b, empties[i], 4, &d), 0);
    decode_ok(&b, &m);
    assert_int_equal(m.h.type, empties[i]);
    assert_int_equal(m.h.id, 4);
    sw_msgbuf_clear(&b);
  }
  assert_int_equal(sw_proto_encode_empty(&b, SW_MSG_HELLO, 4, &d), SW_EINVAL);

  sw_msg_heartbeat hb = { 12345.678, 12000.5 };
  assert_int_equal(sw_proto_encode_heartbeat(&b, 5, &hb, &d), 0);
  decode_ok(&b, &m);
  assert_true(m.u.heartbeat.time_ms == hb.time_ms && m.u.heartbeat.echo_ms == hb.echo_ms);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);

  sw_msg_calibrate cal = { 64, 128, 96, 3, 30.0, -20.0, 1 };
  assert_int_equal(sw_proto_encode_calibrate(&b, 6, &cal, &d), 0);
  decode_ok(&b, &m);
  assert_true(m.u.calibrate.phantom_n == 64 && m.u.calibrate.width == 128 &&
              m.u.calibrate.height == 96 && m.u.calibrate.repeats == 3);
  assert_true(m.u.calibrate.azimuth == 30.0 && m.u.calibrate.elevation == -20.0 &&
              m.u.calibrate.shade == 1);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);
  cal.repeats = 0;
  assert_int_equal(sw_proto_encode_calibrate(&b, 6, &cal, &d), SW_ERANGE);

  sw_msg_calibrate_result cr = { 41.5, 1234567890123ull };
  assert_int_equal(sw_proto_encode_calibrate_result(&b, 7, &cr, &d), 0);
  decode_ok(&b, &m);
  assert_true(m.u.calibrate_result.ms == 41.5 && m.u.calibrate_result.samples == cr.samples);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);

  sw_msg_error er = { SW_EAUTH, "authentication failed for lab-pc-07" };
  assert_int_equal(sw_proto_encode_error(&b, 8, &er, &d), 0);
  decode_ok(&b, &m);
  assert_int_equal(m.u.error.code, SW_EAUTH);
  assert_string_equal(m.u.error.text, er.text);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);
  memset(er.text, 'e', SW_PROTO_TEXT_MAX);
  er.text[SW_PROTO_TEXT_MAX] = '\0';
  assert_int_equal(sw_proto_encode_error(&b, 8, &er, &d), 0);
  decode_ok(&b, &m);
  assert_int_equal(strlen(m.u.error.text), SW_PROTO_TEXT_MAX);
  sw_msgbuf_clear(&b);
  er.text[0] = '\0';
  assert_int_equal(sw_proto_encode_error(&b, 8, &er, &d), 0);
  decode_ok(&b, &m);
  assert_string_equal(m.u.error.text, "");
  sw_msgbuf_free(&b);
}

static void
test_scene(void **state)
{
  (void)state;
  fixture fx;
  fixture_init(&fx, 12);
  sw_msgbuf b;
  sw_msg m;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);
  sw_msg_scene sc;
  scene_of(&sc, &fx, 1, 2);
  assert_int_equal(sw_proto_encode_scene(&b, 11, &sc, &d), 0);
  decode_ok(&b, &m);
  const sw_msg_scene *o = &m.u.scene;
  assert_memory_equal(o->dims, sc.dims, sizeof sc.dims);
  assert_memory_equal(o->spacing, sc.spacing, sizeof sc.spacing);
  assert_true(o->type == sc.type && o->channels == sc.channels && o->bins == sc.bins);
  assert_true(o->vmin == sc.vmin && o->qscale == sc.qscale && o->qmax == sc.qmax);
  assert_true(o->tscale == sc.tscale && o->shade == 1 && o->depth == 2 && o->substeps == 3);
  assert_true(o->stop_alpha == sc.stop_alpha && o->supersample == sc.supersample);
  assert_memory_equal(o->alpha, sc.alpha, sc.bins * sizeof *sc.alpha);
  assert_memory_equal(o->color, sc.color, sc.bins * (size_t)sc.channels * sizeof *sc.color);

  /* The worker's classifier is the coordinator's, nz tables included. */
  sw_classifier c2;
  assert_int_equal(sw_proto_scene_classifier(&c2, o, &d), 0);
  assert_int_equal(c2.qmax, fx.cls.qmax);
  assert_memory_equal(c2.nz_prefix, fx.cls.nz_prefix, (fx.cls.bins + 1) * sizeof *c2.nz_prefix);
  assert_memory_equal(c2.nz_lo, fx.cls.nz_lo, (fx.cls.qmax + 1) * sizeof *c2.nz_lo);
  assert_memory_equal(c2.nz_hi, fx.cls.nz_hi, (fx.cls.qmax + 1) * sizeof *c2.nz_hi);
  sw_classifier_destroy(&c2);
  sw_proto_msg_free(&m);
  check_truncations(&b, 7);

  /* Field validation on the wire: patch the encoded payload. */
  sw_msg_header h;
  uint8_t *p = (uint8_t *)(uintptr_t)only_message(&b, &h);
  struct { size_t off; uint8_t val; int err; } patches[] = {
    { 36, 0, SW_ERANGE },     /* scalar type unknown */
    { 37, 2, SW_ERANGE },     /* two channels */
    { 38, 2, SW_ERANGE },     /* shade 2 */
    { 39, 3, SW_ERANGE },     /* depth 3 */
    { 46, 0xff, SW_EPARSE },  /* qmax changed: tscale no longer matches */
  };
  for (size_t i = 0; i < sizeof patches / sizeof *patches; i++) {
    uint8_t old = p[patches[i].off];
    p[patches[i].off] = patches[i].val;
    assert_int_equal(sw_proto_decode(&m, &h, p, &d), patches[i].err);
    p[patches[i].off] = old;
  }
  /* alpha[0] = NaN, then 2. */
  double bad[2] = { NAN, 2.0 };
  for (int i = 0; i < 2; i++) {
    uint8_t old[8];
    memcpy(old, p + 86, 8);
    memcpy(p + 86, &bad[i], 8);   /* little-endian host, as the CI machines */
    assert_int_equal(sw_proto_decode(&m, &h, p, &d), SW_ERANGE);
    memcpy(p + 86, old, 8);
  }
  sw_msgbuf_clear(&b);
  sc.supersample = 0.5;
  assert_int_equal(sw_proto_encode_scene(&b, 11, &sc, &d), SW_ERANGE);
  sc.supersample = 1;
  sc.dims[0] = 0;
  assert_int_equal(sw_proto_encode_scene(&b, 11, &sc, &d), SW_ERANGE);
  assert_int_equal(b.n, 0);
  sw_msgbuf_free(&b);
  fixture_free(&fx);
}

/* Checks decoded rows against the encoding they came from, exactly. */
static void
check_rows_equal(const sw_msg_rows *o, const sw_encoding *e, const uint32_t *index,
                 size_t count, int grad)
{
  assert_int_equal(o->axis, e->axis);
  assert_int_equal(o->depth, e->depth);
  assert_int_equal(o->grad, grad);
  for (int a = 0; a < 3; a++)
    assert_int_equal(o->n[a], e->n[a]);
  assert_int_equal(o->count, count);
  for (size_t i = 0; i < count; i++) {
    const sw_enc_row *a = &o->rows[i], *x = &e->rows[index[i]];
    assert_int_equal(o->index[i], index[i]);
    assert_int_equal(a->nruns, x->nruns);
    assert_int_equal(a->ncols, x->ncols);
    if (x->nruns == 0) {
      assert_null(a->runs);
      assert_null(a->codes);
      assert_null(a->norm);
      assert_null(a->glen);
      continue;
    }
    assert_memory_equal(a->runs, x->runs, x->nruns * sizeof *x->runs);
    /* A decoded row's sides lie one after another (off NULL), the
     * encoding's in shared voxel rows: the columns they read are the same. */
    assert_null(a->off);
    sw_test_row_cols_equal(a, o->depth, x, e->depth, grad);
    if (!grad) {
      assert_null(a->norm);
      assert_null(a->glen);
    }
  }
}

static void
test_rows(void **state)
{
  (void)state;
  fixture fx;
  fixture_init(&fx, 14);
  sw_msgbuf b;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);
  for (int axis = 0; axis < 3; axis++) {
    for (int depth = 1; depth <= 2; depth++) {
      for (int shade = 0; shade <= 1; shade++) {
        sw_encoding *e = NULL;
        assert_int_equal(sw_encoding_build(&e, fx.vol, &fx.cls, axis, depth, shade, &d), 0);
        assert_true(e->active_cells > 0);
        /* Every row, then every third row (a partition's update). */
        uint32_t *index = malloc(e->nrows * sizeof *index);
        assert_non_null(index);
        for (int pass = 0; pass < 2; pass++) {
          size_t count = 0;
          for (size_t r = 0; r < e->nrows; r += pass ? 3 : 1)
            index[count++] = (uint32_t)r;
          sw_msgbuf_clear(&b);
          assert_int_equal(sw_proto_encode_rows(&b, 21, e, index, count, shade,
                                                pass ? 1 : Z_DEFAULT_COMPRESSION, &d), 0);
          sw_msg m;
          decode_ok(&b, &m);
          check_rows_equal(&m.u.rows, e, index, count, shade);
          sw_msg_scene sc;
          scene_of(&sc, &fx, shade, depth);
          assert_int_equal(sw_proto_rows_check(&m.u.rows, &sc, &d), 0);
          sc.shade = !shade;
          assert_int_equal(sw_proto_rows_check(&m.u.rows, &sc, &d), SW_EPARSE);
          sc.shade = shade;
          sc.dims[axis] += 1;
          assert_int_equal(sw_proto_rows_check(&m.u.rows, &sc, &d), SW_EPARSE);
          sc.dims[axis] -= 1;
          sc.qmax = 10;   /* codes above it would index past the tables */
          assert_int_equal(sw_proto_rows_check(&m.u.rows, &sc, &d), SW_ERANGE);
          sw_proto_msg_free(&m);
        }
        /* Truncations of a small set of rows, at every length. */
        size_t count = 0;
        for (size_t r = e->nrows / 2; r < e->nrows && count < 6; r++)
          if (e->rows[r].nruns)
            index[count++] = (uint32_t)r;
        sw_msgbuf_clear(&b);
        assert_int_equal(sw_proto_encode_rows(&b, 22, e, index, count, shade, 6, &d), 0);
        check_truncations(&b, 1);

        /* The encoder refuses what the decoder would. */
        uint32_t bad_idx[2] = { 3, 3 };
        assert_int_equal(sw_proto_encode_rows(&b, 22, e, bad_idx, 2, shade, 6, &d), SW_EINVAL);
        bad_idx[0] = (uint32_t)e->nrows;
        assert_int_equal(sw_proto_encode_rows(&b, 22, e, bad_idx, 1, shade, 6, &d), SW_EINVAL);
        if (!shade && e->active_cells)
          assert_int_equal(sw_proto_encode_rows(&b, 22, e, index, count, 1, 6, &d), SW_EINVAL);
        free(index);
        sw_encoding_free(e);
      }
    }
  }
  /* No rows at all is a valid (empty) update. */
  sw_encoding *e = NULL;
  assert_int_equal(sw_encoding_build(&e, fx.vol, &fx.cls, 2, 1, 0, &d), 0);
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_proto_encode_rows(&b, 23, e, NULL, 0, 0, 6, &d), 0);
  sw_msg m;
  decode_ok(&b, &m);
  assert_int_equal(m.u.rows.count, 0);
  sw_proto_msg_free(&m);
  sw_encoding_free(e);
  sw_msgbuf_free(&b);
  fixture_free(&fx);
}

static void
test_drop_frame_strip(void **state)
{
  (void)state;
  sw_msgbuf b;
  sw_msg m;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);

  uint32_t idx[] = { 0, 5, 6, 1000 };
  sw_msg_drop_rows dr = { 1, 4, idx };
  assert_int_equal(sw_proto_encode_drop_rows(&b, 31, &dr, &d), 0);
  decode_ok(&b, &m);
  assert_int_equal(m.u.drop_rows.axis, 1);
  assert_int_equal(m.u.drop_rows.count, 4);
  assert_memory_equal(m.u.drop_rows.index, idx, sizeof idx);
  sw_proto_msg_free(&m);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);
  idx[2] = 5;
  assert_int_equal(sw_proto_encode_drop_rows(&b, 31, &dr, &d), SW_EINVAL);

  sw_strip_range strips[] = { { 0, 10 }, { 10, 17 }, { 40, 300 } };
  sw_msg_frame fr = { .view = { 33.5, -12.25, 256, 200, 1.25 }, .axis = 2, .nstrips = 3,
                      .strips = strips };
  assert_int_equal(sw_proto_encode_frame(&b, 77, &fr, &d), 0);
  decode_ok(&b, &m);
  assert_int_equal(m.h.id, 77);
  assert_true(m.u.frame.view.azimuth == 33.5 && m.u.frame.view.elevation == -12.25);
  assert_true(m.u.frame.view.width == 256 && m.u.frame.view.height == 200);
  assert_true(m.u.frame.view.zoom == 1.25 && m.u.frame.axis == 2);
  assert_int_equal(m.u.frame.nstrips, 3);
  assert_memory_equal(m.u.frame.strips, strips, sizeof strips);
  sw_proto_msg_free(&m);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);
  strips[1].v0 = 9;   /* overlaps the first */
  assert_int_equal(sw_proto_encode_frame(&b, 77, &fr, &d), SW_EPARSE);
  strips[1].v0 = 17;  /* empty */
  assert_int_equal(sw_proto_encode_frame(&b, 77, &fr, &d), SW_EPARSE);
  strips[1].v0 = 10;
  fr.view.zoom = NAN;
  assert_int_equal(sw_proto_encode_frame(&b, 77, &fr, &d), SW_ERANGE);
  fr.view.zoom = 1;
  fr.nstrips = 0;
  assert_int_equal(sw_proto_encode_frame(&b, 78, &fr, &d), 0);
  decode_ok(&b, &m);
  assert_int_equal(m.u.frame.nstrips, 0);
  sw_proto_msg_free(&m);
  sw_msgbuf_clear(&b);
  /* Partial frames (m1 layers, m2 rows) carry their range. */
  fr.nstrips = 1;
  fr.mode = SW_FRAME_LAYERS;
  fr.lo = 3;
  fr.hi = 9;
  assert_int_equal(sw_proto_encode_frame(&b, 79, &fr, &d), 0);
  decode_ok(&b, &m);
  assert_true(m.u.frame.mode == SW_FRAME_LAYERS && m.u.frame.lo == 3 && m.u.frame.hi == 9);
  sw_proto_msg_free(&m);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);
  fr.mode = SW_FRAME_ROWS;
  fr.hi = 3;   /* empty range */
  assert_int_equal(sw_proto_encode_frame(&b, 80, &fr, &d), SW_ERANGE);
  fr.mode = 7;
  assert_int_equal(sw_proto_encode_frame(&b, 80, &fr, &d), SW_ERANGE);
  fr.mode = SW_FRAME_SHEARED;

  enum { W = 37, CH = 4, V0 = 5, V1 = 16 };
  float *px = malloc(sizeof(float) * W * CH * (V1 - V0));
  assert_non_null(px);
  for (int i = 0; i < W * CH * (V1 - V0); i++)
    px[i] = (i % 7 == 0) ? 0.0f : (float)i / 3.0f - 100.0f;
  sw_msg_strip st = { V0, V1, W, CH, 3.75, 987654321ull, px, 0.0, 0.0, SW_STRIP_BODY_ZLIB, 0, 0 };
  assert_int_equal(sw_proto_encode_strip(&b, 78, &st, 1, &d), 0);
  decode_ok(&b, &m);
  assert_int_equal(m.h.id, 78);
  assert_true(m.u.strip.v0 == V0 && m.u.strip.v1 == V1 && m.u.strip.width == W);
  assert_true(m.u.strip.channels == CH && m.u.strip.render_ms == 3.75);
  assert_true(m.u.strip.samples == 987654321ull);
  assert_true(m.u.strip.cpu_ms == 0.0 && m.u.strip.cpu_share == 0.0);   /* none: no quota */
  assert_memory_equal(m.u.strip.data, px, sizeof(float) * W * CH * (V1 - V0));
  sw_proto_msg_free(&m);
  check_truncations(&b, 1);
  /* The quota report (protocol 3) goes through exactly. */
  sw_msgbuf_clear(&b);
  st.cpu_ms = 2.125;
  st.cpu_share = 0.25;
  assert_int_equal(sw_proto_encode_strip(&b, 78, &st, 1, &d), 0);
  decode_ok(&b, &m);
  assert_true(m.u.strip.cpu_ms == 2.125 && m.u.strip.cpu_share == 0.25);
  assert_true(m.u.strip.render_ms == 3.75 && m.u.strip.samples == 987654321ull);
  assert_memory_equal(m.u.strip.data, px, sizeof(float) * W * CH * (V1 - V0));
  sw_proto_msg_free(&m);
  check_truncations(&b, 1);
  /* Negative, not finite or beyond bounds: refused, on both sides. */
  const double bad[] = { -1.0, NAN, INFINITY, 2 * SW_PROTO_MAX_CPU_SHARE, 2 * SW_PROTO_MAX_CPU_MS };
  for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
    st.cpu_share = bad[i];
    st.cpu_ms = 1.0;
    assert_int_equal(sw_proto_encode_strip(&b, 78, &st, 1, &d), SW_ERANGE);
    st.cpu_share = 0.5;
    st.cpu_ms = bad[i];
    if (i != 3)   /* 131072 ms is a long strip, not a bad one */
      assert_int_equal(sw_proto_encode_strip(&b, 78, &st, 1, &d), SW_ERANGE);
  }
  st.cpu_ms = st.cpu_share = 0.0;
  /* The decoder checks them too: a hand-written NaN share. */
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_proto_encode_strip(&b, 78, &st, 1, &d), 0);
  {
    sw_msg_header hh;
    uint8_t *q = (uint8_t *)only_message(&b, &hh);
    double nan = NAN;
    uint64_t bits;
    memcpy(&bits, &nan, sizeof bits);
    for (int k = 0; k < 8; k++)
      q[40 + k] = (uint8_t)(bits >> (8 * k));   /* cpu_share, little-endian */
    assert_int_equal(sw_proto_decode(&m, &hh, q, &d), SW_ERANGE);
    assert_non_null(strstr(d.msg, "CPU share"));
  }
  sw_msgbuf_clear(&b);
  px[3] = INFINITY;
  assert_int_equal(sw_proto_encode_strip(&b, 78, &st, 1, &d), 0);   /* the decoder checks */
  sw_msg_header h;
  const uint8_t *p = only_message(&b, &h);
  assert_int_equal(sw_proto_decode(&m, &h, p, &d), SW_ERANGE);
  sw_msgbuf_clear(&b);
  st.channels = 5;
  assert_int_equal(sw_proto_encode_strip(&b, 78, &st, 1, &d), SW_ERANGE);
  st.channels = CH;
  st.v1 = V0;
  assert_int_equal(sw_proto_encode_strip(&b, 78, &st, 1, &d), SW_ERANGE);
  free(px);
  sw_msgbuf_free(&b);
}

/* BAND (protocol 4) and the FRAME flag that asks for it: a round trip, every
 * truncation, and the bounds checked on both sides: runs past the image,
 * rows past it, a negative warp time, a non-finite pixel, unknown flags,
 * bands asked of a partial frame. */
static void
test_band_message(void **state)
{
  (void)state;
  sw_msgbuf b;
  sw_msg m;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);
  sw_strip_range one = { 0, 10 };
  sw_msg_frame fr = { .view = { 10, 20, 64, 48, 1 }, .axis = 1, .nstrips = 1, .strips = &one,
                      .flags = SW_FRAME_BANDS };
  assert_int_equal(sw_proto_encode_frame(&b, 5, &fr, &d), 0);
  decode_ok(&b, &m);
  assert_int_equal(m.u.frame.flags, SW_FRAME_BANDS);
  sw_proto_msg_free(&m);
  sw_msgbuf_clear(&b);
  fr.flags = 8;   /* no such flag */
  assert_int_equal(sw_proto_encode_frame(&b, 5, &fr, &d), SW_EPARSE);
  fr.flags = SW_FRAME_BANDS;
  fr.mode = SW_FRAME_ROWS;
  fr.lo = 0;
  fr.hi = 4;
  assert_int_equal(sw_proto_encode_frame(&b, 5, &fr, &d), SW_EPARSE);
  /* Stored strips (protocol 5) and raw ones (6) may be asked of any mode. */
  for (int i = 0; i < 4; i++) {
    fr.mode = i & 1 ? SW_FRAME_SHEARED : SW_FRAME_ROWS;
    fr.hi = i & 1 ? 0 : 4;
    fr.flags = (i < 2 ? SW_FRAME_STORED : SW_FRAME_RAW) | (i & 1 ? SW_FRAME_BANDS : 0u);
    assert_int_equal(sw_proto_encode_frame(&b, 5, &fr, &d), 0);
    decode_ok(&b, &m);
    assert_int_equal(m.u.frame.flags, fr.flags);
    sw_proto_msg_free(&m);
    sw_msgbuf_clear(&b);
  }

  enum { IW = 9, IH = 6, W = 5, CH = 3 };
  float image[IW * IH * CH], border[2 * W * CH];
  for (int i = 0; i < IW * IH * CH; i++)
    image[i] = (float)i * 0.25f - 3.0f;
  for (int i = 0; i < 2 * W * CH; i++)
    border[i] = (float)i;
  sw_band_run runs[3] = { { 2, 5 }, { 4, 4 }, { 0, 9 } };
  sw_msg_band bm = { .strip = { 3, 8, W, CH, 1.5, 42, NULL, 0.5, 1.0, SW_STRIP_BODY_ZLIB, 0, 0 },
                     .warp_ms = 0.75,
                     .image_width = IW, .image_height = IH, .y0 = 2, .y1 = 5, .runs = runs,
                     .border = border, .image = image };
  assert_int_equal(sw_proto_encode_band(&b, 9, &bm, 1, &d), 0);
  decode_ok(&b, &m);
  const sw_msg_band *o = &m.u.band;
  assert_int_equal(m.h.type, SW_MSG_BAND);
  assert_true(o->strip.v0 == 3 && o->strip.v1 == 8 && o->strip.width == W);
  assert_true(o->strip.channels == CH && o->strip.render_ms == 1.5 && o->strip.samples == 42);
  assert_true(o->strip.cpu_ms == 0.5 && o->strip.cpu_share == 1.0 && o->warp_ms == 0.75);
  assert_true(o->image_width == IW && o->image_height == IH && o->y0 == 2 && o->y1 == 5);
  assert_memory_equal(o->runs, runs, sizeof runs);
  assert_memory_equal(o->border, border, sizeof border);
  /* The pixels: row 2's [2, 5), nothing of row 3, row 4 whole. */
  assert_memory_equal(o->pixels, image + (2 * IW + 2) * CH, 3 * CH * sizeof(float));
  assert_memory_equal(o->pixels + 3 * CH, image + 4 * IW * CH, IW * CH * sizeof(float));
  sw_proto_msg_free(&m);
  check_truncations(&b, 1);
  /* A one-row strip has one border row. */
  sw_msgbuf_clear(&b);
  bm.strip.v1 = 4;
  assert_int_equal(sw_proto_encode_band(&b, 9, &bm, 0, &d), 0);
  decode_ok(&b, &m);
  assert_memory_equal(m.u.band.pixels, image + (2 * IW + 2) * CH, 3 * CH * sizeof(float));
  sw_proto_msg_free(&m);
  sw_msgbuf_clear(&b);
  bm.strip.v1 = 8;
  /* Bounds, refused by the encoder. */
  runs[0].x1 = IW + 1;
  assert_int_equal(sw_proto_encode_band(&b, 9, &bm, 1, &d), SW_ERANGE);
  runs[0] = (sw_band_run){ 5, 2 };
  assert_int_equal(sw_proto_encode_band(&b, 9, &bm, 1, &d), SW_ERANGE);
  runs[0] = (sw_band_run){ 2, 5 };
  bm.y1 = IH + 1;
  assert_int_equal(sw_proto_encode_band(&b, 9, &bm, 1, &d), SW_ERANGE);
  bm.y1 = 5;
  bm.warp_ms = -1;
  assert_int_equal(sw_proto_encode_band(&b, 9, &bm, 1, &d), SW_ERANGE);
  bm.warp_ms = 0.75;
  bm.image_width = 0;
  assert_int_equal(sw_proto_encode_band(&b, 9, &bm, 1, &d), SW_ERANGE);
  bm.image_width = IW;
  /* And by the decoder: a run past the image written by hand, a NaN pixel. */
  assert_int_equal(sw_proto_encode_band(&b, 9, &bm, 1, &d), 0);
  {
    sw_msg_header hh;
    uint8_t *q = (uint8_t *)only_message(&b, &hh);
    q[72 + 4] = IW + 1;   /* row 2's x1 */
    assert_int_equal(sw_proto_decode(&m, &hh, q, &d), SW_ERANGE);
    q[72 + 4] = 5;
    q[64] = 0xff;         /* y0 past y1 */
    assert_int_equal(sw_proto_decode(&m, &hh, q, &d), SW_ERANGE);
  }
  sw_msgbuf_clear(&b);
  image[(4 * IW + 3) * CH] = NAN;
  assert_int_equal(sw_proto_encode_band(&b, 9, &bm, 1, &d), 0);
  sw_msg_header h;
  const uint8_t *p = only_message(&b, &h);
  assert_int_equal(sw_proto_decode(&m, &h, p, &d), SW_ERANGE);
  assert_non_null(strstr(d.msg, "non-finite"));
  sw_msgbuf_free(&b);
}

/* ---- Hostile payloads ------------------------------------------------------ */

/* A STRIP payload whose zlib body inflates `raw` (of raw_n bytes). */
static void
make_strip(sw_msgbuf *b, uint32_t v0, uint32_t v1, uint32_t width, uint8_t ch,
           const void *raw, size_t raw_n)
{
  uLongf zn = compressBound(raw_n);
  uint8_t *z = malloc(zn);
  assert_non_null(z);
  assert_int_equal(compress2(z, &zn, raw, raw_n, 9), Z_OK);
  sw_msgbuf_clear(b);
  assert_int_equal(sw_msgbuf_begin(b, SW_MSG_STRIP, 1), 0);
  sw_msgbuf_put_u32(b, v0);
  sw_msgbuf_put_u32(b, v1);
  sw_msgbuf_put_u32(b, width);
  sw_msgbuf_put_u8(b, ch);
  sw_msgbuf_put_u8(b, 0);
  sw_msgbuf_put_u16(b, 0);
  sw_msgbuf_put_f64(b, 1.0);
  sw_msgbuf_put_u64(b, 0);
  sw_msgbuf_put_f64(b, 0.5);   /* cpu_ms */
  sw_msgbuf_put_f64(b, 0.25);  /* cpu_share */
  sw_msgbuf_put_bytes(b, z, zn);
  assert_int_equal(sw_msgbuf_finish(b, NULL), 0);
  free(z);
}

/* A ROWS payload from a hand-made raw body (little-endian u32 words). */
static void
make_rows(sw_msgbuf *b, int axis, int depth, int grad, const uint32_t n[3], uint32_t count,
          const void *raw, size_t raw_n, uint32_t raw_len)
{
  uLongf zn = compressBound(raw_n);
  uint8_t *z = malloc(zn);
  assert_non_null(z);
  assert_int_equal(compress2(z, &zn, raw, raw_n, 9), Z_OK);
  sw_msgbuf_clear(b);
  assert_int_equal(sw_msgbuf_begin(b, SW_MSG_ROWS, 1), 0);
  sw_msgbuf_put_u8(b, (uint8_t)axis);
  sw_msgbuf_put_u8(b, (uint8_t)depth);
  sw_msgbuf_put_u8(b, (uint8_t)grad);
  sw_msgbuf_put_u8(b, 0);
  for (int a = 0; a < 3; a++)
    sw_msgbuf_put_u32(b, n[a]);
  sw_msgbuf_put_u32(b, count);
  sw_msgbuf_put_u32(b, raw_len);
  sw_msgbuf_put_bytes(b, z, zn);
  assert_int_equal(sw_msgbuf_finish(b, NULL), 0);
  free(z);
}

static int
decode_err(const sw_msgbuf *b, sw_diag *d)
{
  sw_msg_header h;
  const uint8_t *p = only_message(b, &h);
  /* Exact-size copy, so that a sanitizer catches any over-read. */
  uint8_t *copy = malloc(h.length ? h.length : 1);
  assert_non_null(copy);
  memcpy(copy, p, h.length);
  sw_msg m;
  int err = sw_proto_decode(&m, &h, copy, d);
  if (err == 0)
    sw_proto_msg_free(&m);
  free(copy);
  return err;
}

static void
test_zlib_bodies(void **state)
{
  (void)state;
  sw_msgbuf b;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);
  float px[8] = { 0, 1, 2, 3, 4, 5, 6, 7 };
  make_strip(&b, 0, 2, 4, 1, px, sizeof px);
  assert_int_equal(decode_err(&b, &d), 0);

  /* Corrupt zlib: a broken stream header, a flipped byte, a bad checksum. */
  size_t zoff = SW_PROTO_HEADER_SIZE + 48;
  b.p[zoff] ^= 0xff;
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  b.p[zoff] ^= 0xff;
  b.p[b.n - 1] ^= 0x55;
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  b.p[b.n - 1] ^= 0x55;
  for (size_t i = zoff; i < b.n; i++) {
    b.p[i] ^= 0x10;
    int err = decode_err(&b, &d);
    /* A flip in the padding bits after the last block changes nothing the
     * checksum covers, so success is right there. */
    if (!(err == 0 || err == SW_EPARSE || err == SW_ETRUNC || err == SW_ETOOBIG ||
          err == SW_ERANGE))
      fail_msg("flip at %zu of %zu: %s (%s)", i - zoff, b.n - zoff, sw_err_name(err), d.msg);
    b.p[i] ^= 0x10;
  }
  /* Not compressed at all. */
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_msgbuf_begin(&b, SW_MSG_STRIP, 1), 0);
  sw_msgbuf_put_u32(&b, 0);
  sw_msgbuf_put_u32(&b, 2);
  sw_msgbuf_put_u32(&b, 4);
  sw_msgbuf_put_u8(&b, 1);
  sw_msgbuf_put_u8(&b, 0);
  sw_msgbuf_put_u16(&b, 0);
  sw_msgbuf_put_f64(&b, 1.0);
  sw_msgbuf_put_u64(&b, 0);
  sw_msgbuf_put_f64(&b, 0.0);
  sw_msgbuf_put_f64(&b, 0.0);
  sw_msgbuf_put_bytes(&b, px, sizeof px);
  assert_int_equal(sw_msgbuf_finish(&b, NULL), 0);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);

  /* Inflates to fewer floats than the shape needs, and to more. */
  make_strip(&b, 0, 2, 4, 1, px, sizeof px - 4);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  make_strip(&b, 0, 1, 4, 1, px, sizeof px);
  assert_int_equal(decode_err(&b, &d), SW_ETOOBIG);

  /* A zip bomb: 64 MiB of zeros (about 64 KiB compressed) where the strip's
   * shape says 16 bytes.  It is refused without inflating it all. */
  size_t bomb_n = (size_t)64 << 20;
  uint8_t *bomb = calloc(bomb_n, 1);
  assert_non_null(bomb);
  make_strip(&b, 0, 1, 4, 1, bomb, bomb_n);
  assert_true(b.n < (size_t)1 << 20);
  assert_int_equal(decode_err(&b, &d), SW_ETOOBIG);
  assert_non_null(strstr(d.msg, "inflates past"));

  /* The same bomb as ROWS declaring a small body. */
  const uint32_t n[3] = { 16, 16, 16 };
  make_rows(&b, 2, 1, 0, n, 1, bomb, bomb_n, 12);
  assert_int_equal(decode_err(&b, &d), SW_ETOOBIG);
  /* A body larger than the rows' shape allows is refused from the fields,
   * before inflating; one the compressed size cannot explain too. */
  make_rows(&b, 2, 1, 0, n, 2, bomb, 64, 100000);
  assert_int_equal(decode_err(&b, &d), SW_ETOOBIG);
  const uint32_t wide[3] = { 65536, 65536, 4 };
  make_rows(&b, 2, 1, 1, wide, 200, bomb, 64, 300000000u);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  assert_non_null(strstr(d.msg, "inflated bytes from"));
  make_rows(&b, 2, 1, 0, n, 1000, bomb, 64, 12000);   /* more rows than the grid has */
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  free(bomb);
  sw_msgbuf_free(&b);
}

/* Raw bodies (protocol 6): a STRIP's and a BAND's floats as they are, no
 * zlib stream; the same values back, and a body whose size disagrees with
 * its fields (or an unknown coding) is a clear error. */
static void
test_raw_bodies(void **state)
{
  (void)state;
  sw_msgbuf b;
  sw_msg m;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);
  enum { W = 7, ROWS = 3, CH = 4, NF = W * ROWS * CH };
  float px[NF];
  for (int i = 0; i < NF; i++)
    px[i] = (float)i * 0.375f - 5.0f;
  px[3] = -0.0f;   /* a signed zero stays one */
  sw_msg_strip sm = { .v0 = 10, .v1 = 10 + ROWS, .width = W, .channels = CH, .render_ms = 2.5,
                      .samples = 77, .data = px, .cpu_ms = 1.5, .cpu_share = 1.0 };
  assert_int_equal(sw_proto_encode_strip(&b, 4, &sm, SW_PROTO_LEVEL_RAW, &d), 0);
  sw_msg_header h;
  const uint8_t *p = only_message(&b, &h);
  /* The fixed 48 bytes, then exactly the floats, little-endian. */
  assert_int_equal(h.length, 48 + 4 * NF);
  assert_int_equal(p[13], SW_STRIP_BODY_RAW);
  for (int i = 0; i < NF; i++) {
    float f;
    uint32_t u = (uint32_t)p[48 + 4 * i] | (uint32_t)p[49 + 4 * i] << 8 |
                 (uint32_t)p[50 + 4 * i] << 16 | (uint32_t)p[51 + 4 * i] << 24;
    memcpy(&f, &u, sizeof f);
    assert_memory_equal(&f, &px[i], sizeof f);
  }
  decode_ok(&b, &m);
  assert_int_equal(m.h.type, SW_MSG_STRIP);
  assert_true(m.u.strip.v0 == 10 && m.u.strip.v1 == 10 + ROWS && m.u.strip.width == W);
  assert_true(m.u.strip.channels == CH && m.u.strip.samples == 77 && m.u.strip.cpu_ms == 1.5);
  assert_memory_equal(m.u.strip.data, px, sizeof px);
  sw_proto_msg_free(&m);
  check_truncations(&b, 7);
  /* The same strip deflated carries body coding 0 and decodes the same. */
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_proto_encode_strip(&b, 4, &sm, 1, &d), 0);
  p = only_message(&b, &h);
  assert_int_equal(p[13], SW_STRIP_BODY_ZLIB);
  decode_ok(&b, &m);
  assert_memory_equal(m.u.strip.data, px, sizeof px);
  sw_proto_msg_free(&m);

  /* Sizes that disagree with the fields: a float short, a float over, a
   * byte over. */
  for (int extra = -4; extra <= 4; extra += 4)
    for (int byte = 0; byte < 2; byte++) {
      if (extra == 0 && !byte)
        continue;
      sw_msgbuf_clear(&b);
      assert_int_equal(sw_proto_encode_strip(&b, 4, &sm, SW_PROTO_LEVEL_RAW, &d), 0);
      sw_msg_header hh;
      const uint8_t *q = only_message(&b, &hh);
      size_t len = hh.length + (size_t)(extra + byte);
      uint8_t *copy = calloc(len, 1);
      assert_non_null(copy);
      memcpy(copy, q, len < hh.length ? len : hh.length);
      hh.length = (uint32_t)len;
      d.msg[0] = 0;
      int err = sw_proto_decode(&m, &hh, copy, &d);
      if (err == 0)
        sw_proto_msg_free(&m);
      assert_int_equal(err, len < 48 + 4 * NF ? SW_ETRUNC : SW_EPARSE);
      assert_non_null(strstr(d.msg, "raw body"));
      free(copy);
    }
  /* An unknown coding, and a raw body holding a NaN. */
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_proto_encode_strip(&b, 4, &sm, SW_PROTO_LEVEL_RAW, &d), 0);
  b.p[SW_PROTO_HEADER_SIZE + 13] = 4;   /* 0 zlib, 1 raw, 2 a shared ring, 3 runs */
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  assert_non_null(strstr(d.msg, "body coding 4"));
  b.p[SW_PROTO_HEADER_SIZE + 13] = SW_STRIP_BODY_RAW;
  b.p[SW_PROTO_HEADER_SIZE + 48 + 4 * 5 + 3] = 0x7f;   /* float 5: exponent all ones */
  b.p[SW_PROTO_HEADER_SIZE + 48 + 4 * 5 + 2] = 0xc0;
  assert_int_equal(decode_err(&b, &d), SW_ERANGE);
  assert_non_null(strstr(d.msg, "non-finite"));
  /* A zlib stream labelled raw is a size error, not garbage floats. */
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_proto_encode_strip(&b, 4, &sm, 1, &d), 0);
  b.p[SW_PROTO_HEADER_SIZE + 13] = SW_STRIP_BODY_RAW;
  assert_int_not_equal(decode_err(&b, &d), 0);

  /* A BAND raw: border rows then the runs' pixels, as they are. */
  enum { IW = 9, IH = 6, BW = 5, BCH = 3 };
  float image[IW * IH * BCH], border[2 * BW * BCH];
  for (int i = 0; i < IW * IH * BCH; i++)
    image[i] = (float)i * 0.5f - 1.0f;
  for (int i = 0; i < 2 * BW * BCH; i++)
    border[i] = (float)-i;
  sw_band_run runs[3] = { { 2, 5 }, { 4, 4 }, { 0, 9 } };
  sw_msg_band bm = { .strip = { 3, 8, BW, BCH, 1.5, 42, NULL, 0.5, 1.0, SW_STRIP_BODY_ZLIB, 0, 0 }, .warp_ms = 0.75,
                     .image_width = IW, .image_height = IH, .y0 = 2, .y1 = 5, .runs = runs,
                     .border = border, .image = image };
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_proto_encode_band(&b, 9, &bm, SW_PROTO_LEVEL_RAW, &d), 0);
  p = only_message(&b, &h);
  const size_t nb = 2 * BW * BCH, npx = (3 + 0 + 9) * BCH;
  assert_int_equal(h.length, 48 + 8 + 16 + 8 * 3 + 4 * (nb + npx));
  decode_ok(&b, &m);
  assert_memory_equal(m.u.band.border, border, sizeof border);
  assert_memory_equal(m.u.band.pixels, image + (2 * IW + 2) * BCH, 3 * BCH * sizeof(float));
  assert_memory_equal(m.u.band.pixels + 3 * BCH, image + 4 * IW * BCH, IW * BCH * sizeof(float));
  sw_proto_msg_free(&m);
  check_truncations(&b, 5);
  sw_msgbuf_free(&b);
}

/* A STRIP whose body is the bytes given, after its fixed fields (those of
 * sm, coding `body`): for hand-made run-coded bodies. */
static void
strip_with_body(sw_msgbuf *b, const sw_msg_strip *sm, int body, const uint32_t *words, size_t n)
{
  sw_diag d = { "" };
  sw_msgbuf_clear(b);
  assert_int_equal(sw_proto_encode_strip(b, 4, sm, SW_PROTO_LEVEL_RAW, &d), 0);
  b->n = SW_PROTO_HEADER_SIZE + 48;   /* the fixed fields only */
  b->p[SW_PROTO_HEADER_SIZE + 13] = (uint8_t)body;
  for (size_t i = 0; i < n; i++) {
    assert_int_equal(sw_msgbuf_reserve(b, 4), 0);
    for (int k = 0; k < 4; k++)
      b->p[b->n++] = (uint8_t)(words[i] >> (8 * k));
  }
  uint32_t len = (uint32_t)(b->n - SW_PROTO_HEADER_SIZE);
  for (int k = 0; k < 4; k++)
    b->p[8 + k] = (uint8_t)(len >> (8 * k));
}

/* Protocol 7's run-coded bodies: the pixels whose channels are all +0 left
 * out, the rest bit for bit (-0 kept), across rows and, in a BAND, across
 * the border rows and the runs; the count of runs; raw where runs would be
 * larger; and every broken body a clear error. */
static void
test_run_bodies(void **state)
{
  (void)state;
  sw_msgbuf b;
  sw_msg m;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);
  enum { W = 9, ROWS = 4, CH = 4, NPX = W * ROWS, NF = NPX * CH };
  float px[NF];
  memset(px, 0, sizeof px);
  /* Row 0 empty; row 1: pixels 3-5 and 7-8, which runs on into row 2's
   * 0-1; row 2's pixel 5 has one channel -0 (kept); row 3: pixel 2. */
  const int lit[] = { 12, 13, 14, 16, 17, 18, 19, 20, 29 };
  for (size_t i = 0; i < sizeof lit / sizeof *lit; i++)
    for (int c = 0; c < CH; c++)
      px[lit[i] * CH + c] = (float)(lit[i] * CH + c) * 0.25f - 3.0f;
  px[23 * CH + 2] = -0.0f;
  sw_msg_strip sm = { .v0 = 10, .v1 = 10 + ROWS, .width = W, .channels = CH, .render_ms = 2.5,
                      .samples = 77, .data = px, .cpu_ms = 1.5, .cpu_share = 1.0 };
  assert_int_equal(sw_proto_encode_strip(&b, 4, &sm, SW_PROTO_LEVEL_RUNS, &d), 0);
  sw_msg_header h;
  const uint8_t *p = only_message(&b, &h);
  assert_int_equal(p[13], SW_STRIP_BODY_RUNS);
  /* Runs: [12, 15), [16, 21), [23, 24), [29, 30): a count, 4 headers and
   * 10 pixels. */
  assert_int_equal(h.length, 48 + 4 + 4 * 8 + 10 * CH * 4);
  const uint32_t want[] = { 4, 12, 3 };
  for (int i = 0; i < 3; i++)
    assert_int_equal(sw_le_ld32(p + 48 + 4 * i), want[i]);
  decode_ok(&b, &m);
  assert_int_equal(m.u.strip.body, SW_STRIP_BODY_RUNS);
  assert_memory_equal(m.u.strip.data, px, sizeof px);   /* bits: -0 and +0 apart */
  assert_int_equal(m.u.strip.runs_bytes, h.length - 48);
  sw_proto_msg_free(&m);
  check_truncations(&b, 3);
  /* Deflated or raw, the decoder says what it would take run-coded (the
   * coordinator prices the run-coded path by it), and raw what it takes. */
  const uint64_t runs_len = h.length - 48;
  for (int level = 1; level >= SW_PROTO_LEVEL_RAW; level -= 3) {
    sw_msgbuf_clear(&b);
    assert_int_equal(sw_proto_encode_strip(&b, 4, &sm, level, &d), 0);
    decode_ok(&b, &m);
    assert_memory_equal(m.u.strip.data, px, sizeof px);
    assert_int_equal(m.u.strip.runs_bytes, level == 1 ? runs_len : 4 * NF);
    sw_proto_msg_free(&m);
  }

  /* All transparent: no runs at all; all opaque: raw. */
  float zero[NF], full[NF];
  memset(zero, 0, sizeof zero);
  for (int i = 0; i < NF; i++)
    full[i] = (float)i + 1.0f;
  sm.data = zero;
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_proto_encode_strip(&b, 4, &sm, SW_PROTO_LEVEL_RUNS, &d), 0);
  p = only_message(&b, &h);
  assert_int_equal(h.length, 48 + 4);
  decode_ok(&b, &m);
  assert_memory_equal(m.u.strip.data, zero, sizeof zero);
  sw_proto_msg_free(&m);
  sm.data = full;
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_proto_encode_strip(&b, 4, &sm, SW_PROTO_LEVEL_RUNS, &d), 0);
  p = only_message(&b, &h);
  /* One run is 12 bytes more than raw: raw it goes. */
  assert_int_equal(p[13], SW_STRIP_BODY_RAW);
  assert_int_equal(h.length, 48 + 4 * NF);
  decode_ok(&b, &m);
  assert_memory_equal(m.u.strip.data, full, sizeof full);
  sw_proto_msg_free(&m);

  /* One channel, every other pixel lit: runs would take 12 bytes for 8 raw,
   * so the body goes raw. */
  float speck[NPX];
  for (int i = 0; i < NPX; i++)
    speck[i] = i % 2 ? 1.0f + (float)i : 0.0f;
  sw_msg_strip s1 = sm;
  s1.channels = 1;
  s1.data = speck;
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_proto_encode_strip(&b, 4, &s1, SW_PROTO_LEVEL_RUNS, &d), 0);
  p = only_message(&b, &h);
  assert_int_equal(p[13], SW_STRIP_BODY_RAW);
  assert_int_equal(h.length, 48 + 4 * NPX);
  decode_ok(&b, &m);
  assert_memory_equal(m.u.strip.data, speck, sizeof speck);
  sw_proto_msg_free(&m);

  /* Hand-made bodies breaking one rule each (4 channels, 36 pixels). */
  sm.data = px;
  const uint32_t one = 0x3f800000u, nan = 0x7fc00000u;
  struct { uint32_t w[14]; size_t n; int err; const char *msg; } cases[] = {
    { { 1, 2, 1, one, one, one, one }, 7, 0, NULL },
    { { 0 }, 1, 0, NULL },
    { { 0 }, 0, SW_ETRUNC, "no count" },
    { { 1 }, 1, SW_ETRUNC, "cut short in its header" },
    { { 1, 2 }, 2, SW_ETRUNC, "cut short in its header" },
    { { 1, 2, 1, one, one, one }, 6, SW_ETRUNC, "cut short at" },
    { { 1, 2, 0 }, 3, SW_EPARSE, "no pixels" },
    { { 2, 0, 1, one, one, one, one, 0, 1, one, one, one, one }, 13, SW_EPARSE, "adjacent" },
    { { 1, 35, 2, one, one, one, one, one, one, one, one }, 11, SW_EPARSE, "past the 36 pixels" },
    { { 1, 0xffffffffu, 0xffffffffu }, 3, SW_EPARSE, "past the 36 pixels" },
    { { 1, 0, 1, one, one, nan, one }, 7, SW_ERANGE, "non-finite" },
    { { 1, 0, 1, one, one, one, one, 0 }, 8, SW_EPARSE, "bytes after its 1 runs" },
    { { 0, 0 }, 2, SW_EPARSE, "bytes after its 0 runs" },
  };
  for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
    strip_with_body(&b, &sm, SW_STRIP_BODY_RUNS, cases[i].w, cases[i].n);
    d.msg[0] = 0;
    int err = decode_err(&b, &d);
    if (err != cases[i].err || (cases[i].msg && !strstr(d.msg, cases[i].msg)))
      fail_msg("case %zu: %s (%s), want %s", i, sw_err_name(err), d.msg,
               sw_err_name(cases[i].err));
  }
  /* The good case decoded: pixels 2 (skip 2, count 1) lit, the rest zero. */
  strip_with_body(&b, &sm, SW_STRIP_BODY_RUNS, cases[0].w, cases[0].n);
  decode_ok(&b, &m);
  for (int i = 0; i < NF; i++)
    assert_true(m.u.strip.data[i] == (i / CH == 2 ? 1.0f : 0.0f));
  sw_proto_msg_free(&m);

  /* A BAND: its border rows and runs' pixels are one sequence, a run going
   * on from the last border pixel into the first row's. */
  enum { IW = 9, IH = 6, BW = 5, BCH = 3 };
  float image[IW * IH * BCH], border[2 * BW * BCH];
  memset(image, 0, sizeof image);
  memset(border, 0, sizeof border);
  for (int i = 0; i < IW * IH * BCH; i++)
    if ((i / BCH) % 4 != 1)
      image[i] = (float)i * 0.5f + 1.0f;
  for (int i = BW * BCH; i < 2 * BW * BCH; i++)
    border[i] = (float)-i;
  sw_band_run runs[3] = { { 2, 5 }, { 4, 4 }, { 0, 9 } };
  sw_msg_band bm = { .strip = { 3, 8, BW, BCH, 1.5, 42, NULL, 0.5, 1.0, SW_STRIP_BODY_ZLIB, 0, 0 },
                     .warp_ms = 0.75, .image_width = IW, .image_height = IH, .y0 = 2, .y1 = 5,
                     .runs = runs, .border = border, .image = image };
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_proto_encode_band(&b, 9, &bm, SW_PROTO_LEVEL_RUNS, &d), 0);
  p = only_message(&b, &h);
  assert_int_equal(p[13], SW_STRIP_BODY_RUNS);
  const size_t body0 = 48 + 8 + 16 + 8 * 3;
  /* The first run: skip the 5 empty border pixels, then 5 border pixels and
   * row 2's [2, 5) (pixels 2 and 3 lit, ..., 18 + 2 = 20 % 4 = 0: lit). */
  assert_int_equal(sw_le_ld32(p + body0 + 4), 5);
  assert_true(sw_le_ld32(p + body0 + 8) >= 6);
  decode_ok(&b, &m);
  assert_memory_equal(m.u.band.border, border, sizeof border);
  assert_memory_equal(m.u.band.pixels, image + (2 * IW + 2) * BCH, 3 * BCH * sizeof(float));
  assert_memory_equal(m.u.band.pixels + 3 * BCH, image + 4 * IW * BCH, IW * BCH * sizeof(float));
  sw_proto_msg_free(&m);
  check_truncations(&b, 3);
  sw_msgbuf_free(&b);
}

/* Hand-made ROWS bodies breaking one rule each. */
static void
test_rows_validation(void **state)
{
  (void)state;
  sw_msgbuf b;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);
  const uint32_t n[3] = { 10, 4, 3 };   /* depth 1: 12 rows of 10 cells */
  /* A good row: index 5, runs [1,+3) and [6,+4), columns 4 + 5 = 9. */
  uint32_t good[3 + 4 + 9];   /* header, runs, then 9 columns of 2 u16 codes = 9 u32 */
  uint32_t hdr[] = { 5, 2, 9, 1, 3, 6, 4 };
  memcpy(good, hdr, sizeof hdr);
  for (int i = 0; i < 9; i++)
    good[7 + i] = 0x00020001u * (uint32_t)(i + 1);
  make_rows(&b, 0, 1, 0, n, 1, good, sizeof good, sizeof good);
  assert_int_equal(decode_err(&b, &d), 0);

  struct { int word; uint32_t val; int err; const char *what; } cases[] = {
    { 0, 12, SW_EPARSE, "index == nrows" },
    { 1, 7, SW_ETRUNC, "more runs than bytes" },
    { 1, 11, SW_EPARSE, "more runs than cells" },
    { 2, 10, SW_EPARSE, "ncols != sum(len + 1)" },
    { 2, 21, SW_EPARSE, "ncols > 2 n[0]" },
    { 3, 8, SW_EPARSE, "run past the row" },
    { 4, 0, SW_EPARSE, "empty run" },
    { 5, 2, SW_EPARSE, "overlapping runs" },
    { 6, 5, SW_EPARSE, "second run past n[0]" },
    { 5, 0xffffffffu, SW_EPARSE, "start + len overflows" },
  };
  for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
    uint32_t body[16];
    memcpy(body, good, sizeof body);
    body[cases[i].word] = cases[i].val;
    make_rows(&b, 0, 1, 0, n, 1, body, sizeof body, sizeof body);
    int err = decode_err(&b, &d);
    if (err != cases[i].err)
      fail_msg("%s: %s (%s)", cases[i].what, sw_err_name(err), d.msg);
  }
  /* Trailing bytes after the rows; a raw_len that lies. */
  uint32_t longer[17];
  memcpy(longer, good, sizeof good);
  longer[16] = 0;
  make_rows(&b, 0, 1, 0, n, 1, longer, sizeof longer, sizeof longer);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  make_rows(&b, 0, 1, 0, n, 1, good, sizeof good, sizeof good + 4);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  /* Two rows out of order, and a repeated row. */
  uint32_t two[32];
  memcpy(two, good, sizeof good);
  memcpy(two + 16, good, sizeof good);
  two[16] = 4;
  make_rows(&b, 0, 1, 0, n, 2, two, sizeof two, sizeof two);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  two[16] = 5;
  make_rows(&b, 0, 1, 0, n, 2, two, sizeof two, sizeof two);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  two[16] = 6;
  make_rows(&b, 0, 1, 0, n, 2, two, sizeof two, sizeof two);
  assert_int_equal(decode_err(&b, &d), 0);
  /* Bad fixed fields: axis, depth, grad flag, padding, n. */
  make_rows(&b, 3, 1, 0, n, 1, good, sizeof good, sizeof good);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  make_rows(&b, 0, 3, 0, n, 1, good, sizeof good, sizeof good);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  make_rows(&b, 0, 1, 2, n, 1, good, sizeof good, sizeof good);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  const uint32_t n1[3] = { 10, 4, 1 };
  make_rows(&b, 0, 1, 0, n1, 1, good, sizeof good, sizeof good);
  assert_int_equal(decode_err(&b, &d), SW_ERANGE);
  /* Shaded: 9 columns of 2 direction codes (9 words), then 18 length codes
   * and 2 bytes of zero padding (5 words); any value is a code. */
  uint32_t shaded[16 + 9 + 5];
  memcpy(shaded, good, sizeof good);
  for (int i = 0; i < 9; i++)
    shaded[16 + i] = 0xffff0000u + (uint32_t)(i * 4099);
  for (int i = 0; i < 4; i++)
    shaded[25 + i] = 0xff00ff01u + (uint32_t)i;
  shaded[29] = 0x00000cffu;
  make_rows(&b, 0, 1, 1, n, 1, shaded, sizeof shaded, sizeof shaded);
  assert_int_equal(decode_err(&b, &d), 0);
  shaded[29] = 0x00010cffu;   /* non-zero padding */
  make_rows(&b, 0, 1, 1, n, 1, shaded, sizeof shaded, sizeof shaded);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  shaded[29] = 0x00000cffu;   /* the lengths cut short */
  make_rows(&b, 0, 1, 1, n, 1, shaded, sizeof shaded - 4, sizeof shaded - 4);
  assert_int_equal(decode_err(&b, &d), SW_ETRUNC);
  sw_msgbuf_free(&b);
}

static void
test_text_fields(void **state)
{
  (void)state;
  sw_msgbuf b;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);
  /* HELLO name: control bytes, a NUL, a length over 64 or zero. */
  const struct { const char *name; size_t len; } bad[] = {
    { "ab\ncd", 5 }, { "ab\0cd", 5 }, { "\x1b[31m", 5 }, { "", 0 },
  };
  for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
    sw_msgbuf_clear(&b);
    sw_msgbuf_begin(&b, SW_MSG_HELLO, 0);
    sw_msgbuf_put_u16(&b, 1);
    sw_msgbuf_put_u8(&b, (uint8_t)bad[i].len);
    sw_msgbuf_put_bytes(&b, bad[i].name, bad[i].len);
    sw_msgbuf_put_u16(&b, 1);
    sw_msgbuf_put_u16(&b, 1);
    sw_msgbuf_put_f64(&b, 1.0);
    for (int k = 0; k < SW_PROTO_NONCE_SIZE; k++)
      sw_msgbuf_put_u8(&b, 1);
    if (bad[i].len == 0) {
      sw_msgbuf_put_u8(&b, 0);   /* keep the HELLO minimum length */
    }
    assert_int_equal(sw_msgbuf_finish(&b, NULL), 0);
    assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  }
  sw_msgbuf_clear(&b);
  sw_msgbuf_begin(&b, SW_MSG_HELLO, 0);
  sw_msgbuf_put_u16(&b, 1);
  sw_msgbuf_put_u8(&b, 65);
  for (int i = 0; i < 65; i++)
    sw_msgbuf_put_u8(&b, 'a');
  sw_msgbuf_put_u16(&b, 1);
  sw_msgbuf_put_u16(&b, 1);
  sw_msgbuf_put_f64(&b, 1.0);
  assert_int_equal(sw_msgbuf_finish(&b, NULL), 0);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  /* AUTH_OK carries the coordinator's proof: exactly one MAC. */
  sw_msg_auth ok;
  for (int i = 0; i < SW_PROTO_MAC_SIZE; i++)
    ok.mac[i] = (uint8_t)(200 - i);
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_proto_encode_auth_ok(&b, 0, &ok, &d), 0);
  sw_msg om;
  decode_ok(&b, &om);
  assert_int_equal(om.h.type, SW_MSG_AUTH_OK);
  assert_memory_equal(om.u.auth.mac, ok.mac, SW_PROTO_MAC_SIZE);
  check_truncations(&b, 1);
  assert_int_equal(sw_proto_encode_empty(&b, SW_MSG_AUTH_OK, 0, &d), SW_EINVAL);
  sw_msgbuf_clear(&b);
  /* HELLO from another protocol version, with no cores, with NaN slowness. */
  sw_msg_hello h = { SW_PROTO_VERSION, "w", 1, 1, 1.0, { 0 } };
  const size_t off[] = { 0, 4, 8 };
  for (int i = 0; i < 3; i++) {
    sw_msgbuf_clear(&b);
    assert_int_equal(sw_proto_encode_hello(&b, 0, &h, &d), 0);
    uint8_t *p = b.p + SW_PROTO_HEADER_SIZE;
    if (i < 2)
      memset(p + off[i], 0, 2);
    else
      memset(p + 10, 0xff, 8);   /* a NaN */
    assert_true(decode_err(&b, &d) < 0);
  }
  /* ERROR text: declared longer than 256, and with an escape. */
  sw_msgbuf_clear(&b);
  sw_msgbuf_begin(&b, SW_MSG_ERROR, 0);
  sw_msgbuf_put_i32(&b, -1);
  sw_msgbuf_put_u16(&b, 257);
  assert_int_equal(sw_msgbuf_finish(&b, NULL), 0);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  sw_msgbuf_clear(&b);
  sw_msgbuf_begin(&b, SW_MSG_ERROR, 0);
  sw_msgbuf_put_i32(&b, -1);
  sw_msgbuf_put_u16(&b, 3);
  sw_msgbuf_put_bytes(&b, "a\rb", 3);
  assert_int_equal(sw_msgbuf_finish(&b, NULL), 0);
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  /* Empty messages with a payload are refused from the header already. */
  uint8_t hdr[16];
  sw_msg_header mh;
  put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, SW_MSG_BYE, 1);
  assert_int_equal(sw_wire_parse_header(hdr, &mh, &d), SW_ETOOBIG);
  sw_msgbuf_free(&b);
}

/* ---- Peer messages (m1 binary swap) ----------------------------------------- */

/* One hand-made PEERS entry: u32 id, u16 port, u8 len, u8 pad, the host. */
static void
put_peer(sw_msgbuf *b, uint32_t id, uint16_t port, uint8_t len, uint8_t pad, const char *host)
{
  sw_msgbuf_put_u32(b, id);
  sw_msgbuf_put_u16(b, port);
  sw_msgbuf_put_u8(b, len);
  sw_msgbuf_put_u8(b, pad);
  sw_msgbuf_put_bytes(b, host, len);
}

static void
test_peer_messages(void **state)
{
  (void)state;
  sw_msgbuf b;
  sw_msg m;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);

  /* The type table: exact sizes, and who sends them. */
  assert_int_equal(sw_wire_min_payload(SW_MSG_PEER_PORT), 4);
  assert_int_equal(sw_wire_max_payload(SW_MSG_PEER_PORT), 4);
  assert_int_equal(sw_wire_min_payload(SW_MSG_PEER_HELLO), 36);
  assert_int_equal(sw_wire_max_payload(SW_MSG_PEER_HELLO), 36);
  assert_int_equal(sw_wire_min_payload(SW_MSG_PEER_CHALLENGE), 36);
  assert_int_equal(sw_wire_max_payload(SW_MSG_PEER_CHALLENGE), 36);
  assert_int_equal(sw_wire_min_payload(SW_MSG_PEER_AUTH), 36);
  assert_int_equal(sw_wire_max_payload(SW_MSG_PEER_AUTH), 36);
  assert_int_equal(sw_wire_min_payload(SW_MSG_PEERS), 8);
  assert_int_equal(sw_wire_max_payload(SW_MSG_PEERS), 8 + 256 * (8 + 64));
  assert_int_equal(sw_wire_direction(SW_MSG_PEER_PORT), SW_PROTO_FROM_WORKER);
  assert_int_equal(sw_wire_direction(SW_MSG_PEERS), SW_PROTO_FROM_COORDINATOR);
  assert_int_equal(sw_wire_direction(SW_MSG_PEER_HELLO), SW_PROTO_FROM_WORKER);
  assert_int_equal(sw_wire_direction(SW_MSG_PEER_AUTH), SW_PROTO_FROM_WORKER);
  assert_int_equal(sw_wire_direction(SW_MSG_PEER_CHALLENGE), SW_PROTO_FROM_WORKER);
  assert_int_equal(sw_wire_direction(SW_MSG_STRIP), SW_PROTO_FROM_WORKER);
  assert_int_equal(sw_wire_direction(SW_MSG_HEARTBEAT),
                   SW_PROTO_FROM_WORKER | SW_PROTO_FROM_COORDINATOR);
  assert_string_equal(sw_wire_type_name(SW_MSG_PEERS), "PEERS");

  /* PEER_PORT: u16 port, u16 0. */
  sw_msg_peer_port pp = { 40123 };
  assert_int_equal(sw_proto_encode_peer_port(&b, 41, &pp, &d), 0);
  const uint8_t pp_wire[4] = { 40123 & 0xff, 40123 >> 8, 0, 0 };
  assert_int_equal(b.n, SW_PROTO_HEADER_SIZE + 4);
  assert_memory_equal(b.p + SW_PROTO_HEADER_SIZE, pp_wire, 4);
  decode_ok(&b, &m);
  assert_int_equal(m.h.type, SW_MSG_PEER_PORT);
  assert_int_equal(m.h.id, 41);
  assert_int_equal(m.u.peer_port.port, 40123);
  sw_proto_msg_free(&m);
  check_truncations(&b, 1);
  b.p[SW_PROTO_HEADER_SIZE + 3] = 1;   /* padding */
  assert_int_equal(decode_err(&b, &d), SW_EPARSE);
  memset(b.p + SW_PROTO_HEADER_SIZE, 0, 4);   /* port 0 */
  assert_int_equal(decode_err(&b, &d), SW_ERANGE);
  sw_msgbuf_clear(&b);
  pp.port = 0;
  assert_int_equal(sw_proto_encode_peer_port(&b, 41, &pp, &d), SW_ERANGE);
  pp.port = 65535;
  assert_int_equal(sw_proto_encode_peer_port(&b, 41, &pp, &d), 0);
  decode_ok(&b, &m);
  assert_int_equal(m.u.peer_port.port, 65535);
  sw_msgbuf_clear(&b);

  /* PEERS: the layout, byte for byte, then a round trip. */
  sw_peer_addr addrs[3] = {
    { 7, 40001, "10.0.0.7" }, { 2, 1, "fe80::1%eth0" }, { 9, 65535, "" },
  };
  memset(addrs[2].host, '9', SW_PROTO_HOST_MAX);   /* the longest host */
  addrs[2].host[SW_PROTO_HOST_MAX] = '\0';
  sw_msg_peers pl = { 2, 3, addrs };
  assert_int_equal(sw_proto_encode_peers(&b, 42, &pl, &d), 0);
  sw_msgbuf want;
  sw_msgbuf_init(&want);
  assert_int_equal(sw_msgbuf_begin(&want, SW_MSG_PEERS, 42), 0);
  sw_msgbuf_put_u32(&want, 2);
  sw_msgbuf_put_u32(&want, 3);
  for (int i = 0; i < 3; i++)
    put_peer(&want, addrs[i].id, addrs[i].port, (uint8_t)strlen(addrs[i].host), 0,
             addrs[i].host);
  assert_int_equal(sw_msgbuf_finish(&want, &d), 0);
  assert_int_equal(b.n, want.n);
  assert_memory_equal(b.p, want.p, b.n);
  decode_ok(&b, &m);
  assert_int_equal(m.h.id, 42);
  assert_int_equal(m.u.peers.self, 2);   /* self may be among the peers */
  assert_int_equal(m.u.peers.n, 3);
  for (int i = 0; i < 3; i++) {
    assert_int_equal(m.u.peers.peers[i].id, addrs[i].id);
    assert_int_equal(m.u.peers.peers[i].port, addrs[i].port);
    assert_string_equal(m.u.peers.peers[i].host, addrs[i].host);
  }
  sw_proto_msg_free(&m);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);
  /* No peers at all (a one-worker cluster), self not listed. */
  sw_msg_peers none = { 5, 0, NULL };
  assert_int_equal(sw_proto_encode_peers(&b, 43, &none, &d), 0);
  decode_ok(&b, &m);
  assert_int_equal(m.u.peers.self, 5);
  assert_int_equal(m.u.peers.n, 0);
  sw_proto_msg_free(&m);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);
  /* The most peers, each with the longest host, fills the bound exactly. */
  sw_peer_addr *many = calloc(SW_PROTO_MAX_PEERS + 1, sizeof *many);
  assert_non_null(many);
  for (uint32_t i = 0; i < SW_PROTO_MAX_PEERS + 1; i++) {
    many[i].id = 1000 + i;
    many[i].port = (uint16_t)(2000 + i);
    memset(many[i].host, 'a' + (int)(i % 26), SW_PROTO_HOST_MAX);
  }
  sw_msg_peers full = { 0, SW_PROTO_MAX_PEERS, many };
  assert_int_equal(sw_proto_encode_peers(&b, 44, &full, &d), 0);
  assert_int_equal(b.n - SW_PROTO_HEADER_SIZE, sw_wire_max_payload(SW_MSG_PEERS));
  decode_ok(&b, &m);
  assert_int_equal(m.u.peers.n, SW_PROTO_MAX_PEERS);
  assert_string_equal(m.u.peers.peers[255].host, many[255].host);
  sw_proto_msg_free(&m);
  check_truncations(&b, 97);
  sw_msgbuf_clear(&b);
  full.n = SW_PROTO_MAX_PEERS + 1;
  assert_int_equal(sw_proto_encode_peers(&b, 44, &full, &d), SW_ERANGE);
  free(many);

  /* The encoder refuses what the decoder would: port 0, an empty host, a
   * host with a blank or a control byte, a duplicate id. */
  sw_peer_addr bad = addrs[0];
  sw_msg_peers one = { 1, 1, &bad };
  bad.port = 0;
  assert_int_equal(sw_proto_encode_peers(&b, 45, &one, &d), SW_ERANGE);
  bad.port = 1;
  const char *bad_hosts[] = { "", "10.0.0.1 ", "a b", "10.0\t.1", "x\x7f", "\x1b[2J" };
  for (size_t i = 0; i < sizeof bad_hosts / sizeof *bad_hosts; i++) {
    strcpy(bad.host, bad_hosts[i]);
    assert_int_equal(sw_proto_encode_peers(&b, 45, &one, &d), SW_EPARSE);
  }
  memset(bad.host, 'h', sizeof bad.host);   /* 65 bytes, not terminated */
  assert_int_equal(sw_proto_encode_peers(&b, 45, &one, &d), SW_EPARSE);
  addrs[1].id = 7;
  assert_int_equal(sw_proto_encode_peers(&b, 45, &pl, &d), SW_EPARSE);
  assert_non_null(strstr(d.msg, "twice"));
  addrs[1].id = 2;
  assert_int_equal(b.n, 0);

  /* The decoder, on hand-made payloads breaking one rule each. */
  struct {
    uint32_t n;             /* declared count */
    uint16_t port;
    uint8_t len, pad;
    const char *host;
    int second;             /* a second entry with id 7 (a duplicate) */
    int err;
    const char *what;
  } cases[] = {
    { 1, 80, 4, 0, "a.b1", 0, 0, "good" },
    { 1, 0, 4, 0, "a.b1", 0, SW_ERANGE, "port 0" },
    { 1, 80, 4, 1, "a.b1", 0, SW_EPARSE, "pad not zero" },
    { 1, 80, 0, 0, "", 0, SW_EPARSE, "empty host" },
    { 1, 80, 4, 0, "a b1", 0, SW_EPARSE, "blank in host" },
    { 1, 80, 4, 0, "a\nb1", 0, SW_EPARSE, "control byte in host" },
    { 1, 80, 4, 0, "a\0b1", 0, SW_EPARSE, "NUL in host" },
    { 1, 80, 4, 0, "a\xc3\xa9", 0, SW_EPARSE, "non-ASCII host" },
    { 1, 80, 65, 0, "", 0, SW_EPARSE, "host of 65 bytes" },
    { 2, 80, 4, 0, "a.b1", 1, SW_EPARSE, "duplicate id" },
    { 3, 80, 4, 0, "a.b1", 0, SW_ETRUNC, "more peers than bytes" },
    { 2, 80, 4, 0, "a.b1", 0, SW_ETRUNC, "second peer missing" },
    { 257, 80, 4, 0, "a.b1", 0, SW_ERANGE, "over SW_PROTO_MAX_PEERS" },
    { 0xffffffffu, 80, 4, 0, "a.b1", 0, SW_ERANGE, "n = 2^32 - 1" },
    { 0, 80, 4, 0, "a.b1", 0, SW_EPARSE, "trailing entry" },
  };
  char long_host[66];
  memset(long_host, 'h', sizeof long_host);
  for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
    sw_msgbuf_clear(&b);
    assert_int_equal(sw_msgbuf_begin(&b, SW_MSG_PEERS, 1), 0);
    sw_msgbuf_put_u32(&b, 3);
    sw_msgbuf_put_u32(&b, cases[i].n);
    put_peer(&b, 7, cases[i].port, cases[i].len, cases[i].pad,
             cases[i].len > 4 ? long_host : cases[i].host);
    if (cases[i].second)
      put_peer(&b, 7, 81, 3, 0, "c.d");
    assert_int_equal(sw_msgbuf_finish(&b, &d), 0);
    int err = decode_err(&b, &d);
    if (err != cases[i].err)
      fail_msg("PEERS %s: %s (%s)", cases[i].what, sw_err_name(err), d.msg);
  }
  /* Distinct ids decode; the same entry with a second id does too. */
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_msgbuf_begin(&b, SW_MSG_PEERS, 1), 0);
  sw_msgbuf_put_u32(&b, 3);
  sw_msgbuf_put_u32(&b, 2);
  put_peer(&b, 7, 80, 4, 0, "a.b1");
  put_peer(&b, 8, 80, 4, 0, "a.b1");
  assert_int_equal(sw_msgbuf_finish(&b, &d), 0);
  assert_int_equal(decode_err(&b, &d), 0);
  sw_msgbuf_clear(&b);

  /* PEER_HELLO and PEER_AUTH: fixed layouts. */
  sw_msg_peer_hello ph = { 0x01020304u, { 0 } };
  for (int i = 0; i < SW_PROTO_NONCE_SIZE; i++)
    ph.nonce[i] = (uint8_t)(3 * i + 1);
  assert_int_equal(sw_proto_encode_peer_hello(&b, 46, &ph, &d), 0);
  assert_int_equal(b.n, SW_PROTO_HEADER_SIZE + 36);
  const uint8_t id_wire[4] = { 4, 3, 2, 1 };
  assert_memory_equal(b.p + SW_PROTO_HEADER_SIZE, id_wire, 4);
  assert_memory_equal(b.p + SW_PROTO_HEADER_SIZE + 4, ph.nonce, 32);
  decode_ok(&b, &m);
  assert_int_equal(m.h.type, SW_MSG_PEER_HELLO);
  assert_int_equal(m.u.peer_hello.id, ph.id);
  assert_memory_equal(m.u.peer_hello.nonce, ph.nonce, 32);
  sw_proto_msg_free(&m);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);
  /* PEER_CHALLENGE: the same layout, its own type. */
  assert_int_equal(sw_proto_encode_peer_challenge(&b, 45, &ph, &d), 0);
  assert_int_equal(b.n, SW_PROTO_HEADER_SIZE + 36);
  decode_ok(&b, &m);
  assert_int_equal(m.h.type, SW_MSG_PEER_CHALLENGE);
  assert_int_equal(m.u.peer_hello.id, ph.id);
  assert_memory_equal(m.u.peer_hello.nonce, ph.nonce, 32);
  sw_proto_msg_free(&m);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);

  sw_msg_peer_auth pa = { 0xfffffffeu, { 0 } };
  for (int i = 0; i < SW_PROTO_MAC_SIZE; i++)
    pa.mac[i] = (uint8_t)(250 - i);
  assert_int_equal(sw_proto_encode_peer_auth(&b, 47, &pa, &d), 0);
  assert_int_equal(b.n, SW_PROTO_HEADER_SIZE + 36);
  assert_memory_equal(b.p + SW_PROTO_HEADER_SIZE + 4, pa.mac, 32);
  decode_ok(&b, &m);
  assert_int_equal(m.u.peer_auth.id, pa.id);
  assert_memory_equal(m.u.peer_auth.mac, pa.mac, 32);
  sw_proto_msg_free(&m);
  check_truncations(&b, 1);
  /* A longer payload is refused from the header; by the decoder too. */
  sw_msg_header h;
  const uint8_t *p = only_message(&b, &h);
  uint8_t longer[37] = { 0 };
  memcpy(longer, p, 36);
  assert_int_equal(sw_proto_decode_peer_auth(&m.u.peer_auth, longer, 37, &d), SW_EPARSE);
  assert_int_equal(sw_proto_decode_peer_hello(&m.u.peer_hello, longer, 37, &d), SW_EPARSE);
  uint8_t hdr[16];
  put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, SW_MSG_PEER_HELLO, 37);
  assert_int_equal(sw_wire_parse_header(hdr, &h, &d), SW_ETOOBIG);
  put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, SW_MSG_PEER_AUTH, 35);
  assert_int_equal(sw_wire_parse_header(hdr, &h, &d), SW_EPARSE);
  put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, SW_MSG_PEER_CHALLENGE, 37);
  assert_int_equal(sw_wire_parse_header(hdr, &h, &d), SW_ETOOBIG);
  sw_msgbuf_free(&want);
  sw_msgbuf_free(&b);
}

/* A SWAP frame carries its ranks after the strips; other modes' bytes are
 * what they were before SWAP existed. */
static void
test_swap_frame(void **state)
{
  (void)state;
  sw_msgbuf b, want;
  sw_msg m;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);
  sw_msgbuf_init(&want);
  sw_strip_range strips[] = { { 0, 10 }, { 12, 40 } };
  uint32_t ranks[8] = { 5, 3, 9, 0, 1, 2, 7, 100000 };
  sw_msg_frame fr = { .view = { 15, 25.5, 320, 240, 1.5 }, .axis = 1,
                      .mode = SW_FRAME_SWAP, .lo = 4, .hi = 11, .nstrips = 2,
                      .strips = strips, .nranks = 4, .ranks = ranks };
  assert_int_equal(sw_proto_encode_frame(&b, 90, &fr, &d), 0);
  /* The layout: the LAYERS frame's bytes, then u32 nranks and the ids. */
  assert_int_equal(sw_msgbuf_begin(&want, SW_MSG_FRAME, 90), 0);
  sw_msgbuf_put_f64(&want, 15);
  sw_msgbuf_put_f64(&want, 25.5);
  sw_msgbuf_put_u32(&want, 320);
  sw_msgbuf_put_u32(&want, 240);
  sw_msgbuf_put_f64(&want, 1.5);
  sw_msgbuf_put_u8(&want, 1);
  sw_msgbuf_put_u8(&want, SW_FRAME_SWAP);
  sw_msgbuf_put_u16(&want, 0);
  sw_msgbuf_put_u32(&want, 4);
  sw_msgbuf_put_u32(&want, 11);
  sw_msgbuf_put_u32(&want, 2);
  for (int i = 0; i < 2; i++) {
    sw_msgbuf_put_u32(&want, strips[i].v0);
    sw_msgbuf_put_u32(&want, strips[i].v1);
  }
  size_t layers_n = want.n;
  sw_msgbuf_put_u32(&want, 4);
  for (int i = 0; i < 4; i++)
    sw_msgbuf_put_u32(&want, ranks[i]);
  assert_int_equal(sw_msgbuf_finish(&want, &d), 0);
  assert_int_equal(b.n, want.n);
  assert_memory_equal(b.p, want.p, b.n);
  decode_ok(&b, &m);
  const sw_msg_frame *o = &m.u.frame;
  assert_int_equal(o->mode, SW_FRAME_SWAP);
  assert_true(o->lo == 4 && o->hi == 11 && o->axis == 1);
  assert_true(o->view.width == 320 && o->view.height == 240 && o->view.zoom == 1.5);
  assert_int_equal(o->nstrips, 2);
  assert_memory_equal(o->strips, strips, sizeof strips);
  assert_int_equal(o->nranks, 4);
  assert_memory_equal(o->ranks, ranks, 4 * sizeof *ranks);
  sw_proto_msg_free(&m);
  check_truncations(&b, 1);
  sw_msgbuf_clear(&b);

  /* The same frame as LAYERS: byte-identical to the SWAP frame without its
   * rank list (mode byte aside): nothing new on the wire. */
  fr.mode = SW_FRAME_LAYERS;
  fr.nranks = 0;
  fr.ranks = NULL;
  assert_int_equal(sw_proto_encode_frame(&b, 90, &fr, &d), 0);
  assert_int_equal(b.n, layers_n);
  want.p[SW_PROTO_HEADER_SIZE + 33] = SW_FRAME_LAYERS;
  assert_memory_equal(b.p + SW_PROTO_HEADER_SIZE, want.p + SW_PROTO_HEADER_SIZE,
                      layers_n - SW_PROTO_HEADER_SIZE);
  decode_ok(&b, &m);
  assert_int_equal(m.u.frame.nranks, 0);
  assert_null(m.u.frame.ranks);
  sw_proto_msg_free(&m);
  /* A LAYERS frame with a rank list after its strips has trailing bytes. */
  want.p[SW_PROTO_HEADER_SIZE + 33] = SW_FRAME_LAYERS;
  assert_int_equal(decode_err(&want, &d), SW_EPARSE);
  want.p[SW_PROTO_HEADER_SIZE + 33] = SW_FRAME_SWAP;
  sw_msgbuf_clear(&b);
  /* Other modes carry no ranks. */
  const int modes[] = { SW_FRAME_SHEARED, SW_FRAME_LAYERS, SW_FRAME_ROWS };
  for (int i = 0; i < 3; i++) {
    fr.mode = modes[i];
    fr.nranks = 2;
    fr.ranks = ranks;
    assert_int_equal(sw_proto_encode_frame(&b, 91, &fr, &d), SW_EINVAL);
    fr.nranks = 0;
    assert_int_equal(sw_proto_encode_frame(&b, 91, &fr, &d), SW_EINVAL);
    fr.ranks = NULL;
    assert_int_equal(sw_proto_encode_frame(&b, 91, &fr, &d), 0);
    decode_ok(&b, &m);
    assert_int_equal(m.u.frame.nranks, 0);
    assert_null(m.u.frame.ranks);
    sw_proto_msg_free(&m);
    sw_msgbuf_clear(&b);
  }

  /* SWAP's lo and hi follow the LAYERS rules (a range up to
   * SW_PROTO_MAX_DIM), except that a SWAP range may be empty: a rank with
   * no layers still takes part in the rounds.  err: LAYERS, SWAP. */
  fr.mode = SW_FRAME_SWAP;
  fr.ranks = ranks;
  fr.nranks = 1;
  const struct { uint32_t lo, hi; int err[2]; } ranges[] = {
    { 0, 1, { 0, 0 } }, { 0, SW_PROTO_MAX_DIM, { 0, 0 } }, { 4, 4, { SW_ERANGE, 0 } },
    { 5, 4, { SW_ERANGE, SW_ERANGE } }, { 0, 0, { SW_ERANGE, 0 } },
    { 0, SW_PROTO_MAX_DIM + 1, { SW_ERANGE, SW_ERANGE } },
  };
  const int ranged[] = { SW_FRAME_LAYERS, SW_FRAME_SWAP };
  for (size_t i = 0; i < sizeof ranges / sizeof *ranges; i++) {
    for (int k = 0; k < 2; k++) {
      int mode = ranged[k];
      fr.mode = mode;
      fr.nranks = mode == SW_FRAME_SWAP ? 1 : 0;
      fr.ranks = mode == SW_FRAME_SWAP ? ranks : NULL;
      fr.lo = ranges[i].lo;
      fr.hi = ranges[i].hi;
      assert_int_equal(sw_proto_encode_frame(&b, 92, &fr, &d), ranges[i].err[k]);
      if (ranges[i].err[k] == 0) {
        decode_ok(&b, &m);
        assert_true(m.u.frame.lo == ranges[i].lo && m.u.frame.hi == ranges[i].hi);
        sw_proto_msg_free(&m);
      }
      sw_msgbuf_clear(&b);
    }
  }
  /* The decoder checks the range too. */
  fr.mode = SW_FRAME_SWAP;
  fr.lo = 4;
  fr.hi = 11;
  fr.nranks = 1;
  fr.ranks = ranks;
  assert_int_equal(sw_proto_encode_frame(&b, 93, &fr, &d), 0);
  uint8_t *lo_p = b.p + SW_PROTO_HEADER_SIZE + 36;
  lo_p[0] = 12;   /* lo > hi */
  assert_int_equal(decode_err(&b, &d), SW_ERANGE);
  sw_msgbuf_clear(&b);

  /* nranks: a power of two in 1..256, ids distinct. */
  uint32_t *big = malloc((SW_PROTO_MAX_PEERS + 1) * sizeof *big);
  assert_non_null(big);
  for (uint32_t i = 0; i < SW_PROTO_MAX_PEERS + 1; i++)
    big[i] = 3 * i + 1;
  fr.ranks = big;
  for (uint32_t nr = 0; nr <= SW_PROTO_MAX_PEERS + 1; nr++) {
    fr.nranks = nr;
    int pow2 = nr != 0 && (nr & (nr - 1)) == 0 && nr <= SW_PROTO_MAX_PEERS;
    assert_int_equal(sw_proto_encode_frame(&b, 94, &fr, &d), pow2 ? 0 : SW_ERANGE);
    if (pow2) {
      decode_ok(&b, &m);
      assert_int_equal(m.u.frame.nranks, nr);
      assert_memory_equal(m.u.frame.ranks, big, nr * sizeof *big);
      sw_proto_msg_free(&m);
    }
    sw_msgbuf_clear(&b);
  }
  fr.nranks = 2 * SW_PROTO_MAX_PEERS;
  assert_int_equal(sw_proto_encode_frame(&b, 94, &fr, &d), SW_ERANGE);
  fr.nranks = 0x80000000u;   /* a power of two, but far too many */
  assert_int_equal(sw_proto_encode_frame(&b, 94, &fr, &d), SW_ERANGE);
  /* The most strips and ranks fit the FRAME bound. */
  sw_strip_range *all = malloc(SW_PROTO_MAX_STRIPS * sizeof *all);
  assert_non_null(all);
  for (uint32_t i = 0; i < SW_PROTO_MAX_STRIPS; i++)
    all[i] = (sw_strip_range){ 2 * i, 2 * i + 1 };
  fr.nstrips = SW_PROTO_MAX_STRIPS;
  fr.strips = all;
  fr.nranks = SW_PROTO_MAX_PEERS;
  assert_int_equal(sw_proto_encode_frame(&b, 94, &fr, &d), 0);
  decode_ok(&b, &m);
  assert_int_equal(m.u.frame.nranks, SW_PROTO_MAX_PEERS);
  sw_proto_msg_free(&m);
  sw_msgbuf_clear(&b);
  free(all);
  fr.nstrips = 2;
  fr.strips = strips;
  free(big);
  fr.ranks = ranks;
  fr.nranks = 8;
  ranks[6] = 9;   /* repeats ranks[2] */
  assert_int_equal(sw_proto_encode_frame(&b, 95, &fr, &d), SW_EPARSE);
  assert_non_null(strstr(d.msg, "twice"));
  ranks[6] = 7;
  fr.ranks = NULL;
  assert_int_equal(sw_proto_encode_frame(&b, 95, &fr, &d), SW_EINVAL);
  fr.ranks = ranks;
  assert_int_equal(b.n, 0);

  /* The decoder, on hand-made rank lists. */
  const struct { uint32_t nranks; int nids; uint32_t dup; int err; const char *what; } rc[] = {
    { 4, 4, 0, 0, "good" },
    { 0, 0, 0, SW_ERANGE, "no ranks" },
    { 3, 3, 0, SW_ERANGE, "3 ranks" },
    { 6, 6, 0, SW_ERANGE, "6 ranks" },
    { 512, 512, 0, SW_ERANGE, "512 ranks" },
    { 257, 257, 0, SW_ERANGE, "257 ranks" },
    { 4, 4, 1, SW_EPARSE, "duplicate rank" },
    { 4, 3, 0, SW_ETRUNC, "fewer ids than ranks" },
    { 4, 5, 0, SW_EPARSE, "more ids than ranks" },
    { 0x40000000u, 2, 0, SW_ERANGE, "2^30 ranks" },
  };
  for (size_t i = 0; i < sizeof rc / sizeof *rc; i++) {
    sw_msgbuf_clear(&b);
    /* want up to the strips, with a fresh rank list. */
    assert_int_equal(sw_msgbuf_begin(&b, SW_MSG_FRAME, 96), 0);
    sw_msgbuf_put_bytes(&b, want.p + SW_PROTO_HEADER_SIZE, layers_n - SW_PROTO_HEADER_SIZE);
    sw_msgbuf_put_u32(&b, rc[i].nranks);
    for (int k = 0; k < rc[i].nids; k++)
      sw_msgbuf_put_u32(&b, rc[i].dup && k == 3 ? 10 : 10u + (uint32_t)k);
    assert_int_equal(sw_msgbuf_finish(&b, &d), 0);
    int err = decode_err(&b, &d);
    if (err != rc[i].err)
      fail_msg("SWAP FRAME %s: %s (%s)", rc[i].what, sw_err_name(err), d.msg);
  }
  /* A SWAP frame that ends right after its strips (no nranks). */
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_msgbuf_begin(&b, SW_MSG_FRAME, 97), 0);
  sw_msgbuf_put_bytes(&b, want.p + SW_PROTO_HEADER_SIZE, layers_n - SW_PROTO_HEADER_SIZE);
  assert_int_equal(sw_msgbuf_finish(&b, &d), 0);
  assert_int_equal(decode_err(&b, &d), SW_ETRUNC);
  /* Mode 4 is still unknown. */
  fr.mode = 4;
  assert_int_equal(sw_proto_encode_frame(&b, 98, &fr, &d), SW_ERANGE);
  sw_msgbuf_free(&want);
  sw_msgbuf_free(&b);
}

/* ---- Stream decoder -------------------------------------------------------- */

typedef struct got_msg {
  sw_msg_header h;
  uint8_t *payload;
} got_msg;

/* Feeds `data` in chunks (chunk 0: random sizes from 1 to 300) and collects
 * the messages. */
static size_t
stream_collect(const uint8_t *data, size_t n, size_t chunk, got_msg *out, size_t max)
{
  sw_proto_stream s;
  sw_proto_stream_init(&s, 0, NULL);
  size_t got = 0, off = 0;
  unsigned seed = 12345;
  while (off < n) {
    size_t c = chunk;
    if (c == 0) {
      seed = seed * 1103515245u + 12345u;
      c = 1 + (seed >> 16) % 300;
    }
    if (c > n - off)
      c = n - off;
    const uint8_t *p = data + off;
    size_t left = c;
    while (left > 0) {
      size_t used;
      sw_diag d = { "" };
      int r = sw_proto_stream_feed(&s, p, left, &used, &d);
      if (r < 0)
        fail_msg("stream: %s", d.msg);
      assert_true(used <= left);
      p += used;
      left -= used;
      if (r == 1) {
        assert_true(got < max);
        out[got].h = s.hdr;
        out[got].payload = malloc(s.hdr.length + 1);
        memcpy(out[got].payload, s.buf, s.hdr.length);
        got++;
      } else {
        assert_int_equal(left, 0);
      }
    }
    off += c;
  }
  /* Nothing is left half-read: the data ended with a complete message. */
  assert_true(s.ready || s.hn == 0);
  sw_proto_stream_destroy(&s);
  return got;
}

static void
test_stream(void **state)
{
  (void)state;
  fixture fx;
  fixture_init(&fx, 10);
  sw_msgbuf b;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);
  /* A conversation's worth of messages back to back. */
  sw_msg_hello hello = { SW_PROTO_VERSION, "w0", 2, 2, 1.0, { 7 } };
  assert_int_equal(sw_proto_encode_hello(&b, 1, &hello, &d), 0);
  sw_msg_challenge ch = { { 1, 2, 3 } };
  assert_int_equal(sw_proto_encode_challenge(&b, 2, &ch, &d), 0);
  sw_msg_auth ok = { { 4 } };
  assert_int_equal(sw_proto_encode_auth_ok(&b, 3, &ok, &d), 0);
  sw_msg_scene sc;
  scene_of(&sc, &fx, 1, 1);
  assert_int_equal(sw_proto_encode_scene(&b, 4, &sc, &d), 0);
  sw_encoding *e = NULL;
  assert_int_equal(sw_encoding_build(&e, fx.vol, &fx.cls, 1, 1, 1, &d), 0);
  uint32_t *index = malloc(e->nrows * sizeof *index);
  for (size_t r = 0; r < e->nrows; r++)
    index[r] = (uint32_t)r;
  assert_int_equal(sw_proto_encode_rows(&b, 5, e, index, e->nrows, 1, 1, &d), 0);
  assert_int_equal(sw_proto_encode_empty(&b, SW_MSG_BYE, 6, &d), 0);
  assert_int_equal(sw_proto_encode_empty(&b, SW_MSG_BYE, 7, &d), 0);
  sw_msg_heartbeat hb = { 1, 2 };
  assert_int_equal(sw_proto_encode_heartbeat(&b, 8, &hb, &d), 0);
  enum { NMSG = 8 };

  got_msg a[NMSG + 1], c[NMSG + 1];
  size_t na = stream_collect(b.p, b.n, b.n, a, NMSG + 1);   /* all at once */
  assert_int_equal(na, NMSG);
  const size_t chunks[] = { 1, 2, 3, 15, 16, 17, 4096, 0 };
  for (size_t k = 0; k < sizeof chunks / sizeof *chunks; k++) {
    size_t nc = stream_collect(b.p, b.n, chunks[k], c, NMSG + 1);
    assert_int_equal(nc, NMSG);
    for (size_t i = 0; i < NMSG; i++) {
      assert_memory_equal(&a[i].h, &c[i].h, sizeof a[i].h);
      assert_memory_equal(a[i].payload, c[i].payload, a[i].h.length);
      free(c[i].payload);
    }
  }
  /* What came out decodes to what went in. */
  sw_msg m;
  assert_int_equal(a[4].h.type, SW_MSG_ROWS);
  assert_int_equal(sw_proto_decode(&m, &a[4].h, a[4].payload, &d), 0);
  check_rows_equal(&m.u.rows, e, index, e->nrows, 1);
  sw_proto_msg_free(&m);
  for (size_t i = 0; i < NMSG; i++)
    free(a[i].payload);

  /* take() hands the payload over. */
  sw_proto_stream s;
  sw_proto_stream_init(&s, 0, NULL);
  size_t used;
  assert_int_equal(sw_proto_stream_feed(&s, b.p, b.n, &used, &d), 1);
  uint8_t *mine = sw_proto_stream_take(&s);
  assert_non_null(mine);
  assert_null(s.buf);
  free(mine);
  assert_int_equal(sw_proto_stream_feed(&s, b.p + used, b.n - used, &used, &d), 1);
  assert_int_equal(s.hdr.type, SW_MSG_CHALLENGE);
  sw_proto_stream_destroy(&s);

  free(index);
  sw_encoding_free(e);
  sw_msgbuf_free(&b);
  fixture_free(&fx);
}

/* ---- sw_proto_stream_feed_all: the read loop ---- */

typedef struct feed_ctx {
  int n;              /* messages called back */
  uint32_t ids[16];
  int stop_at;        /* return 1 after this many (0: never) */
  int fail_at;        /* return SW_EIO after this many (0: never) */
} feed_ctx;

static int
feed_cb(void *arg, sw_msg *m, sw_diag *d)
{
  feed_ctx *f = arg;
  assert_true(f->n < 16);
  f->ids[f->n++] = m->h.id;
  if (f->fail_at && f->n == f->fail_at)
    return sw_diag_set(d, SW_EIO, "callback failed");
  return f->stop_at && f->n == f->stop_at;
}

static void
test_stream_feed_all(void **state)
{
  (void)state;
  sw_diag d = { "" };
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  sw_msg_heartbeat hb = { 1, 2 };
  for (uint32_t i = 1; i <= 5; i++)
    assert_int_equal(sw_proto_encode_heartbeat(&b, i, &hb, &d), 0);
  assert_int_equal(sw_proto_encode_empty(&b, SW_MSG_BYE, 6, &d), 0);

  /* Whole, and in every chunking: each message once, in order. */
  const size_t chunks[] = { 1, 7, 16, 17, 1000 };
  for (size_t k = 0; k < sizeof chunks / sizeof *chunks; k++) {
    sw_proto_stream s;
    sw_proto_stream_init(&s, 0, NULL);
    feed_ctx f = { 0 };
    for (size_t off = 0; off < b.n; off += chunks[k]) {
      size_t c = b.n - off < chunks[k] ? b.n - off : chunks[k];
      assert_int_equal(sw_proto_stream_feed_all(&s, b.p + off, c, feed_cb, &f, &d), 0);
    }
    assert_int_equal(f.n, 6);
    for (int i = 0; i < 6; i++)
      assert_int_equal(f.ids[i], (uint32_t)i + 1);
    sw_proto_stream_destroy(&s);
  }

  /* The callback stops it: the rest is not fed. */
  sw_proto_stream s;
  sw_proto_stream_init(&s, 0, NULL);
  feed_ctx f = { .stop_at = 2 };
  assert_int_equal(sw_proto_stream_feed_all(&s, b.p, b.n, feed_cb, &f, &d), 0);
  assert_int_equal(f.n, 2);
  sw_proto_stream_destroy(&s);

  /* Its error is returned, with its reason. */
  sw_proto_stream_init(&s, 0, NULL);
  feed_ctx g = { .fail_at = 3 };
  assert_int_equal(sw_proto_stream_feed_all(&s, b.p, b.n, feed_cb, &g, &d), SW_EIO);
  assert_string_equal(d.msg, "callback failed");
  assert_int_equal(g.n, 3);
  sw_proto_stream_destroy(&s);

  /* A message that does not decode: its error, and the header still names
   * it (s.ready, s.hdr); nothing called back for it. */
  sw_msgbuf bad;
  sw_msgbuf_init(&bad);
  assert_int_equal(sw_proto_encode_heartbeat(&bad, 1, &hb, &d), 0);
  uint8_t hdr[16];
  put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, SW_MSG_HEARTBEAT, 16);
  assert_int_equal(sw_msgbuf_reserve(&bad, 32), 0);
  memcpy(bad.p + bad.n, hdr, 16);
  memset(bad.p + bad.n + 16, 0xff, 16);   /* NaN times: the header passes, the decoder not */
  bad.n += 32;
  sw_proto_stream_init(&s, 0, NULL);
  feed_ctx h = { 0 };
  int err = sw_proto_stream_feed_all(&s, bad.p, bad.n, feed_cb, &h, &d);
  assert_true(err < 0);
  assert_int_equal(h.n, 1);
  assert_true(s.ready);
  assert_int_equal(s.hdr.type, SW_MSG_HEARTBEAT);
  sw_proto_stream_destroy(&s);

  /* A stream error (not our magic): returned, nothing called back. */
  sw_proto_stream_init(&s, 0, NULL);
  feed_ctx j = { 0 };
  const char junk[] = "GET / HTTP/1.1\r\nHost: x\r\n\r\n";
  assert_true(sw_proto_stream_feed_all(&s, junk, sizeof junk - 1, feed_cb, &j, &d) < 0);
  assert_int_equal(j.n, 0);
  assert_false(s.ready);
  sw_proto_stream_destroy(&s);
  sw_msgbuf_free(&bad);
  sw_msgbuf_free(&b);
}

static void
test_stream_hostile(void **state)
{
  (void)state;
  sw_diag d = { "" };
  sw_proto_stream s;
  size_t used;
  uint8_t hdr[16];

  /* An oversized declared length is refused on its header, nothing allocated. */
  sw_proto_stream_init(&s, 1 << 20, NULL);
  put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, SW_MSG_ROWS, 512u << 20);   /* legal type-wise */
  assert_int_equal(sw_proto_stream_feed(&s, hdr, 16, &used, &d), SW_ETOOBIG);
  assert_null(s.buf);
  /* And the stream stays failed. */
  assert_int_equal(sw_proto_stream_feed(&s, hdr, 16, &used, &d), SW_ETOOBIG);
  sw_proto_stream_destroy(&s);

  sw_proto_stream_init(&s, 0, NULL);
  put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, SW_MSG_HELLO, 100000);
  for (int i = 0; i < 15; i++)
    assert_int_equal(sw_proto_stream_feed(&s, hdr + i, 1, &used, &d), 0);
  assert_int_equal(sw_proto_stream_feed(&s, hdr + 15, 1, &used, &d), SW_ETOOBIG);
  assert_null(s.buf);
  sw_proto_stream_destroy(&s);

  /* Garbage: not our magic. */
  sw_proto_stream_init(&s, 0, NULL);
  const char junk[] = "GET / HTTP/1.1\r\nHost: x\r\n\r\n";
  assert_int_equal(sw_proto_stream_feed(&s, junk, sizeof junk - 1, &used, &d), SW_EPROTO);
  assert_int_equal(used, 16);
  sw_proto_stream_destroy(&s);

  /* A big legal declaration grows the buffer with the bytes that arrive. */
  sw_proto_stream_init(&s, 0, NULL);
  put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, SW_MSG_STRIP, 200u << 20);
  assert_int_equal(sw_proto_stream_feed(&s, hdr, 16, &used, &d), 0);
  uint8_t some[100] = { 0 };
  assert_int_equal(sw_proto_stream_feed(&s, some, sizeof some, &used, &d), 0);
  assert_true(s.bcap <= 4096);
  sw_proto_stream_destroy(&s);

  /* With a connection state, an unauthenticated ROWS header is refused
   * before its payload is read. */
  sw_proto_conn conn;
  sw_proto_conn_init(&conn, SW_ROLE_WORKER);
  sw_proto_stream_init(&s, 0, &conn);
  put_header(hdr, SW_PROTO_MAGIC, SW_PROTO_VERSION, SW_MSG_ROWS, 1000);
  assert_int_equal(sw_proto_stream_feed(&s, hdr, 16, &used, &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "before authentication"));
  assert_null(s.buf);
  sw_proto_stream_destroy(&s);
}

/* ---- Connection state ------------------------------------------------------ */

/* Runs a conversation from the coordinator's side (recv: from the worker). */
static void
test_state_machine(void **state)
{
  (void)state;
  sw_proto_conn c, w;
  sw_diag d = { "" };
  sw_proto_conn_init(&c, SW_ROLE_COORDINATOR);
  sw_proto_conn_init(&w, SW_ROLE_WORKER);
  /* The legal order, seen from both ends. */
  const struct { int type; int from_worker; } conv[] = {
    { SW_MSG_HELLO, 1 }, { SW_MSG_CHALLENGE, 0 }, { SW_MSG_AUTH, 1 }, { SW_MSG_AUTH_OK, 0 },
    { SW_MSG_CALIBRATE, 0 }, { SW_MSG_HEARTBEAT, 1 }, { SW_MSG_CALIBRATE_RESULT, 1 },
    { SW_MSG_SCENE, 0 }, { SW_MSG_ROWS, 0 }, { SW_MSG_FRAME, 0 }, { SW_MSG_HEARTBEAT, 0 },
    { SW_MSG_STRIP, 1 }, { SW_MSG_DROP_ROWS, 0 }, { SW_MSG_ERROR, 1 }, { SW_MSG_STRIP, 1 },
    { SW_MSG_BYE, 0 },
  };
  for (size_t i = 0; i < sizeof conv / sizeof *conv; i++) {
    int t = conv[i].type;
    if (conv[i].from_worker) {
      assert_int_equal(sw_proto_conn_sending(&w, t, &d), 0);
      assert_int_equal(sw_proto_conn_expect(&c, t, &d), 0);
    } else {
      assert_int_equal(sw_proto_conn_sending(&c, t, &d), 0);
      assert_int_equal(sw_proto_conn_expect(&w, t, &d), 0);
    }
    if (t == SW_MSG_AUTH_OK) {
      assert_true(sw_proto_conn_authenticated(&c));
      assert_true(sw_proto_conn_authenticated(&w));
    }
  }
  assert_int_equal(c.state, SW_PS_CLOSED);
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_HEARTBEAT, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_FRAME, &d), SW_EPROTO);

  /* Coordinator side: every type other than HELLO (and ERROR, BYE) is
   * refused as a first message, and every authenticated-only type is refused
   * at every handshake step. */
  for (int t = SW_MSG_UNKNOWN; t <= SW_MSG_LAST; t++) {
    sw_proto_conn_init(&c, SW_ROLE_COORDINATOR);
    int r = sw_proto_conn_expect(&c, t, &d);
    if (t == SW_MSG_HELLO || t == SW_MSG_ERROR || t == SW_MSG_BYE)
      assert_int_equal(r, 0);
    else
      assert_int_equal(r, SW_EPROTO);
  }
  const int auth_only[] = { SW_MSG_STRIP, SW_MSG_HEARTBEAT, SW_MSG_CALIBRATE_RESULT };
  for (int step = 0; step < 3; step++) {
    for (size_t k = 0; k < 3; k++) {
      sw_proto_conn_init(&c, SW_ROLE_COORDINATOR);
      if (step >= 1)
        assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_HELLO, &d), 0);
      if (step >= 2) {
        assert_int_equal(sw_proto_conn_sending(&c, SW_MSG_CHALLENGE, &d), 0);
        assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_AUTH, &d), 0);
      }
      assert_int_equal(sw_proto_conn_expect(&c, auth_only[k], &d), SW_EPROTO);
      assert_non_null(strstr(d.msg, "before authentication"));
    }
  }

  /* Out of order: AUTH before CHALLENGE, a second HELLO, AUTH from the
   * coordinator's own direction, a worker sending a coordinator message. */
  sw_proto_conn_init(&c, SW_ROLE_COORDINATOR);
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_HELLO, &d), 0);
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_AUTH, &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "out of order"));
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_HELLO, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_CHALLENGE, &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "only the coordinator"));
  assert_int_equal(sw_proto_conn_sending(&c, SW_MSG_AUTH_OK, &d), SW_EPROTO);   /* not yet */

  /* AUTH_FAIL ends it. */
  sw_proto_conn_init(&w, SW_ROLE_WORKER);
  assert_int_equal(sw_proto_conn_sending(&w, SW_MSG_HELLO, &d), 0);
  assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_CHALLENGE, &d), 0);
  assert_int_equal(sw_proto_conn_sending(&w, SW_MSG_AUTH, &d), 0);
  assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_AUTH_FAIL, &d), 0);
  assert_false(sw_proto_conn_authenticated(&w));
  assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_AUTH_OK, &d), SW_EPROTO);
  /* An ERROR during the handshake ends it too. */
  sw_proto_conn_init(&w, SW_ROLE_WORKER);
  assert_int_equal(sw_proto_conn_sending(&w, SW_MSG_HELLO, &d), 0);
  assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_ERROR, &d), 0);
  assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_CHALLENGE, &d), SW_EPROTO);

  /* Authenticated, but in the wrong order: rows before a scene, a strip
   * before any frame, a calibration result nobody asked for, a second
   * handshake message. */
  sw_proto_conn_init(&w, SW_ROLE_WORKER);
  sw_proto_conn_init(&c, SW_ROLE_COORDINATOR);
  const int hs[] = { SW_MSG_HELLO, SW_MSG_CHALLENGE, SW_MSG_AUTH, SW_MSG_AUTH_OK };
  for (int i = 0; i < 4; i++) {
    assert_int_equal(i % 2 ? sw_proto_conn_expect(&w, hs[i], &d)
                           : sw_proto_conn_sending(&w, hs[i], &d), 0);
    assert_int_equal(i % 2 ? sw_proto_conn_sending(&c, hs[i], &d)
                           : sw_proto_conn_expect(&c, hs[i], &d), 0);
  }
  assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_ROWS, &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "before SCENE"));
  assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_FRAME, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_DROP_ROWS, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_STRIP, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_CALIBRATE_RESULT, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_HELLO, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_AUTH, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_AUTH_OK, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_STRIP, &d), SW_EPROTO);   /* wrong way */
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_SCENE, &d), SW_EPROTO);   /* wrong way */
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_LAST, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&c, 0x7fff, &d), SW_EPROTO);
  /* Errors after authentication are reports, not the end. */
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_ERROR, &d), 0);
  assert_true(sw_proto_conn_authenticated(&c));
}

/* Both ends of a peer connection through the handshake: k connects, a
 * accepts. */
static void
peer_handshake(sw_proto_conn *k, sw_proto_conn *a)
{
  sw_diag d = { "" };
  sw_proto_conn_init(k, SW_ROLE_PEER_CONNECT);
  sw_proto_conn_init(a, SW_ROLE_PEER_ACCEPT);
  assert_int_equal(sw_proto_conn_sending(k, SW_MSG_PEER_HELLO, &d), 0);
  assert_int_equal(sw_proto_conn_expect(a, SW_MSG_PEER_HELLO, &d), 0);
  assert_int_equal(sw_proto_conn_sending(a, SW_MSG_PEER_CHALLENGE, &d), 0);
  assert_int_equal(sw_proto_conn_expect(k, SW_MSG_PEER_CHALLENGE, &d), 0);
  assert_int_equal(sw_proto_conn_sending(k, SW_MSG_PEER_AUTH, &d), 0);
  assert_int_equal(sw_proto_conn_expect(a, SW_MSG_PEER_AUTH, &d), 0);
  assert_false(sw_proto_conn_authenticated(k));
  assert_false(sw_proto_conn_authenticated(a));
  assert_int_equal(sw_proto_conn_sending(a, SW_MSG_PEER_AUTH, &d), 0);
  assert_int_equal(sw_proto_conn_expect(k, SW_MSG_PEER_AUTH, &d), 0);
  assert_true(sw_proto_conn_authenticated(k));
  assert_true(sw_proto_conn_authenticated(a));
}

/* Peer connections (SW_ROLE_PEER_CONNECT / _ACCEPT), and the peer messages
 * on coordinator-worker connections. */
static void
test_peer_state_machine(void **state)
{
  (void)state;
  sw_proto_conn k, a, c, w;
  sw_diag d = { "" };

  /* The handshake from both ends' view, then strips and heartbeats both
   * ways (no FRAME needed), an ERROR report, and BYE. */
  peer_handshake(&k, &a);
  const struct { int type; int from_connector; } conv[] = {
    { SW_MSG_STRIP, 1 }, { SW_MSG_STRIP, 0 }, { SW_MSG_HEARTBEAT, 0 }, { SW_MSG_HEARTBEAT, 1 },
    { SW_MSG_ERROR, 0 }, { SW_MSG_STRIP, 0 }, { SW_MSG_STRIP, 1 }, { SW_MSG_BYE, 1 },
  };
  for (size_t i = 0; i < sizeof conv / sizeof *conv; i++) {
    sw_proto_conn *from = conv[i].from_connector ? &k : &a;
    sw_proto_conn *to = conv[i].from_connector ? &a : &k;
    if (sw_proto_conn_sending(from, conv[i].type, &d) || sw_proto_conn_expect(to, conv[i].type, &d))
      fail_msg("step %zu (%s): %s", i, sw_wire_type_name(conv[i].type), d.msg);
  }
  assert_int_equal(k.state, SW_PS_CLOSED);
  assert_int_equal(a.state, SW_PS_CLOSED);
  assert_false(sw_proto_conn_authenticated(&a));
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_STRIP, &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "ended"));

  /* First message: only PEER_HELLO from the connector (and ERROR, BYE). */
  for (int t = SW_MSG_UNKNOWN; t <= SW_MSG_LAST; t++) {
    sw_proto_conn_init(&a, SW_ROLE_PEER_ACCEPT);
    int r = sw_proto_conn_expect(&a, t, &d);
    if (t == SW_MSG_PEER_HELLO || t == SW_MSG_ERROR || t == SW_MSG_BYE)
      assert_int_equal(r, 0);
    else
      assert_int_equal(r, SW_EPROTO);
    /* The connector receives nothing but ERROR or BYE before it spoke. */
    sw_proto_conn_init(&k, SW_ROLE_PEER_CONNECT);
    r = sw_proto_conn_expect(&k, t, &d);
    if (t == SW_MSG_ERROR || t == SW_MSG_BYE)
      assert_int_equal(r, 0);
    else
      assert_int_equal(r, SW_EPROTO);
  }

  /* No coordinator-worker message is legal on a peer connection, at any
   * step, either way; STRIP and HEARTBEAT only once it is ready. */
  for (int step = 0; step < 5; step++) {
    for (int t = SW_MSG_UNKNOWN + 1; t < SW_MSG_LAST; t++) {
      for (int side = 0; side < 2; side++) {
        sw_proto_conn_init(&k, SW_ROLE_PEER_CONNECT);
        sw_proto_conn_init(&a, SW_ROLE_PEER_ACCEPT);
        if (step == 4) {
          peer_handshake(&k, &a);
        } else {
          const int hs[] = { SW_MSG_PEER_HELLO, SW_MSG_PEER_CHALLENGE, SW_MSG_PEER_AUTH,
                             SW_MSG_PEER_AUTH };
          for (int i = 0; i < step; i++) {
            sw_proto_conn *from = i % 2 ? &a : &k, *to = i % 2 ? &k : &a;
            assert_int_equal(sw_proto_conn_sending(from, hs[i], &d), 0);
            assert_int_equal(sw_proto_conn_expect(to, hs[i], &d), 0);
          }
        }
        sw_proto_conn *rx = side ? &k : &a;
        int r = sw_proto_conn_expect(rx, t, &d);
        int peer_type = t == SW_MSG_STRIP || t == SW_MSG_HEARTBEAT || t == SW_MSG_ERROR ||
                        t == SW_MSG_BYE || t == SW_MSG_PEER_HELLO || t == SW_MSG_PEER_AUTH ||
                        t == SW_MSG_PEER_CHALLENGE;
        if (!peer_type) {
          assert_int_equal(r, SW_EPROTO);
          assert_non_null(strstr(d.msg, "on a peer connection"));
        } else if (t == SW_MSG_STRIP || t == SW_MSG_HEARTBEAT) {
          assert_int_equal(r, step == 4 ? 0 : SW_EPROTO);
          if (step != 4)
            assert_non_null(strstr(d.msg, "before authentication"));
        }
        /* Sending is checked the same way. */
        sw_proto_conn *tx = side ? &a : &k;
        if (!peer_type) {
          assert_int_equal(sw_proto_conn_sending(tx, t, &d), SW_EPROTO);
          assert_non_null(strstr(d.msg, "on a peer connection"));
        }
      }
    }
  }
  sw_proto_conn_init(&a, SW_ROLE_PEER_ACCEPT);
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_FRAME, &d), SW_EPROTO);
  assert_string_equal(d.msg, "proto: FRAME on a peer connection");
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_SCENE, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_HELLO, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_PEERS, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_PEER_PORT, &d), SW_EPROTO);
  /* Before the handshake: */
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_STRIP, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_LAST, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&a, 0x7fff, &d), SW_EPROTO);
  /* None of those moved it: the handshake still goes through. */
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_PEER_HELLO, &d), 0);

  /* Out of order: the acceptor sending PEER_HELLO, the connector answering
   * before the acceptor did, a second PEER_HELLO, PEER_AUTH after ready.
   * Above all, the acceptor cannot send its proof before the connector's
   * has come: it proves nothing to a party that has not proved itself. */
  sw_proto_conn_init(&a, SW_ROLE_PEER_ACCEPT);
  assert_int_equal(sw_proto_conn_sending(&a, SW_MSG_PEER_HELLO, &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "only the connecting peer"));
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_PEER_AUTH, &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "out of order"));
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_PEER_HELLO, &d), 0);
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_PEER_HELLO, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_PEER_AUTH, &d), SW_EPROTO);    /* a's turn */
  assert_int_equal(sw_proto_conn_sending(&a, SW_MSG_PEER_AUTH, &d), SW_EPROTO);   /* no proof yet */
  assert_int_equal(sw_proto_conn_sending(&a, SW_MSG_PEER_CHALLENGE, &d), 0);
  assert_int_equal(sw_proto_conn_sending(&a, SW_MSG_PEER_CHALLENGE, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_sending(&a, SW_MSG_PEER_AUTH, &d), SW_EPROTO);   /* k's turn */
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_PEER_CHALLENGE, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_PEER_AUTH, &d), 0);
  assert_false(sw_proto_conn_authenticated(&a));
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_PEER_AUTH, &d), SW_EPROTO);    /* a's turn */
  assert_int_equal(sw_proto_conn_sending(&a, SW_MSG_STRIP, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_sending(&a, SW_MSG_PEER_AUTH, &d), 0);
  assert_true(sw_proto_conn_authenticated(&a));
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_PEER_AUTH, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_PEER_HELLO, &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "after the peer handshake"));
  sw_proto_conn_init(&k, SW_ROLE_PEER_CONNECT);
  assert_int_equal(sw_proto_conn_sending(&k, SW_MSG_PEER_AUTH, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&k, SW_MSG_PEER_HELLO, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_sending(&k, SW_MSG_STRIP, &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "before authentication"));
  /* The connector: an acceptor's proof before its challenge is refused;
   * after its own proof it still waits for the acceptor's. */
  assert_int_equal(sw_proto_conn_sending(&k, SW_MSG_PEER_HELLO, &d), 0);
  assert_int_equal(sw_proto_conn_expect(&k, SW_MSG_PEER_AUTH, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&k, SW_MSG_PEER_CHALLENGE, &d), 0);
  assert_int_equal(sw_proto_conn_sending(&k, SW_MSG_PEER_AUTH, &d), 0);
  assert_int_equal(sw_proto_conn_sending(&k, SW_MSG_STRIP, &d), SW_EPROTO);
  assert_int_equal(sw_proto_conn_expect(&k, SW_MSG_PEER_AUTH, &d), 0);
  assert_true(sw_proto_conn_authenticated(&k));

  /* An ERROR before the handshake ends closes the connection, at every
   * step and either way; after it, it is a report. */
  for (int step = 0; step < 4; step++) {
    for (int side = 0; side < 2; side++) {
      sw_proto_conn_init(&k, SW_ROLE_PEER_CONNECT);
      sw_proto_conn_init(&a, SW_ROLE_PEER_ACCEPT);
      const int hs[] = { SW_MSG_PEER_HELLO, SW_MSG_PEER_CHALLENGE, SW_MSG_PEER_AUTH };
      for (int i = 0; i < step; i++) {
        sw_proto_conn *from = i % 2 ? &a : &k, *to = i % 2 ? &k : &a;
        assert_int_equal(sw_proto_conn_sending(from, hs[i], &d), 0);
        assert_int_equal(sw_proto_conn_expect(to, hs[i], &d), 0);
      }
      sw_proto_conn *rx = side ? &k : &a;
      assert_int_equal(sw_proto_conn_expect(rx, SW_MSG_ERROR, &d), 0);
      assert_int_equal(rx->state, SW_PS_CLOSED);
      assert_int_equal(sw_proto_conn_expect(rx, SW_MSG_PEER_AUTH, &d), SW_EPROTO);
      assert_int_equal(sw_proto_conn_expect(rx, SW_MSG_ERROR, &d), SW_EPROTO);
      assert_false(sw_proto_conn_authenticated(rx));
    }
  }
  peer_handshake(&k, &a);
  assert_int_equal(sw_proto_conn_expect(&k, SW_MSG_ERROR, &d), 0);
  assert_true(sw_proto_conn_authenticated(&k));
  assert_int_equal(sw_proto_conn_sending(&k, SW_MSG_ERROR, &d), 0);
  assert_true(sw_proto_conn_authenticated(&k));
  /* BYE closes, before the handshake too, sent or received. */
  sw_proto_conn_init(&k, SW_ROLE_PEER_CONNECT);
  assert_int_equal(sw_proto_conn_sending(&k, SW_MSG_BYE, &d), 0);
  assert_int_equal(k.state, SW_PS_CLOSED);
  assert_int_equal(sw_proto_conn_sending(&k, SW_MSG_PEER_HELLO, &d), SW_EPROTO);
  peer_handshake(&k, &a);
  assert_int_equal(sw_proto_conn_expect(&a, SW_MSG_BYE, &d), 0);
  assert_int_equal(a.state, SW_PS_CLOSED);
  assert_int_equal(sw_proto_conn_sending(&a, SW_MSG_STRIP, &d), SW_EPROTO);

  /* Coordinator-worker connections: no peer handshake message, at any
   * step, either way. */
  const int hs[] = { SW_MSG_HELLO, SW_MSG_CHALLENGE, SW_MSG_AUTH, SW_MSG_AUTH_OK };
  for (int step = 0; step <= 4; step++) {
    for (int t = SW_MSG_PEER_HELLO; t <= SW_MSG_PEER_CHALLENGE; t++) {
      sw_proto_conn_init(&c, SW_ROLE_COORDINATOR);
      sw_proto_conn_init(&w, SW_ROLE_WORKER);
      for (int i = 0; i < step; i++) {
        sw_proto_conn *from = i % 2 ? &c : &w, *to = i % 2 ? &w : &c;
        assert_int_equal(sw_proto_conn_sending(from, hs[i], &d), 0);
        assert_int_equal(sw_proto_conn_expect(to, hs[i], &d), 0);
      }
      sw_proto_conn *ends[] = { &c, &w };
      for (int e = 0; e < 2; e++) {
        assert_int_equal(sw_proto_conn_expect(ends[e], t, &d), SW_EPROTO);
        assert_non_null(strstr(d.msg, "on a coordinator connection"));
        assert_int_equal(sw_proto_conn_sending(ends[e], t, &d), SW_EPROTO);
        assert_non_null(strstr(d.msg, "on a coordinator connection"));
      }
    }
  }

  /* PEER_PORT (worker) and PEERS (coordinator): refused before the verdict,
   * legal once authenticated, no SCENE needed, repeatable. */
  for (int step = 0; step < 4; step++) {
    sw_proto_conn_init(&c, SW_ROLE_COORDINATOR);
    sw_proto_conn_init(&w, SW_ROLE_WORKER);
    for (int i = 0; i < step; i++) {
      sw_proto_conn *from = i % 2 ? &c : &w, *to = i % 2 ? &w : &c;
      assert_int_equal(sw_proto_conn_sending(from, hs[i], &d), 0);
      assert_int_equal(sw_proto_conn_expect(to, hs[i], &d), 0);
    }
    assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_PEER_PORT, &d), SW_EPROTO);
    assert_non_null(strstr(d.msg, "before authentication"));
    assert_int_equal(sw_proto_conn_sending(&w, SW_MSG_PEER_PORT, &d), SW_EPROTO);
    assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_PEERS, &d), SW_EPROTO);
    assert_non_null(strstr(d.msg, "before authentication"));
    assert_int_equal(sw_proto_conn_sending(&c, SW_MSG_PEERS, &d), SW_EPROTO);
  }
  sw_proto_conn_init(&c, SW_ROLE_COORDINATOR);
  sw_proto_conn_init(&w, SW_ROLE_WORKER);
  for (int i = 0; i < 4; i++) {
    sw_proto_conn *from = i % 2 ? &c : &w, *to = i % 2 ? &w : &c;
    assert_int_equal(sw_proto_conn_sending(from, hs[i], &d), 0);
    assert_int_equal(sw_proto_conn_expect(to, hs[i], &d), 0);
  }
  for (int rep = 0; rep < 2; rep++) {
    assert_int_equal(sw_proto_conn_sending(&w, SW_MSG_PEER_PORT, &d), 0);
    assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_PEER_PORT, &d), 0);
    assert_int_equal(sw_proto_conn_sending(&c, SW_MSG_PEERS, &d), 0);
    assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_PEERS, &d), 0);
  }
  /* Each only its own way. */
  assert_int_equal(sw_proto_conn_expect(&w, SW_MSG_PEER_PORT, &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "only the worker"));
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_PEERS, &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "only the coordinator"));
  assert_true(sw_proto_conn_authenticated(&c));
  assert_true(sw_proto_conn_authenticated(&w));
  /* And the coordinator connection still needs its FRAME for a STRIP. */
  assert_int_equal(sw_proto_conn_expect(&c, SW_MSG_STRIP, &d), SW_EPROTO);
}

/* The stream decoder with a peer connection's state: the handshake and
 * strips pass, a coordinator message is refused on its header. */
/* sw_proto_conn_sending_all: every message of a buffer, in order, against the
 * conversation; the first that may not go stops it. */
static void
test_sending_all(void **state)
{
  (void)state;
  sw_diag d = { "" };
  sw_msgbuf b;
  sw_msgbuf_init(&b);
  sw_msg_hello h;
  memset(&h, 0, sizeof h);
  h.version = SW_PROTO_VERSION;
  strcpy(h.name, "w");
  h.cores = h.threads = 1;
  h.slow = 1.0;
  assert_int_equal(sw_proto_encode_hello(&b, 0, &h, &d), 0);
  sw_proto_conn c;
  sw_proto_conn_init(&c, SW_ROLE_WORKER);
  assert_int_equal(sw_proto_conn_sending_all(&c, &b, &d), 0);
  assert_int_equal(c.state, SW_PS_CHALLENGE);
  /* An AUTH before the coordinator's CHALLENGE may not go. */
  sw_msg_auth a;
  memset(&a, 0, sizeof a);
  assert_int_equal(sw_proto_encode_auth(&b, 0, &a, &d), 0);
  sw_proto_conn_init(&c, SW_ROLE_WORKER);
  assert_int_equal(sw_proto_conn_sending_all(&c, &b, &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "AUTH"));
  /* An empty buffer is nothing to check. */
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_proto_conn_sending_all(&c, &b, &d), 0);
  sw_msgbuf_free(&b);
}

static void
test_peer_stream(void **state)
{
  (void)state;
  sw_msgbuf b;
  sw_diag d = { "" };
  sw_msgbuf_init(&b);
  sw_proto_conn a, k;
  sw_proto_conn_init(&a, SW_ROLE_PEER_ACCEPT);
  sw_proto_conn_init(&k, SW_ROLE_PEER_CONNECT);
  sw_proto_stream sa, sk;   /* what a and k receive */
  sw_proto_stream_init(&sa, 0, &a);
  sw_proto_stream_init(&sk, 0, &k);
  size_t used;

  sw_msg_peer_hello ph = { 3, { 9 } };
  assert_int_equal(sw_proto_conn_sending(&k, SW_MSG_PEER_HELLO, &d), 0);
  assert_int_equal(sw_proto_encode_peer_hello(&b, 0, &ph, &d), 0);
  /* Byte by byte. */
  for (size_t i = 0; i < b.n; i++) {
    int r = sw_proto_stream_feed(&sa, b.p + i, 1, &used, &d);
    assert_int_equal(used, 1);
    assert_int_equal(r, i + 1 == b.n ? 1 : 0);
  }
  assert_int_equal(sa.hdr.type, SW_MSG_PEER_HELLO);
  sw_msg m;
  assert_int_equal(sw_proto_decode(&m, &sa.hdr, sa.buf, &d), 0);
  assert_int_equal(m.u.peer_hello.id, 3);
  sw_msgbuf_clear(&b);

  sw_msg_peer_hello pc = { 4, { 1 } };
  assert_int_equal(sw_proto_conn_sending(&a, SW_MSG_PEER_CHALLENGE, &d), 0);
  assert_int_equal(sw_proto_encode_peer_challenge(&b, 0, &pc, &d), 0);
  assert_int_equal(sw_proto_stream_feed(&sk, b.p, b.n, &used, &d), 1);
  assert_int_equal(used, b.n);
  sw_msgbuf_clear(&b);
  sw_msg_peer_auth pa = { 3, { 2 } };
  assert_int_equal(sw_proto_conn_sending(&k, SW_MSG_PEER_AUTH, &d), 0);
  assert_int_equal(sw_proto_encode_peer_auth(&b, 0, &pa, &d), 0);
  assert_int_equal(sw_proto_stream_feed(&sa, b.p, b.n, &used, &d), 1);
  sw_msgbuf_clear(&b);

  /* The acceptor's proof, then a strip and a heartbeat, in one read. */
  pa.id = 4;
  assert_int_equal(sw_proto_conn_sending(&a, SW_MSG_PEER_AUTH, &d), 0);
  assert_int_equal(sw_proto_encode_peer_auth(&b, 0, &pa, &d), 0);
  float px[2 * 4] = { 0.5f, 0.25f, 0, 1, 0.5f, 0.25f, 0, 1 };
  sw_msg_strip st = { 0, 1, 2, 4, 1.0, 10, px, 0.0, 0.0, SW_STRIP_BODY_ZLIB, 0, 0 };
  assert_int_equal(sw_proto_conn_sending(&a, SW_MSG_STRIP, &d), 0);
  assert_int_equal(sw_proto_encode_strip(&b, 12, &st, 1, &d), 0);
  sw_msg_heartbeat hb = { 1, 0 };
  assert_int_equal(sw_proto_conn_sending(&a, SW_MSG_HEARTBEAT, &d), 0);
  assert_int_equal(sw_proto_encode_heartbeat(&b, 0, &hb, &d), 0);
  const int types[] = { SW_MSG_PEER_AUTH, SW_MSG_STRIP, SW_MSG_HEARTBEAT };
  size_t off = 0;
  for (int i = 0; i < 3; i++) {
    int r = sw_proto_stream_feed(&sk, b.p + off, b.n - off, &used, &d);
    if (r != 1)
      fail_msg("message %d: %d (%s)", i, r, d.msg);
    assert_int_equal(sk.hdr.type, types[i]);
    off += used;
  }
  assert_int_equal(off, b.n);
  assert_true(sw_proto_conn_authenticated(&a));
  assert_true(sw_proto_conn_authenticated(&k));
  sw_msgbuf_clear(&b);

  /* A FRAME on the peer connection: refused on its header, nothing read. */
  sw_strip_range one = { 0, 1 };
  sw_msg_frame fr = { .view = { 0, 0, 8, 8, 1 }, .nstrips = 1, .strips = &one };
  assert_int_equal(sw_proto_encode_frame(&b, 1, &fr, &d), 0);
  assert_int_equal(sw_proto_stream_feed(&sa, b.p, b.n, &used, &d), SW_EPROTO);
  assert_int_equal(used, SW_PROTO_HEADER_SIZE);
  assert_non_null(strstr(d.msg, "on a peer connection"));
  sw_proto_stream_destroy(&sa);

  /* A STRIP before the handshake, likewise. */
  sw_proto_conn_init(&a, SW_ROLE_PEER_ACCEPT);
  sw_proto_stream_init(&sa, 0, &a);
  sw_msgbuf_clear(&b);
  assert_int_equal(sw_proto_encode_strip(&b, 12, &st, 1, &d), 0);
  assert_int_equal(sw_proto_stream_feed(&sa, b.p, b.n, &used, &d), SW_EPROTO);
  assert_non_null(strstr(d.msg, "before authentication"));
  assert_null(sa.buf);
  sw_proto_stream_destroy(&sa);
  sw_proto_stream_destroy(&sk);
  sw_msgbuf_free(&b);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_header),
    cmocka_unit_test(test_writer_reader),
    cmocka_unit_test(test_small_messages),
    cmocka_unit_test(test_scene),
    cmocka_unit_test(test_rows),
    cmocka_unit_test(test_drop_frame_strip),
    cmocka_unit_test(test_band_message),
    cmocka_unit_test(test_zlib_bodies),
    cmocka_unit_test(test_raw_bodies),
    cmocka_unit_test(test_run_bodies),
    cmocka_unit_test(test_rows_validation),
    cmocka_unit_test(test_text_fields),
    cmocka_unit_test(test_stream),
    cmocka_unit_test(test_stream_hostile),
    cmocka_unit_test(test_state_machine),
    cmocka_unit_test(test_peer_messages),
    cmocka_unit_test(test_swap_frame),
    cmocka_unit_test(test_peer_state_machine),
    cmocka_unit_test(test_sending_all),
    cmocka_unit_test(test_peer_stream),
    cmocka_unit_test(test_stream_feed_all),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
