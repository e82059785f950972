/* proto.c: the cluster wire protocol (sw_proto.h): framing, the bounded
 * reader, per-message encoders and validating decoders, zlib bodies with a
 * hard inflate cap, the connection state machine and the stream decoder. */
#include "sw_proto.h"

#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <zlib.h>

/* ---- Type table ------------------------------------------------------------ */

/* Who sends a type, on each kind of connection: W and C on a coordinator-
 * worker connection, PC (the connecting worker) and PA (the accepting one)
 * on a peer connection.  A type without a bit of a kind is refused on that
 * kind of connection. */
#define SW__FROM_CONNECTOR 4
#define SW__FROM_ACCEPTOR 8
#define CW_DIRS (SW_PROTO_FROM_WORKER | SW_PROTO_FROM_COORDINATOR)
#define PEER_DIRS (SW__FROM_CONNECTOR | SW__FROM_ACCEPTOR)
#define W SW_PROTO_FROM_WORKER
#define C SW_PROTO_FROM_COORDINATOR
#define PC SW__FROM_CONNECTOR
#define PA SW__FROM_ACCEPTOR
#define MIB (1024u * 1024u)

/* Fixed parts of the variable-length payloads. */
#define HELLO_FIXED 47u    /* u16 version, u8 len, u16 cores, u16 threads, f64 slow, nonce */
#define SCENE_FIXED 86u
#define ROWS_FIXED 24u
#define DROP_FIXED 8u
#define FRAME_FIXED 48u
#define STRIP_FIXED 32u
#define ERROR_FIXED 6u
#define PEERS_FIXED 8u     /* u32 self, u32 n */
#define PEER_ENTRY 8u      /* u32 id, u16 port, u8 host length, u8 0 */
#define PEERS_MAX (PEERS_FIXED + SW_PROTO_MAX_PEERS * (PEER_ENTRY + SW_PROTO_HOST_MAX))

/* The largest FRAME (a SWAP frame with every strip and rank) fits its bound. */
_Static_assert(FRAME_FIXED + 8ull * SW_PROTO_MAX_STRIPS + 4 + 4ull * SW_PROTO_MAX_PEERS <= MIB,
               "FRAME bound");

static const struct {
  const char *name;
  int dir;
  uint32_t min, max;
} sw__msg_info[SW_MSG_LAST] = {
  [SW_MSG_UNKNOWN] = { "UNKNOWN", 0, 0, 0 },
  [SW_MSG_HELLO] = { "HELLO", W, HELLO_FIXED + 1, 256 },
  [SW_MSG_CHALLENGE] = { "CHALLENGE", C, SW_PROTO_NONCE_SIZE, SW_PROTO_NONCE_SIZE },
  [SW_MSG_AUTH] = { "AUTH", W, SW_PROTO_MAC_SIZE, SW_PROTO_MAC_SIZE },
  [SW_MSG_AUTH_OK] = { "AUTH_OK", C, SW_PROTO_MAC_SIZE, SW_PROTO_MAC_SIZE },
  [SW_MSG_AUTH_FAIL] = { "AUTH_FAIL", C, 0, 0 },
  [SW_MSG_SCENE] = { "SCENE", C, SCENE_FIXED, 2 * MIB },
  [SW_MSG_ROWS] = { "ROWS", C, ROWS_FIXED, 1024 * MIB },
  [SW_MSG_DROP_ROWS] = { "DROP_ROWS", C, DROP_FIXED, 64 * MIB },
  [SW_MSG_FRAME] = { "FRAME", C, FRAME_FIXED, 1 * MIB },
  [SW_MSG_STRIP] = { "STRIP", W | PC | PA, STRIP_FIXED, 256 * MIB },
  [SW_MSG_HEARTBEAT] = { "HEARTBEAT", W | C | PC | PA, 16, 16 },
  [SW_MSG_CALIBRATE] = { "CALIBRATE", C, 36, 36 },
  [SW_MSG_CALIBRATE_RESULT] = { "CALIBRATE_RESULT", W, 16, 16 },
  [SW_MSG_ERROR] = { "ERROR", W | C | PC | PA, ERROR_FIXED, ERROR_FIXED + SW_PROTO_TEXT_MAX },
  [SW_MSG_BYE] = { "BYE", W | C | PC | PA, 0, 0 },
  [SW_MSG_PEER_PORT] = { "PEER_PORT", W, 4, 4 },
  [SW_MSG_PEERS] = { "PEERS", C, PEERS_FIXED, PEERS_MAX },
  [SW_MSG_PEER_HELLO] = { "PEER_HELLO", PC, 4 + SW_PROTO_NONCE_SIZE, 4 + SW_PROTO_NONCE_SIZE },
  [SW_MSG_PEER_AUTH] = { "PEER_AUTH", PC | PA, 4 + SW_PROTO_MAC_SIZE, 4 + SW_PROTO_MAC_SIZE },
  [SW_MSG_PEER_CHALLENGE] = { "PEER_CHALLENGE", PA, 4 + SW_PROTO_NONCE_SIZE,
                              4 + SW_PROTO_NONCE_SIZE },
};

#undef W
#undef C
#undef PC
#undef PA

static int
sw__type_ok(int type)
{
  return type > SW_MSG_UNKNOWN && type < SW_MSG_LAST;
}

const char *
sw_wire_type_name(int type)
{
  return sw__type_ok(type) ? sw__msg_info[type].name : "UNKNOWN";
}

uint32_t
sw_wire_max_payload(int type)
{
  return sw__type_ok(type) ? sw__msg_info[type].max : 0;
}

uint32_t
sw_wire_min_payload(int type)
{
  return sw__type_ok(type) ? sw__msg_info[type].min : 0;
}

/* The public bits: peer messages travel from worker to worker, so a worker
 * is their sender. */
int
sw_wire_direction(int type)
{
  if (!sw__type_ok(type))
    return 0;
  int dir = sw__msg_info[type].dir;
  return (dir & CW_DIRS) | (dir & PEER_DIRS ? SW_PROTO_FROM_WORKER : 0);
}

/* ---- Little-endian loads and stores ---------------------------------------- */

static uint16_t
sw__ld16(const uint8_t *p)
{
  return (uint16_t)(p[0] | (unsigned)p[1] << 8);
}

static uint32_t
sw__ld32(const uint8_t *p)
{
  return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static uint64_t
sw__ld64(const uint8_t *p)
{
  return (uint64_t)sw__ld32(p) | (uint64_t)sw__ld32(p + 4) << 32;
}

static void
sw__st16(uint8_t *p, uint16_t v)
{
  p[0] = (uint8_t)v;
  p[1] = (uint8_t)(v >> 8);
}

static void
sw__st32(uint8_t *p, uint32_t v)
{
  for (int i = 0; i < 4; i++)
    p[i] = (uint8_t)(v >> (8 * i));
}

static void
sw__st64(uint8_t *p, uint64_t v)
{
  sw__st32(p, (uint32_t)v);
  sw__st32(p + 4, (uint32_t)(v >> 32));
}

static uint32_t
sw__f32_bits(float f)
{
  uint32_t u;
  memcpy(&u, &f, sizeof u);
  return u;
}

static float
sw__bits_f32(uint32_t u)
{
  float f;
  memcpy(&f, &u, sizeof f);
  return f;
}

/* ---- Header ---------------------------------------------------------------- */

int
sw_wire_parse_header(const uint8_t hdr[SW_PROTO_HEADER_SIZE], sw_msg_header *out,
                     sw_diag *diag)
{
  sw_msg_header h;
  h.magic = sw__ld32(hdr);
  h.version = sw__ld16(hdr + 4);
  h.type = sw__ld16(hdr + 6);
  h.length = sw__ld32(hdr + 8);
  h.id = sw__ld32(hdr + 12);
  if (h.magic != SW_PROTO_MAGIC)
    return sw_diag_set(diag, SW_EPROTO, "proto: bad magic 0x%08x (not a shearwarp peer)",
                       (unsigned)h.magic);
  if (h.version != SW_PROTO_VERSION)
    return sw_diag_set(diag, SW_EPROTO, "proto: protocol version %u, this end speaks %d",
                       (unsigned)h.version, SW_PROTO_VERSION);
  if (!sw__type_ok(h.type))
    return sw_diag_set(diag, SW_EPARSE, "proto: unknown message type %u", (unsigned)h.type);
  if (h.length > sw__msg_info[h.type].max)
    return sw_diag_set(diag, SW_ETOOBIG, "proto: %s declares %lu payload bytes, at most %lu",
                       sw__msg_info[h.type].name, (unsigned long)h.length,
                       (unsigned long)sw__msg_info[h.type].max);
  if (h.length < sw__msg_info[h.type].min)
    return sw_diag_set(diag, SW_EPARSE, "proto: %s declares %lu payload bytes, at least %lu",
                       sw__msg_info[h.type].name, (unsigned long)h.length,
                       (unsigned long)sw__msg_info[h.type].min);
  *out = h;
  return 0;
}

/* ---- Writer ---------------------------------------------------------------- */

void
sw_msgbuf_init(sw_msgbuf *b)
{
  memset(b, 0, sizeof *b);
}

void
sw_msgbuf_free(sw_msgbuf *b)
{
  free(b->p);
  memset(b, 0, sizeof *b);
}

void
sw_msgbuf_clear(sw_msgbuf *b)
{
  b->n = 0;
  b->start = 0;
  b->open = 0;
  b->err = 0;
}

int
sw_msgbuf_reserve(sw_msgbuf *b, size_t extra)
{
  size_t need;
  if (sw_size_add(&need, b->n, extra))
    return SW_ETOOBIG;
  if (need <= b->cap)
    return 0;
  size_t cap = b->cap ? b->cap : 256;
  while (cap < need)
    cap = cap > SIZE_MAX / 2 ? need : cap * 2;
  uint8_t *p = realloc(b->p, cap);
  if (p == NULL)
    return SW_ENOMEM;
  b->p = p;
  b->cap = cap;
  return 0;
}

/* Room for n more bytes of the open message, or the sticky error. */
static uint8_t *
sw__put(sw_msgbuf *b, size_t n)
{
  if (b->err)
    return NULL;
  if (!b->open) {
    b->err = SW_EINVAL;
    return NULL;
  }
  int err = sw_msgbuf_reserve(b, n);
  if (err) {
    b->err = err;
    return NULL;
  }
  uint8_t *p = b->p + b->n;
  b->n += n;
  return p;
}

int
sw_msgbuf_begin(sw_msgbuf *b, int type, uint32_t id)
{
  if (b->open)
    sw_msgbuf_abort(b);
  if (!sw__type_ok(type))
    return SW_EINVAL;
  int err = sw_msgbuf_reserve(b, SW_PROTO_HEADER_SIZE);
  if (err)
    return err;
  b->start = b->n;
  b->open = 1;
  b->err = 0;
  uint8_t *p = b->p + b->n;
  sw__st32(p, SW_PROTO_MAGIC);
  sw__st16(p + 4, SW_PROTO_VERSION);
  sw__st16(p + 6, (uint16_t)type);
  sw__st32(p + 8, 0);
  sw__st32(p + 12, id);
  b->n += SW_PROTO_HEADER_SIZE;
  return 0;
}

int
sw_msgbuf_put_u8(sw_msgbuf *b, uint8_t v)
{
  uint8_t *p = sw__put(b, 1);
  if (p)
    p[0] = v;
  return b->err;
}

int
sw_msgbuf_put_u16(sw_msgbuf *b, uint16_t v)
{
  uint8_t *p = sw__put(b, 2);
  if (p)
    sw__st16(p, v);
  return b->err;
}

int
sw_msgbuf_put_u32(sw_msgbuf *b, uint32_t v)
{
  uint8_t *p = sw__put(b, 4);
  if (p)
    sw__st32(p, v);
  return b->err;
}

int
sw_msgbuf_put_u64(sw_msgbuf *b, uint64_t v)
{
  uint8_t *p = sw__put(b, 8);
  if (p)
    sw__st64(p, v);
  return b->err;
}

int
sw_msgbuf_put_i32(sw_msgbuf *b, int32_t v)
{
  return sw_msgbuf_put_u32(b, (uint32_t)v);
}

int
sw_msgbuf_put_f32(sw_msgbuf *b, float v)
{
  return sw_msgbuf_put_u32(b, sw__f32_bits(v));
}

int
sw_msgbuf_put_f64(sw_msgbuf *b, double v)
{
  uint64_t u;
  memcpy(&u, &v, sizeof u);
  return sw_msgbuf_put_u64(b, u);
}

int
sw_msgbuf_put_bytes(sw_msgbuf *b, const void *src, size_t n)
{
  uint8_t *p = sw__put(b, n);
  if (p && n)
    memcpy(p, src, n);
  return b->err;
}

void
sw_msgbuf_abort(sw_msgbuf *b)
{
  if (b->open)
    b->n = b->start;
  b->open = 0;
  b->err = 0;
}

int
sw_msgbuf_finish(sw_msgbuf *b, sw_diag *diag)
{
  if (!b->open)
    return sw_diag_set(diag, SW_EINVAL, "proto: finish without begin");
  int err = b->err;
  uint8_t *h = b->p + b->start;
  int type = sw__ld16(h + 6);
  size_t len = b->n - b->start - SW_PROTO_HEADER_SIZE;
  if (err) {
    sw_msgbuf_abort(b);
    return sw_diag_set(diag, err, "proto: building %s: %s", sw_wire_type_name(type),
                       sw_strerror(err));
  }
  if (len > sw__msg_info[type].max || len < sw__msg_info[type].min) {
    sw_msgbuf_abort(b);
    return sw_diag_set(diag, len > sw__msg_info[type].max ? SW_ETOOBIG : SW_EINVAL,
                       "proto: %s payload of %zu bytes is outside [%lu, %lu]",
                       sw_wire_type_name(type), len, (unsigned long)sw__msg_info[type].min,
                       (unsigned long)sw__msg_info[type].max);
  }
  sw__st32(h + 8, (uint32_t)len);
  b->open = 0;
  return 0;
}

/* ---- Reader ---------------------------------------------------------------- */

void
sw_rd_init(sw_rd *r, const void *p, size_t n)
{
  r->p = p;
  r->n = n;
  r->off = 0;
  r->err = 0;
}

size_t
sw_rd_left(const sw_rd *r)
{
  return r->err ? 0 : r->n - r->off;
}

const uint8_t *
sw_rd_get_ptr(sw_rd *r, size_t n)
{
  if (r->err)
    return NULL;
  if (n > r->n - r->off) {
    r->err = SW_ETRUNC;
    return NULL;
  }
  const uint8_t *p = r->p + r->off;
  r->off += n;
  return p;
}

int
sw_rd_get_u8(sw_rd *r, uint8_t *v)
{
  const uint8_t *p = sw_rd_get_ptr(r, 1);
  *v = p ? p[0] : 0;
  return r->err;
}

int
sw_rd_get_u16(sw_rd *r, uint16_t *v)
{
  const uint8_t *p = sw_rd_get_ptr(r, 2);
  *v = p ? sw__ld16(p) : 0;
  return r->err;
}

int
sw_rd_get_u32(sw_rd *r, uint32_t *v)
{
  const uint8_t *p = sw_rd_get_ptr(r, 4);
  *v = p ? sw__ld32(p) : 0;
  return r->err;
}

int
sw_rd_get_u64(sw_rd *r, uint64_t *v)
{
  const uint8_t *p = sw_rd_get_ptr(r, 8);
  *v = p ? sw__ld64(p) : 0;
  return r->err;
}

int
sw_rd_get_i32(sw_rd *r, int32_t *v)
{
  uint32_t u;
  sw_rd_get_u32(r, &u);
  /* Two's complement without implementation-defined conversion. */
  *v = u <= INT32_MAX ? (int32_t)u : (int32_t)(u - 2147483648u) - INT32_MAX - 1;
  return r->err;
}

int
sw_rd_get_f32(sw_rd *r, float *v)
{
  uint32_t u;
  sw_rd_get_u32(r, &u);
  *v = sw__bits_f32(u);
  return r->err;
}

int
sw_rd_get_f64(sw_rd *r, double *v)
{
  uint64_t u;
  sw_rd_get_u64(r, &u);
  memcpy(v, &u, sizeof *v);
  return r->err;
}

int
sw_rd_get_bytes(sw_rd *r, void *out, size_t n)
{
  const uint8_t *p = sw_rd_get_ptr(r, n);
  if (p && n)
    memcpy(out, p, n);
  else if (n)
    memset(out, 0, n);
  return r->err;
}

/* Decoders end here: a short payload is SW_ETRUNC, a long one SW_EPARSE. */
static int
sw_rd_end(const sw_rd *r, const char *what, sw_diag *diag)
{
  if (r->err)
    return sw_diag_set(diag, r->err, "proto: %s payload ends early (%zu bytes)", what, r->n);
  if (r->off != r->n)
    return sw_diag_set(diag, SW_EPARSE, "proto: %s has %zu trailing bytes", what,
                       r->n - r->off);
  return 0;
}

/* Printable ASCII only: names and error texts go to logs. */
static int
sw__text_ok(const uint8_t *p, size_t n)
{
  for (size_t i = 0; i < n; i++)
    if (p[i] < 0x20 || p[i] > 0x7e)
      return 0;
  return 1;
}

/* ---- zlib bodies ----------------------------------------------------------- */

/* Streams little-endian values through deflate into a message buffer. */
typedef struct sw__zw {
  z_stream z;
  sw_msgbuf *b;
  uint8_t tmp[16384];
  size_t tn;
  int err;
  int live;
} sw__zw;

static int
sw__zw_init(sw__zw *w, sw_msgbuf *b, int level)
{
  memset(&w->z, 0, sizeof w->z);
  w->b = b;
  w->tn = 0;
  w->err = 0;
  w->live = 0;
  if (level < -1 || level > 9)
    return w->err = SW_EINVAL;
  /* Z_RLE: the bodies are float scanlines and 16-bit codes, whose
   * redundancy is runs (empty margins, transparent space).  It is the
   * fastest strategy and, on rendered strips, compresses as well as the
   * default (a 1.4 MB CT strip: 275 KB in 4.3 ms against 285 KB in 9.1 ms). */
  if (deflateInit2(&w->z, level, Z_DEFLATED, 15, 8, Z_RLE) != Z_OK)
    return w->err = SW_ENOMEM;
  w->live = 1;
  return 0;
}

static void
sw__zw_end(sw__zw *w)
{
  if (w->live)
    deflateEnd(&w->z);
  w->live = 0;
}

/* Deflates the staged bytes (and finishes the stream when `final`). */
static int
sw__zw_flush(sw__zw *w, int final)
{
  if (w->err)
    return w->err;
  sw_msgbuf *b = w->b;
  w->z.next_in = w->tmp;
  w->z.avail_in = (uInt)w->tn;
  for (;;) {
    int err = sw_msgbuf_reserve(b, 65536);
    if (err)
      return w->err = b->err = err;
    size_t room = b->cap - b->n;
    if (room > UINT_MAX)
      room = UINT_MAX;
    w->z.next_out = b->p + b->n;
    w->z.avail_out = (uInt)room;
    int ret = deflate(&w->z, final ? Z_FINISH : Z_NO_FLUSH);
    b->n += room - w->z.avail_out;
    if (ret == Z_STREAM_END)
      break;
    if (ret != Z_OK && ret != Z_BUF_ERROR)
      return w->err = b->err = SW_EINVAL;
    if (!final && w->z.avail_in == 0)
      break;
  }
  w->tn = 0;
  return 0;
}

static uint8_t *
sw__zw_room(sw__zw *w, size_t n)
{
  if (w->tn + n > sizeof w->tmp && sw__zw_flush(w, 0))
    return NULL;
  if (w->err)
    return NULL;
  uint8_t *p = w->tmp + w->tn;
  w->tn += n;
  return p;
}

static void
sw__zw_u16(sw__zw *w, uint16_t v)
{
  uint8_t *p = sw__zw_room(w, 2);
  if (p)
    sw__st16(p, v);
}

static void
sw__zw_u32(sw__zw *w, uint32_t v)
{
  uint8_t *p = sw__zw_room(w, 4);
  if (p)
    sw__st32(p, v);
}

static void
sw__zw_f32(sw__zw *w, float v)
{
  sw__zw_u32(w, sw__f32_bits(v));
}

/* Inflates exactly `want` bytes from src into a fresh buffer.  The buffer
 * grows with the output actually produced (never beyond want + 1, the one
 * extra byte detecting a stream that inflates past what the fields imply),
 * so a small hostile stream cannot make us allocate its declared size. */
static int
sw__inflate(uint8_t **out, size_t want, const uint8_t *src, size_t n,
            const char *what, sw_diag *diag)
{
  *out = NULL;
  /* Deflate cannot expand more than about 1032:1; a body declaring more is
   * lying, and we refuse before allocating. */
  if (want / 1032 > n + 64)
    return sw_diag_set(diag, SW_EPARSE,
                       "proto: %s declares %zu inflated bytes from a %zu-byte body",
                       what, want, n);
  if (n > UINT_MAX || want >= SIZE_MAX)
    return sw_diag_set(diag, SW_ETOOBIG, "proto: %s body too large", what);
  z_stream z;
  memset(&z, 0, sizeof z);
  if (inflateInit(&z) != Z_OK)
    return sw_diag_set(diag, SW_ENOMEM, "proto: %s: inflateInit failed", what);
  size_t limit = want + 1;
  size_t cap = 4 * n + 65536;
  if (cap > limit)
    cap = limit;
  uint8_t *buf = malloc(cap);
  int err = 0;
  size_t got = 0;
  if (buf == NULL) {
    err = sw_diag_set(diag, SW_ENOMEM, "proto: %s: out of memory", what);
    goto done;
  }
  z.next_in = (Bytef *)(uintptr_t)src;   /* zlib does not write its input */
  z.avail_in = (uInt)n;
  for (;;) {
    if (got == cap) {
      if (cap == limit) {
        err = sw_diag_set(diag, SW_ETOOBIG, "proto: %s inflates past its %zu declared bytes",
                          what, want);
        goto done;
      }
      size_t ncap = cap > limit / 2 ? limit : 2 * cap;
      uint8_t *nb = realloc(buf, ncap);
      if (nb == NULL) {
        err = sw_diag_set(diag, SW_ENOMEM, "proto: %s: out of memory", what);
        goto done;
      }
      buf = nb;
      cap = ncap;
    }
    size_t room = cap - got;
    if (room > UINT_MAX)
      room = UINT_MAX;
    z.next_out = buf + got;
    z.avail_out = (uInt)room;
    int ret = inflate(&z, Z_NO_FLUSH);
    got += room - z.avail_out;
    if (ret == Z_STREAM_END)
      break;
    if (ret == Z_OK)
      continue;
    if (ret == Z_BUF_ERROR && z.avail_in == 0) {
      err = sw_diag_set(diag, SW_ETRUNC, "proto: %s compressed body ends early", what);
      goto done;
    }
    if (ret == Z_BUF_ERROR)
      continue;   /* output full: grow and retry */
    err = sw_diag_set(diag, ret == Z_MEM_ERROR ? SW_ENOMEM : SW_EPARSE,
                      "proto: %s compressed body is corrupt (%s)", what,
                      z.msg ? z.msg : "zlib error");
    goto done;
  }
  if (got > want) {
    err = sw_diag_set(diag, SW_ETOOBIG, "proto: %s inflates past its %zu declared bytes",
                      what, want);
  } else if (got < want) {
    err = sw_diag_set(diag, SW_EPARSE, "proto: %s inflates to %zu bytes, %zu declared",
                      what, got, want);
  } else if (z.avail_in != 0) {
    err = sw_diag_set(diag, SW_EPARSE, "proto: %s has %u bytes after its compressed body",
                      what, (unsigned)z.avail_in);
  }
done:
  inflateEnd(&z);
  if (err) {
    free(buf);
    return err;
  }
  *out = buf;
  return 0;
}

/* ---- HELLO, CHALLENGE, AUTH, empty ------------------------------------------ */

static int
sw__finish(sw_msgbuf *b, sw_diag *diag)
{
  return sw_msgbuf_finish(b, diag);
}

int
sw_proto_encode_hello(sw_msgbuf *b, uint32_t id, const sw_msg_hello *m, sw_diag *diag)
{
  size_t len = strnlen(m->name, sizeof m->name);
  if (len == 0 || len > SW_PROTO_NAME_MAX || !sw__text_ok((const uint8_t *)m->name, len))
    return sw_diag_set(diag, SW_EINVAL, "proto: HELLO name must be 1..%d printable bytes",
                       SW_PROTO_NAME_MAX);
  int err = sw_msgbuf_begin(b, SW_MSG_HELLO, id);
  if (err)
    return sw_diag_set(diag, err, "proto: HELLO: %s", sw_strerror(err));
  sw_msgbuf_put_u16(b, m->version);
  sw_msgbuf_put_u8(b, (uint8_t)len);
  sw_msgbuf_put_bytes(b, m->name, len);
  sw_msgbuf_put_u16(b, m->cores);
  sw_msgbuf_put_u16(b, m->threads);
  sw_msgbuf_put_f64(b, m->slow);
  sw_msgbuf_put_bytes(b, m->nonce, sizeof m->nonce);
  return sw__finish(b, diag);
}

int
sw_proto_decode_hello(sw_msg_hello *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint8_t len = 0;
  sw_rd_get_u16(&r, &out->version);
  sw_rd_get_u8(&r, &len);
  if (!r.err && (len == 0 || len > SW_PROTO_NAME_MAX))
    return sw_diag_set(diag, SW_EPARSE, "proto: HELLO name of %u bytes (1..%d)",
                       (unsigned)len, SW_PROTO_NAME_MAX);
  const uint8_t *name = sw_rd_get_ptr(&r, len);
  sw_rd_get_u16(&r, &out->cores);
  sw_rd_get_u16(&r, &out->threads);
  sw_rd_get_f64(&r, &out->slow);
  sw_rd_get_bytes(&r, out->nonce, sizeof out->nonce);
  int err = sw_rd_end(&r, "HELLO", diag);
  if (err)
    return err;
  if (!sw__text_ok(name, len))
    return sw_diag_set(diag, SW_EPARSE, "proto: HELLO name has non-printable bytes");
  memcpy(out->name, name, len);
  out->name[len] = '\0';
  if (out->version != SW_PROTO_VERSION)
    return sw_diag_set(diag, SW_EPROTO, "proto: HELLO from protocol version %u",
                       (unsigned)out->version);
  if (out->cores == 0 || out->threads == 0)
    return sw_diag_set(diag, SW_ERANGE, "proto: HELLO with %u cores, %u threads",
                       (unsigned)out->cores, (unsigned)out->threads);
  if (!(out->slow >= 1.0 && out->slow <= 1000.0))
    return sw_diag_set(diag, SW_ERANGE, "proto: HELLO slow factor %g outside [1, 1000]",
                       out->slow);
  return 0;
}

static int
sw__encode_fixed(sw_msgbuf *b, int type, uint32_t id, const void *p, size_t n,
                 sw_diag *diag)
{
  int err = sw_msgbuf_begin(b, type, id);
  if (err)
    return sw_diag_set(diag, err, "proto: %s: %s", sw_wire_type_name(type), sw_strerror(err));
  sw_msgbuf_put_bytes(b, p, n);
  return sw__finish(b, diag);
}

int
sw_proto_encode_challenge(sw_msgbuf *b, uint32_t id, const sw_msg_challenge *m, sw_diag *diag)
{
  return sw__encode_fixed(b, SW_MSG_CHALLENGE, id, m->nonce, sizeof m->nonce, diag);
}

int
sw_proto_encode_auth(sw_msgbuf *b, uint32_t id, const sw_msg_auth *m, sw_diag *diag)
{
  return sw__encode_fixed(b, SW_MSG_AUTH, id, m->mac, sizeof m->mac, diag);
}

int
sw_proto_encode_auth_ok(sw_msgbuf *b, uint32_t id, const sw_msg_auth *m, sw_diag *diag)
{
  return sw__encode_fixed(b, SW_MSG_AUTH_OK, id, m->mac, sizeof m->mac, diag);
}

int
sw_proto_encode_empty(sw_msgbuf *b, int type, uint32_t id, sw_diag *diag)
{
  if (type != SW_MSG_AUTH_FAIL && type != SW_MSG_BYE)
    return sw_diag_set(diag, SW_EINVAL, "proto: %s is not an empty message",
                       sw_wire_type_name(type));
  return sw__encode_fixed(b, type, id, NULL, 0, diag);
}

int
sw_proto_decode_challenge(sw_msg_challenge *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  sw_rd_get_bytes(&r, out->nonce, sizeof out->nonce);
  return sw_rd_end(&r, "CHALLENGE", diag);
}

int
sw_proto_decode_auth(sw_msg_auth *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  sw_rd_get_bytes(&r, out->mac, sizeof out->mac);
  return sw_rd_end(&r, "AUTH", diag);
}

/* ---- SCENE ----------------------------------------------------------------- */

void
sw_proto_scene_set_classifier(sw_msg_scene *m, const sw_classifier *c)
{
  m->channels = c->channels;
  m->bins = (uint32_t)c->bins;
  m->vmin = c->vmin;
  m->qscale = c->qscale;
  m->qmax = c->qmax;
  m->tscale = c->tscale;
  m->alpha = c->alpha;
  m->color = c->color;
}

/* The scene's scalar checks, shared by the encoder and the decoder. */
static int
sw__scene_check(const sw_msg_scene *m, sw_diag *diag)
{
  uint64_t voxels = 1;
  for (int a = 0; a < 3; a++) {
    if (m->dims[a] < 1 || m->dims[a] > SW_PROTO_MAX_DIM)
      return sw_diag_set(diag, SW_ERANGE, "proto: SCENE dimension %d is %lu (1..%d)", a,
                         (unsigned long)m->dims[a], SW_PROTO_MAX_DIM);
    voxels *= m->dims[a];
    if (!(isfinite(m->spacing[a]) && m->spacing[a] > 0))
      return sw_diag_set(diag, SW_ERANGE, "proto: SCENE spacing %d is %g", a, m->spacing[a]);
  }
  if (voxels > ((uint64_t)1 << 32))
    return sw_diag_set(diag, SW_ETOOBIG, "proto: SCENE of %llu voxels",
                       (unsigned long long)voxels);
  if (m->type <= SW_TYPE_UNKNOWN || m->type >= SW_TYPE_LAST)
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE scalar type %d", (int)m->type);
  if (m->channels != 1 && m->channels != 3)
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE with %d channels", m->channels);
  if (m->qmax > 65535)
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE qmax %lu", (unsigned long)m->qmax);
  if (m->bins < 1 || m->bins > SW_CLASSIFY_MAX_BINS || (m->qmax == 0) != (m->bins == 1))
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE with %lu bins for qmax %lu",
                       (unsigned long)m->bins, (unsigned long)m->qmax);
  float ts = m->qmax ? (float)((double)(m->bins - 1) / m->qmax) : 0.0f;
  if (sw__f32_bits(ts) != sw__f32_bits(m->tscale))
    return sw_diag_set(diag, SW_EPARSE, "proto: SCENE tscale %.9g, bins and qmax give %.9g",
                       (double)m->tscale, (double)ts);
  if (!isfinite(m->vmin) || !(isfinite(m->qscale) && m->qscale > 0))
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE vmin %g, qscale %g", m->vmin, m->qscale);
  if ((m->shade != 0 && m->shade != 1) || (m->depth != 1 && m->depth != 2))
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE shade %d, depth %d", m->shade, m->depth);
  if (m->substeps < 1 || m->substeps > 256)
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE substeps %d (1..256)", m->substeps);
  if (!(m->stop_alpha > 0 && m->stop_alpha <= 1))
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE stop_alpha %g outside (0, 1]",
                       m->stop_alpha);
  if (!(m->supersample >= 1 && m->supersample <= 64))
    return sw_diag_set(diag, SW_ERANGE, "proto: SCENE supersample %g outside [1, 64]",
                       m->supersample);
  return 0;
}

int
sw_proto_encode_scene(sw_msgbuf *b, uint32_t id, const sw_msg_scene *m, sw_diag *diag)
{
  int err = sw__scene_check(m, diag);
  if (err)
    return err;
  err = sw_msgbuf_begin(b, SW_MSG_SCENE, id);
  if (err)
    return sw_diag_set(diag, err, "proto: SCENE: %s", sw_strerror(err));
  for (int a = 0; a < 3; a++)
    sw_msgbuf_put_u32(b, m->dims[a]);
  for (int a = 0; a < 3; a++)
    sw_msgbuf_put_f64(b, m->spacing[a]);
  sw_msgbuf_put_u8(b, (uint8_t)m->type);
  sw_msgbuf_put_u8(b, (uint8_t)m->channels);
  sw_msgbuf_put_u8(b, (uint8_t)m->shade);
  sw_msgbuf_put_u8(b, (uint8_t)m->depth);
  sw_msgbuf_put_u16(b, (uint16_t)m->substeps);
  sw_msgbuf_put_u32(b, m->bins);
  sw_msgbuf_put_u32(b, m->qmax);
  sw_msgbuf_put_f32(b, m->tscale);
  sw_msgbuf_put_f64(b, m->vmin);
  sw_msgbuf_put_f64(b, m->qscale);
  sw_msgbuf_put_f64(b, m->stop_alpha);
  sw_msgbuf_put_f64(b, m->supersample);
  sw_msgbuf_reserve(b, (size_t)m->bins * (8 + 4 * (size_t)m->channels));
  for (uint32_t i = 0; i < m->bins; i++)
    sw_msgbuf_put_f64(b, m->alpha[i]);
  for (size_t i = 0; i < (size_t)m->bins * (size_t)m->channels; i++)
    sw_msgbuf_put_f32(b, m->color[i]);
  return sw__finish(b, diag);
}

void
sw_proto_scene_free(sw_msg_scene *m)
{
  free(m->alpha);
  free(m->color);
  m->alpha = NULL;
  m->color = NULL;
}

int
sw_proto_decode_scene(sw_msg_scene *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint8_t type, channels, shade, depth;
  uint16_t substeps;
  for (int a = 0; a < 3; a++)
    sw_rd_get_u32(&r, &out->dims[a]);
  for (int a = 0; a < 3; a++)
    sw_rd_get_f64(&r, &out->spacing[a]);
  sw_rd_get_u8(&r, &type);
  sw_rd_get_u8(&r, &channels);
  sw_rd_get_u8(&r, &shade);
  sw_rd_get_u8(&r, &depth);
  sw_rd_get_u16(&r, &substeps);
  sw_rd_get_u32(&r, &out->bins);
  sw_rd_get_u32(&r, &out->qmax);
  sw_rd_get_f32(&r, &out->tscale);
  sw_rd_get_f64(&r, &out->vmin);
  sw_rd_get_f64(&r, &out->qscale);
  sw_rd_get_f64(&r, &out->stop_alpha);
  sw_rd_get_f64(&r, &out->supersample);
  if (r.err)
    return sw_rd_end(&r, "SCENE", diag);
  out->type = (sw_scalar_type)type;
  out->channels = channels;
  out->shade = shade;
  out->depth = depth;
  out->substeps = substeps;
  int err = sw__scene_check(out, diag);
  if (err)
    return err;
  size_t tables = (size_t)out->bins * (8 + 4 * (size_t)out->channels);
  if (sw_rd_left(&r) != tables)
    return sw_diag_set(diag, sw_rd_left(&r) < tables ? SW_ETRUNC : SW_EPARSE,
                       "proto: SCENE has %zu table bytes, %lu bins need %zu", sw_rd_left(&r),
                       (unsigned long)out->bins, tables);
  out->alpha = malloc((size_t)out->bins * sizeof *out->alpha);
  out->color = malloc((size_t)out->bins * (size_t)out->channels * sizeof *out->color);
  if (out->alpha == NULL || out->color == NULL) {
    sw_proto_scene_free(out);
    return sw_diag_set(diag, SW_ENOMEM, "proto: SCENE: out of memory");
  }
  for (uint32_t i = 0; i < out->bins; i++) {
    sw_rd_get_f64(&r, &out->alpha[i]);
    if (!(out->alpha[i] >= 0 && out->alpha[i] <= 1)) {
      err = sw_diag_set(diag, SW_ERANGE, "proto: SCENE alpha[%lu] = %g", (unsigned long)i,
                        out->alpha[i]);
      goto fail;
    }
  }
  for (size_t i = 0; i < (size_t)out->bins * (size_t)out->channels; i++) {
    sw_rd_get_f32(&r, &out->color[i]);
    if (!(out->color[i] >= 0 && out->color[i] <= 1)) {
      err = sw_diag_set(diag, SW_ERANGE, "proto: SCENE color[%zu] = %g", i,
                        (double)out->color[i]);
      goto fail;
    }
  }
  err = sw_rd_end(&r, "SCENE", diag);
  if (err)
    goto fail;
  return 0;
fail:
  sw_proto_scene_free(out);
  return err;
}

int
sw_proto_scene_classifier(sw_classifier *c, const sw_msg_scene *m, sw_diag *diag)
{
  memset(c, 0, sizeof *c);
  int err = sw__scene_check(m, diag);
  if (err)
    return err;
  if (m->alpha == NULL || m->color == NULL)
    return sw_diag_set(diag, SW_EINVAL, "proto: scene without tables");
  size_t bins = m->bins;
  c->channels = m->channels;
  c->bins = bins;
  c->vmin = m->vmin;
  c->qscale = m->qscale;
  c->qmax = m->qmax;
  c->tscale = m->tscale;
  c->alpha = malloc(bins * sizeof *c->alpha);
  c->color = malloc(bins * (size_t)c->channels * sizeof *c->color);
  if (!c->alpha || !c->color) {
    sw_classifier_destroy(c);
    return sw_diag_set(diag, SW_ENOMEM, "proto: out of memory for %zu bins", bins);
  }
  memcpy(c->alpha, m->alpha, bins * sizeof *c->alpha);
  memcpy(c->color, m->color, bins * (size_t)c->channels * sizeof *c->color);
  return sw_classifier_finish(c, diag);
}

/* ---- ROWS ------------------------------------------------------------------ */

uint64_t
sw_proto_rows_nrows(const uint32_t n[3], int depth)
{
  if (n[2] < 2 || (depth != 1 && depth != 2))
    return 0;
  return (uint64_t)n[1] * (depth == 1 ? n[2] : n[2] - 1u);
}

/* Largest raw row for rows of n[0] cells: nruns <= n[0] runs of length >= 1
 * and ncols = sum(len + 1) <= 2 * n[0] columns. */
static uint64_t
sw__row_max(uint32_t ni, int depth, int grad)
{
  uint64_t col = 4u * (uint64_t)depth + (grad ? 24u * (uint64_t)depth : 0);
  return 12 + 8 * (uint64_t)ni + 2 * (uint64_t)ni * col;
}

static size_t
sw__row_raw(const sw_enc_row *row, int depth, int grad)
{
  size_t col = 4u * (size_t)depth + (grad ? 24u * (size_t)depth : 0);
  return 12 + 8 * (size_t)row->nruns + (size_t)row->ncols * col;
}

int
sw_proto_encode_rows(sw_msgbuf *b, uint32_t id, const sw_encoding *e, const uint32_t *index,
                     size_t count, int with_grad, int level, sw_diag *diag)
{
  if (e->axis < 0 || e->axis > 2 || (e->depth != 1 && e->depth != 2))
    return sw_diag_set(diag, SW_EINVAL, "proto: ROWS of an encoding with axis %d, depth %d",
                       e->axis, e->depth);
  uint32_t n[3];
  for (int a = 0; a < 3; a++) {
    if (e->n[a] < 2 || e->n[a] > SW_PROTO_MAX_DIM)
      return sw_diag_set(diag, SW_ERANGE, "proto: ROWS n[%d] = %zu", a, e->n[a]);
    n[a] = (uint32_t)e->n[a];
  }
  if (count > UINT32_MAX)
    return sw_diag_set(diag, SW_ETOOBIG, "proto: %zu ROWS", count);
  const int cw = 2 * e->depth;
  size_t raw = 0;
  for (size_t i = 0; i < count; i++) {
    if (index[i] >= e->nrows || (i > 0 && index[i] <= index[i - 1]))
      return sw_diag_set(diag, SW_EINVAL,
                         "proto: ROWS index %lu out of range or not increasing",
                         (unsigned long)index[i]);
    const sw_enc_row *row = &e->rows[index[i]];
    if (with_grad && row->ncols && row->grad == NULL)
      return sw_diag_set(diag, SW_EINVAL, "proto: ROWS row %lu has no gradients",
                         (unsigned long)index[i]);
    if (sw_size_add(&raw, raw, sw__row_raw(row, e->depth, with_grad)))
      return sw_diag_set(diag, SW_ETOOBIG, "proto: ROWS too large");
  }
  if (raw > SW_PROTO_MAX_RAW || raw > UINT32_MAX)
    return sw_diag_set(diag, SW_ETOOBIG, "proto: ROWS body of %zu bytes; send fewer rows", raw);

  int err = sw_msgbuf_begin(b, SW_MSG_ROWS, id);
  if (err)
    return sw_diag_set(diag, err, "proto: ROWS: %s", sw_strerror(err));
  sw_msgbuf_put_u8(b, (uint8_t)e->axis);
  sw_msgbuf_put_u8(b, (uint8_t)e->depth);
  sw_msgbuf_put_u8(b, (uint8_t)(with_grad != 0));
  sw_msgbuf_put_u8(b, 0);
  for (int a = 0; a < 3; a++)
    sw_msgbuf_put_u32(b, n[a]);
  sw_msgbuf_put_u32(b, (uint32_t)count);
  sw_msgbuf_put_u32(b, (uint32_t)raw);
  if (b->err)
    return sw__finish(b, diag);
  sw__zw w;
  if (sw__zw_init(&w, b, level)) {
    sw_msgbuf_abort(b);
    return sw_diag_set(diag, w.err, "proto: ROWS: zlib level %d", level);
  }
  for (size_t i = 0; i < count && !w.err; i++) {
    const sw_enc_row *row = &e->rows[index[i]];
    sw__zw_u32(&w, index[i]);
    sw__zw_u32(&w, row->nruns);
    sw__zw_u32(&w, row->ncols);
    for (uint32_t k = 0; k < row->nruns; k++) {
      sw__zw_u32(&w, row->runs[k].start);
      sw__zw_u32(&w, row->runs[k].len);
    }
    for (size_t k = 0; k < (size_t)row->ncols * (size_t)cw; k++)
      sw__zw_u16(&w, row->codes[k]);
    if (with_grad)
      for (size_t k = 0; k < (size_t)row->ncols * 3u * (size_t)cw; k++)
        sw__zw_f32(&w, row->grad[k]);
  }
  sw__zw_flush(&w, 1);
  sw__zw_end(&w);
  if (w.err)
    b->err = w.err;
  return sw__finish(b, diag);
}

void
sw_proto_rows_free(sw_msg_rows *m)
{
  free(m->index);
  free(m->rows);
  free(m->body);
  m->index = NULL;
  m->rows = NULL;
  m->body = NULL;
  m->count = 0;
}

int
sw_proto_decode_rows(sw_msg_rows *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint8_t axis, depth, grad, zero;
  uint32_t raw_len;
  sw_rd_get_u8(&r, &axis);
  sw_rd_get_u8(&r, &depth);
  sw_rd_get_u8(&r, &grad);
  sw_rd_get_u8(&r, &zero);
  for (int a = 0; a < 3; a++)
    sw_rd_get_u32(&r, &out->n[a]);
  sw_rd_get_u32(&r, &out->count);
  sw_rd_get_u32(&r, &raw_len);
  if (r.err)
    return sw_rd_end(&r, "ROWS", diag);
  if (axis > 2 || (depth != 1 && depth != 2) || grad > 1 || zero != 0)
    return sw_diag_set(diag, SW_EPARSE, "proto: ROWS axis %u, depth %u, grad %u, pad %u",
                       (unsigned)axis, (unsigned)depth, (unsigned)grad, (unsigned)zero);
  for (int a = 0; a < 3; a++)
    if (out->n[a] < 2 || out->n[a] > SW_PROTO_MAX_DIM)
      return sw_diag_set(diag, SW_ERANGE, "proto: ROWS n[%d] = %lu (2..%d)", a,
                         (unsigned long)out->n[a], SW_PROTO_MAX_DIM);
  out->axis = axis;
  out->depth = depth;
  out->grad = grad;
  uint64_t nrows = sw_proto_rows_nrows(out->n, depth);
  if (out->count > nrows)
    return sw_diag_set(diag, SW_EPARSE, "proto: ROWS sends %lu rows of %llu",
                       (unsigned long)out->count, (unsigned long long)nrows);
  /* What the fields imply bounds the inflated size before anything is
   * allocated for it. */
  uint64_t cap = (uint64_t)out->count * sw__row_max(out->n[0], depth, grad);
  if (cap > SW_PROTO_MAX_RAW)
    cap = SW_PROTO_MAX_RAW;
  if (raw_len > cap || raw_len < 12ull * out->count)
    return sw_diag_set(diag, raw_len > cap ? SW_ETOOBIG : SW_EPARSE,
                       "proto: ROWS body of %lu bytes for %lu rows of %lu cells",
                       (unsigned long)raw_len, (unsigned long)out->count,
                       (unsigned long)out->n[0]);
  size_t zn = sw_rd_left(&r);
  const uint8_t *z = sw_rd_get_ptr(&r, zn);
  uint8_t *body = NULL;
  int err = sw__inflate(&body, raw_len, z, zn, "ROWS", diag);
  if (err)
    return err;
  out->body = body;
  out->body_len = raw_len;
  out->index = malloc(((size_t)out->count + 1) * sizeof *out->index);
  out->rows = calloc((size_t)out->count + 1, sizeof *out->rows);
  if (out->index == NULL || out->rows == NULL) {
    sw_proto_rows_free(out);
    return sw_diag_set(diag, SW_ENOMEM, "proto: ROWS: out of memory");
  }

  /* Walk the body, checking every count against the bytes that remain and
   * the dims, and rewrite each value in host order in place (a no-op on
   * little-endian hosts), so that the rows can point into the body. */
  const size_t cw = 2 * (size_t)depth;
  size_t off = 0, left = raw_len;
  for (uint32_t i = 0; i < out->count; i++) {
    if (left < 12) {
      err = sw_diag_set(diag, SW_ETRUNC, "proto: ROWS body ends in row %lu", (unsigned long)i);
      goto fail;
    }
    uint8_t *h = body + off;
    uint32_t idx = sw__ld32(h), nruns = sw__ld32(h + 4), ncols = sw__ld32(h + 8);
    if (idx >= nrows || (i > 0 && idx <= out->index[i - 1])) {
      err = sw_diag_set(diag, SW_EPARSE,
                        "proto: ROWS row index %lu out of range (%llu) or not increasing",
                        (unsigned long)idx, (unsigned long long)nrows);
      goto fail;
    }
    if (nruns > out->n[0] || ncols > 2 * out->n[0] || (nruns == 0) != (ncols == 0)) {
      err = sw_diag_set(diag, SW_EPARSE, "proto: ROWS row %lu has %lu runs, %lu columns",
                        (unsigned long)idx, (unsigned long)nruns, (unsigned long)ncols);
      goto fail;
    }
    if (12 + 8 * (size_t)nruns > left) {
      err = sw_diag_set(diag, SW_ETRUNC, "proto: ROWS body ends in row %lu", (unsigned long)idx);
      goto fail;
    }
    uint32_t v[3] = { idx, nruns, ncols };
    memcpy(h, v, sizeof v);
    out->index[i] = idx;
    sw_enc_row *row = &out->rows[i];
    row->nruns = nruns;
    row->ncols = ncols;
    uint8_t *q = h + 12;
    uint64_t end = 0, cols = 0;
    for (uint32_t k = 0; k < nruns; k++, q += 8) {
      sw_run run = { sw__ld32(q), sw__ld32(q + 4) };
      if (run.len == 0 || run.start < end || (uint64_t)run.start + run.len > out->n[0]) {
        err = sw_diag_set(diag, SW_EPARSE,
                          "proto: ROWS row %lu run %lu [%lu, +%lu) is empty, overlapping "
                          "or past %lu cells",
                          (unsigned long)idx, (unsigned long)k, (unsigned long)run.start,
                          (unsigned long)run.len, (unsigned long)out->n[0]);
        goto fail;
      }
      end = (uint64_t)run.start + run.len;
      cols += (uint64_t)run.len + 1;
      memcpy(q, &run, sizeof run);
    }
    if (cols != ncols) {
      err = sw_diag_set(diag, SW_EPARSE, "proto: ROWS row %lu has %lu columns, its runs %llu",
                        (unsigned long)idx, (unsigned long)ncols, (unsigned long long)cols);
      goto fail;
    }
    size_t need = 12 + 8 * (size_t)nruns + (size_t)ncols * (2 * cw + (grad ? 12 * cw : 0));
    if (need > left) {
      err = sw_diag_set(diag, SW_ETRUNC, "proto: ROWS body ends in row %lu", (unsigned long)idx);
      goto fail;
    }
    row->runs = nruns ? (const sw_run *)(void *)(h + 12) : NULL;
    row->codes = ncols ? (const uint16_t *)(void *)q : NULL;
    for (size_t k = 0; k < (size_t)ncols * cw; k++, q += 2) {
      uint16_t c = sw__ld16(q);
      memcpy(q, &c, sizeof c);
    }
    if (grad) {
      row->grad = ncols ? (const float *)(void *)q : NULL;
      for (size_t k = 0; k < (size_t)ncols * 3 * cw; k++, q += 4) {
        float g = sw__bits_f32(sw__ld32(q));
        if (!isfinite(g)) {
          err = sw_diag_set(diag, SW_ERANGE, "proto: ROWS row %lu has a non-finite gradient",
                            (unsigned long)idx);
          goto fail;
        }
        memcpy(q, &g, sizeof g);
      }
    }
    off += need;
    left -= need;
  }
  if (left != 0) {
    err = sw_diag_set(diag, SW_EPARSE, "proto: ROWS body has %zu bytes after its rows", left);
    goto fail;
  }
  return 0;
fail:
  sw_proto_rows_free(out);
  return err;
}

int
sw_proto_rows_check(const sw_msg_rows *m, const sw_msg_scene *scene, sw_diag *diag)
{
  for (int a = 0; a < 3; a++) {
    uint32_t d = scene->dims[(m->axis + 1 + a) % 3];
    uint32_t want = d > 1 ? d : 2;
    if (m->n[a] != want)
      return sw_diag_set(diag, SW_EPARSE, "proto: ROWS n[%d] = %lu, the scene's axis %d gives %lu",
                         a, (unsigned long)m->n[a], m->axis, (unsigned long)want);
  }
  if (m->depth != scene->depth || m->grad != scene->shade)
    return sw_diag_set(diag, SW_EPARSE,
                       "proto: ROWS depth %d, gradients %d; scene depth %d, shade %d",
                       m->depth, m->grad, scene->depth, scene->shade);
  const size_t cw = 2 * (size_t)m->depth;
  for (uint32_t i = 0; i < m->count; i++) {
    const sw_enc_row *row = &m->rows[i];
    for (size_t k = 0; k < (size_t)row->ncols * cw; k++)
      if (row->codes[k] > scene->qmax)
        return sw_diag_set(diag, SW_ERANGE, "proto: ROWS row %lu has code %u > qmax %lu",
                           (unsigned long)m->index[i], (unsigned)row->codes[k],
                           (unsigned long)scene->qmax);
  }
  return 0;
}

/* ---- DROP_ROWS ------------------------------------------------------------- */

int
sw_proto_encode_drop_rows(sw_msgbuf *b, uint32_t id, const sw_msg_drop_rows *m, sw_diag *diag)
{
  if (m->axis < 0 || m->axis > 2)
    return sw_diag_set(diag, SW_EINVAL, "proto: DROP_ROWS axis %d", m->axis);
  for (uint32_t i = 1; i < m->count; i++)
    if (m->index[i] <= m->index[i - 1])
      return sw_diag_set(diag, SW_EINVAL, "proto: DROP_ROWS indices not increasing");
  int err = sw_msgbuf_begin(b, SW_MSG_DROP_ROWS, id);
  if (err)
    return sw_diag_set(diag, err, "proto: DROP_ROWS: %s", sw_strerror(err));
  sw_msgbuf_put_u8(b, (uint8_t)m->axis);
  sw_msgbuf_put_u8(b, 0);
  sw_msgbuf_put_u16(b, 0);
  sw_msgbuf_put_u32(b, m->count);
  sw_msgbuf_reserve(b, 4 * (size_t)m->count);
  for (uint32_t i = 0; i < m->count; i++)
    sw_msgbuf_put_u32(b, m->index[i]);
  return sw__finish(b, diag);
}

void
sw_proto_drop_rows_free(sw_msg_drop_rows *m)
{
  free(m->index);
  m->index = NULL;
  m->count = 0;
}

int
sw_proto_decode_drop_rows(sw_msg_drop_rows *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint8_t axis, z8;
  uint16_t z16;
  uint32_t count;
  sw_rd_get_u8(&r, &axis);
  sw_rd_get_u8(&r, &z8);
  sw_rd_get_u16(&r, &z16);
  sw_rd_get_u32(&r, &count);
  if (r.err)
    return sw_rd_end(&r, "DROP_ROWS", diag);
  if (axis > 2 || z8 || z16)
    return sw_diag_set(diag, SW_EPARSE, "proto: DROP_ROWS axis %u", (unsigned)axis);
  if (sw_rd_left(&r) / 4 != count || sw_rd_left(&r) % 4)
    return sw_diag_set(diag, sw_rd_left(&r) / 4 < count ? SW_ETRUNC : SW_EPARSE,
                       "proto: DROP_ROWS lists %lu rows in %zu bytes", (unsigned long)count,
                       sw_rd_left(&r));
  out->index = malloc(((size_t)count + 1) * sizeof *out->index);
  if (out->index == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "proto: DROP_ROWS: out of memory");
  out->axis = axis;
  out->count = count;
  for (uint32_t i = 0; i < count; i++) {
    sw_rd_get_u32(&r, &out->index[i]);
    if (i > 0 && out->index[i] <= out->index[i - 1]) {
      sw_proto_drop_rows_free(out);
      return sw_diag_set(diag, SW_EPARSE, "proto: DROP_ROWS indices not increasing");
    }
  }
  return sw_rd_end(&r, "DROP_ROWS", diag);
}

/* ---- FRAME ----------------------------------------------------------------- */

static int
sw__frame_check(const sw_msg_frame *m, sw_diag *diag)
{
  const sw_view *v = &m->view;
  if (!isfinite(v->azimuth) || !isfinite(v->elevation) || !(isfinite(v->zoom) && v->zoom > 0))
    return sw_diag_set(diag, SW_ERANGE, "proto: FRAME view azimuth %g, elevation %g, zoom %g",
                       v->azimuth, v->elevation, v->zoom);
  if (v->width < 1 || v->width > 65536 || v->height < 1 || v->height > 65536)
    return sw_diag_set(diag, SW_ERANGE, "proto: FRAME image %dx%d", v->width, v->height);
  if (m->axis < 0 || m->axis > 2)
    return sw_diag_set(diag, SW_ERANGE, "proto: FRAME axis %d", m->axis);
  if (m->mode < SW_FRAME_SHEARED || m->mode > SW_FRAME_SWAP)
    return sw_diag_set(diag, SW_ERANGE, "proto: FRAME mode %d", m->mode);
  /* A SWAP rank may have no layers (it still takes part in the rounds). */
  if (m->mode != SW_FRAME_SHEARED &&
      !((m->mode == SW_FRAME_SWAP ? m->lo <= m->hi : m->lo < m->hi) && m->hi <= SW_PROTO_MAX_DIM))
    return sw_diag_set(diag, SW_ERANGE, "proto: FRAME %s range [%lu, %lu)",
                       m->mode == SW_FRAME_ROWS ? "row" : "layer", (unsigned long)m->lo,
                       (unsigned long)m->hi);
  if (m->mode != SW_FRAME_SWAP) {
    if (m->nranks != 0 || m->ranks != NULL)
      return sw_diag_set(diag, SW_EINVAL, "proto: FRAME mode %d with ranks (SWAP only)",
                         m->mode);
  } else {
    if (m->nranks < 1 || m->nranks > SW_PROTO_MAX_PEERS || (m->nranks & (m->nranks - 1)))
      return sw_diag_set(diag, SW_ERANGE,
                         "proto: SWAP FRAME with %lu ranks (a power of two, 1..%d)",
                         (unsigned long)m->nranks, SW_PROTO_MAX_PEERS);
    if (m->ranks == NULL)
      return sw_diag_set(diag, SW_EINVAL, "proto: SWAP FRAME without its ranks");
    for (uint32_t i = 1; i < m->nranks; i++)
      for (uint32_t k = 0; k < i; k++)
        if (m->ranks[i] == m->ranks[k])
          return sw_diag_set(diag, SW_EPARSE, "proto: SWAP FRAME lists worker %lu twice",
                             (unsigned long)m->ranks[i]);
  }
  if (m->nstrips > SW_PROTO_MAX_STRIPS)
    return sw_diag_set(diag, SW_ETOOBIG, "proto: FRAME with %lu strips",
                       (unsigned long)m->nstrips);
  for (uint32_t i = 0; i < m->nstrips; i++) {
    const sw_strip_range *s = &m->strips[i];
    if (s->v0 >= s->v1 || s->v1 > SW_PROTO_MAX_SCANLINE || (i > 0 && s->v0 < m->strips[i - 1].v1))
      return sw_diag_set(diag, SW_EPARSE,
                         "proto: FRAME strip %lu [%lu, %lu) is empty, too far or overlaps",
                         (unsigned long)i, (unsigned long)s->v0, (unsigned long)s->v1);
  }
  return 0;
}

int
sw_proto_encode_frame(sw_msgbuf *b, uint32_t frame_id, const sw_msg_frame *m, sw_diag *diag)
{
  int err = sw__frame_check(m, diag);
  if (err)
    return err;
  err = sw_msgbuf_begin(b, SW_MSG_FRAME, frame_id);
  if (err)
    return sw_diag_set(diag, err, "proto: FRAME: %s", sw_strerror(err));
  sw_msgbuf_put_f64(b, m->view.azimuth);
  sw_msgbuf_put_f64(b, m->view.elevation);
  sw_msgbuf_put_u32(b, (uint32_t)m->view.width);
  sw_msgbuf_put_u32(b, (uint32_t)m->view.height);
  sw_msgbuf_put_f64(b, m->view.zoom);
  sw_msgbuf_put_u8(b, (uint8_t)m->axis);
  sw_msgbuf_put_u8(b, (uint8_t)m->mode);
  sw_msgbuf_put_u16(b, 0);
  sw_msgbuf_put_u32(b, m->lo);
  sw_msgbuf_put_u32(b, m->hi);
  sw_msgbuf_put_u32(b, m->nstrips);
  for (uint32_t i = 0; i < m->nstrips; i++) {
    sw_msgbuf_put_u32(b, m->strips[i].v0);
    sw_msgbuf_put_u32(b, m->strips[i].v1);
  }
  /* Only SWAP frames carry ranks: the other modes' bytes are as before. */
  if (m->mode == SW_FRAME_SWAP) {
    sw_msgbuf_put_u32(b, m->nranks);
    for (uint32_t i = 0; i < m->nranks; i++)
      sw_msgbuf_put_u32(b, m->ranks[i]);
  }
  return sw__finish(b, diag);
}

void
sw_proto_frame_free(sw_msg_frame *m)
{
  free(m->strips);
  free(m->ranks);
  m->strips = NULL;
  m->nstrips = 0;
  m->ranks = NULL;
  m->nranks = 0;
}

int
sw_proto_decode_frame(sw_msg_frame *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint32_t w, h, nstrips, lo, hi;
  uint8_t axis, mode;
  uint16_t z16;
  sw_rd_get_f64(&r, &out->view.azimuth);
  sw_rd_get_f64(&r, &out->view.elevation);
  sw_rd_get_u32(&r, &w);
  sw_rd_get_u32(&r, &h);
  sw_rd_get_f64(&r, &out->view.zoom);
  sw_rd_get_u8(&r, &axis);
  sw_rd_get_u8(&r, &mode);
  sw_rd_get_u16(&r, &z16);
  sw_rd_get_u32(&r, &lo);
  sw_rd_get_u32(&r, &hi);
  sw_rd_get_u32(&r, &nstrips);
  if (r.err)
    return sw_rd_end(&r, "FRAME", diag);
  if (z16)
    return sw_diag_set(diag, SW_EPARSE, "proto: FRAME padding is not zero");
  out->mode = mode;
  out->lo = lo;
  out->hi = hi;
  if (w > 65536 || h > 65536 || nstrips > SW_PROTO_MAX_STRIPS)
    return sw_diag_set(diag, SW_ERANGE, "proto: FRAME image %lux%lu, %lu strips",
                       (unsigned long)w, (unsigned long)h, (unsigned long)nstrips);
  /* A SWAP frame's rank list follows the strips (at least its count). */
  const int swap = mode == SW_FRAME_SWAP;
  size_t strip_bytes = 8 * (size_t)nstrips;
  size_t need = strip_bytes + (swap ? 4 : 0);
  if (sw_rd_left(&r) < need || (!swap && sw_rd_left(&r) != need))
    return sw_diag_set(diag, sw_rd_left(&r) < need ? SW_ETRUNC : SW_EPARSE,
                       "proto: FRAME lists %lu strips in %zu bytes", (unsigned long)nstrips,
                       sw_rd_left(&r));
  out->view.width = (int)w;
  out->view.height = (int)h;
  out->axis = axis;
  out->strips = malloc(((size_t)nstrips + 1) * sizeof *out->strips);
  if (out->strips == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "proto: FRAME: out of memory");
  out->nstrips = nstrips;
  for (uint32_t i = 0; i < nstrips; i++) {
    sw_rd_get_u32(&r, &out->strips[i].v0);
    sw_rd_get_u32(&r, &out->strips[i].v1);
  }
  int err = 0;
  if (swap) {
    uint32_t nranks;
    sw_rd_get_u32(&r, &nranks);
    if (nranks > SW_PROTO_MAX_PEERS) {
      err = sw_diag_set(diag, SW_ERANGE, "proto: SWAP FRAME with %lu ranks (at most %d)",
                        (unsigned long)nranks, SW_PROTO_MAX_PEERS);
    } else if (sw_rd_left(&r) != 4 * (size_t)nranks) {
      err = sw_diag_set(diag, sw_rd_left(&r) < 4 * (size_t)nranks ? SW_ETRUNC : SW_EPARSE,
                        "proto: SWAP FRAME lists %lu ranks in %zu bytes",
                        (unsigned long)nranks, sw_rd_left(&r));
    } else {
      out->ranks = malloc(((size_t)nranks + 1) * sizeof *out->ranks);
      if (out->ranks == NULL) {
        err = sw_diag_set(diag, SW_ENOMEM, "proto: FRAME: out of memory");
      } else {
        out->nranks = nranks;
        for (uint32_t i = 0; i < nranks; i++)
          sw_rd_get_u32(&r, &out->ranks[i]);
      }
    }
  }
  if (!err)
    err = sw_rd_end(&r, "FRAME", diag);
  if (!err)
    err = sw__frame_check(out, diag);
  if (err)
    sw_proto_frame_free(out);
  return err;
}

/* ---- STRIP ----------------------------------------------------------------- */

/* Floats in a strip, or 0 (with diag set) when its shape is invalid. */
static int
sw__strip_check(const sw_msg_strip *m, size_t *nfloats, sw_diag *diag)
{
  if (m->v0 >= m->v1 || m->v1 > SW_PROTO_MAX_SCANLINE || m->width < 1 ||
      m->width > SW_PROTO_MAX_SCANLINE || m->channels < 1 || m->channels > 4)
    return sw_diag_set(diag, SW_ERANGE, "proto: STRIP [%lu, %lu) of width %lu, %d channels",
                       (unsigned long)m->v0, (unsigned long)m->v1, (unsigned long)m->width,
                       m->channels);
  if (!(isfinite(m->render_ms) && m->render_ms >= 0))
    return sw_diag_set(diag, SW_ERANGE, "proto: STRIP render time %g", m->render_ms);
  uint64_t nf = (uint64_t)m->width * (uint64_t)m->channels * (m->v1 - m->v0);
  if (nf > SW_PROTO_MAX_RAW / 4)
    return sw_diag_set(diag, SW_ETOOBIG, "proto: STRIP of %llu floats",
                       (unsigned long long)nf);
  *nfloats = (size_t)nf;
  return 0;
}

int
sw_proto_encode_strip(sw_msgbuf *b, uint32_t frame_id, const sw_msg_strip *m, int level,
                      sw_diag *diag)
{
  size_t nf;
  int err = sw__strip_check(m, &nf, diag);
  if (err)
    return err;
  err = sw_msgbuf_begin(b, SW_MSG_STRIP, frame_id);
  if (err)
    return sw_diag_set(diag, err, "proto: STRIP: %s", sw_strerror(err));
  sw_msgbuf_put_u32(b, m->v0);
  sw_msgbuf_put_u32(b, m->v1);
  sw_msgbuf_put_u32(b, m->width);
  sw_msgbuf_put_u8(b, (uint8_t)m->channels);
  sw_msgbuf_put_u8(b, 0);
  sw_msgbuf_put_u16(b, 0);
  sw_msgbuf_put_f64(b, m->render_ms);
  sw_msgbuf_put_u64(b, m->samples);
  if (b->err)
    return sw__finish(b, diag);
  sw__zw w;
  if (sw__zw_init(&w, b, level)) {
    sw_msgbuf_abort(b);
    return sw_diag_set(diag, w.err, "proto: STRIP: zlib level %d", level);
  }
  for (size_t i = 0; i < nf && !w.err; i++)
    sw__zw_f32(&w, m->data[i]);
  sw__zw_flush(&w, 1);
  sw__zw_end(&w);
  if (w.err)
    b->err = w.err;
  return sw__finish(b, diag);
}

void
sw_proto_strip_free(sw_msg_strip *m)
{
  free(m->data);
  m->data = NULL;
}

int
sw_proto_decode_strip(sw_msg_strip *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint8_t channels, z8;
  uint16_t z16;
  sw_rd_get_u32(&r, &out->v0);
  sw_rd_get_u32(&r, &out->v1);
  sw_rd_get_u32(&r, &out->width);
  sw_rd_get_u8(&r, &channels);
  sw_rd_get_u8(&r, &z8);
  sw_rd_get_u16(&r, &z16);
  sw_rd_get_f64(&r, &out->render_ms);
  sw_rd_get_u64(&r, &out->samples);
  if (r.err)
    return sw_rd_end(&r, "STRIP", diag);
  if (z8 || z16)
    return sw_diag_set(diag, SW_EPARSE, "proto: STRIP padding is not zero");
  out->channels = channels;
  size_t nf;
  int err = sw__strip_check(out, &nf, diag);
  if (err)
    return err;
  size_t zn = sw_rd_left(&r);
  const uint8_t *z = sw_rd_get_ptr(&r, zn);
  uint8_t *raw = NULL;
  err = sw__inflate(&raw, 4 * nf, z, zn, "STRIP", diag);
  if (err)
    return err;
  /* In place: each float is read little-endian and stored in host order. */
  for (size_t i = 0; i < nf; i++) {
    float f = sw__bits_f32(sw__ld32(raw + 4 * i));
    if (!isfinite(f)) {
      free(raw);
      return sw_diag_set(diag, SW_ERANGE, "proto: STRIP has a non-finite value at %zu", i);
    }
    memcpy(raw + 4 * i, &f, sizeof f);
  }
  out->data = (float *)(void *)raw;
  return 0;
}

/* ---- HEARTBEAT, CALIBRATE, CALIBRATE_RESULT, ERROR -------------------------- */

int
sw_proto_encode_heartbeat(sw_msgbuf *b, uint32_t id, const sw_msg_heartbeat *m, sw_diag *diag)
{
  if (!isfinite(m->time_ms) || !isfinite(m->echo_ms))
    return sw_diag_set(diag, SW_EINVAL, "proto: HEARTBEAT times must be finite");
  int err = sw_msgbuf_begin(b, SW_MSG_HEARTBEAT, id);
  if (err)
    return sw_diag_set(diag, err, "proto: HEARTBEAT: %s", sw_strerror(err));
  sw_msgbuf_put_f64(b, m->time_ms);
  sw_msgbuf_put_f64(b, m->echo_ms);
  return sw__finish(b, diag);
}

int
sw_proto_decode_heartbeat(sw_msg_heartbeat *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  sw_rd_get_f64(&r, &out->time_ms);
  sw_rd_get_f64(&r, &out->echo_ms);
  int err = sw_rd_end(&r, "HEARTBEAT", diag);
  if (!err && (!isfinite(out->time_ms) || !isfinite(out->echo_ms)))
    err = sw_diag_set(diag, SW_ERANGE, "proto: HEARTBEAT times are not finite");
  return err;
}

static int
sw__calibrate_check(const sw_msg_calibrate *m, sw_diag *diag)
{
  if (m->phantom_n < 2 || m->phantom_n > 1024 || m->width < 1 || m->width > 4096 ||
      m->height < 1 || m->height > 4096 || m->repeats < 1 || m->repeats > 1000 ||
      !isfinite(m->azimuth) || !isfinite(m->elevation) || (m->shade != 0 && m->shade != 1))
    return sw_diag_set(diag, SW_ERANGE,
                       "proto: CALIBRATE phantom %lu, %lux%lu, %lu repeats, angles %g %g, "
                       "shade %d",
                       (unsigned long)m->phantom_n, (unsigned long)m->width,
                       (unsigned long)m->height, (unsigned long)m->repeats, m->azimuth,
                       m->elevation, m->shade);
  return 0;
}

int
sw_proto_encode_calibrate(sw_msgbuf *b, uint32_t id, const sw_msg_calibrate *m, sw_diag *diag)
{
  int err = sw__calibrate_check(m, diag);
  if (err)
    return err;
  err = sw_msgbuf_begin(b, SW_MSG_CALIBRATE, id);
  if (err)
    return sw_diag_set(diag, err, "proto: CALIBRATE: %s", sw_strerror(err));
  sw_msgbuf_put_u32(b, m->phantom_n);
  sw_msgbuf_put_u32(b, m->width);
  sw_msgbuf_put_u32(b, m->height);
  sw_msgbuf_put_u32(b, m->repeats);
  sw_msgbuf_put_f64(b, m->azimuth);
  sw_msgbuf_put_f64(b, m->elevation);
  sw_msgbuf_put_u8(b, (uint8_t)m->shade);
  sw_msgbuf_put_u8(b, 0);
  sw_msgbuf_put_u16(b, 0);
  return sw__finish(b, diag);
}

int
sw_proto_decode_calibrate(sw_msg_calibrate *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint8_t shade, z8;
  uint16_t z16;
  sw_rd_get_u32(&r, &out->phantom_n);
  sw_rd_get_u32(&r, &out->width);
  sw_rd_get_u32(&r, &out->height);
  sw_rd_get_u32(&r, &out->repeats);
  sw_rd_get_f64(&r, &out->azimuth);
  sw_rd_get_f64(&r, &out->elevation);
  sw_rd_get_u8(&r, &shade);
  sw_rd_get_u8(&r, &z8);
  sw_rd_get_u16(&r, &z16);
  int err = sw_rd_end(&r, "CALIBRATE", diag);
  if (err)
    return err;
  if (z8 || z16)
    return sw_diag_set(diag, SW_EPARSE, "proto: CALIBRATE padding is not zero");
  out->shade = shade;
  return sw__calibrate_check(out, diag);
}

int
sw_proto_encode_calibrate_result(sw_msgbuf *b, uint32_t id, const sw_msg_calibrate_result *m,
                                 sw_diag *diag)
{
  if (!(isfinite(m->ms) && m->ms >= 0))
    return sw_diag_set(diag, SW_EINVAL, "proto: CALIBRATE_RESULT time %g", m->ms);
  int err = sw_msgbuf_begin(b, SW_MSG_CALIBRATE_RESULT, id);
  if (err)
    return sw_diag_set(diag, err, "proto: CALIBRATE_RESULT: %s", sw_strerror(err));
  sw_msgbuf_put_f64(b, m->ms);
  sw_msgbuf_put_u64(b, m->samples);
  return sw__finish(b, diag);
}

int
sw_proto_decode_calibrate_result(sw_msg_calibrate_result *out, const uint8_t *p, size_t n,
                                 sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  sw_rd_get_f64(&r, &out->ms);
  sw_rd_get_u64(&r, &out->samples);
  int err = sw_rd_end(&r, "CALIBRATE_RESULT", diag);
  if (!err && !(isfinite(out->ms) && out->ms >= 0))
    err = sw_diag_set(diag, SW_ERANGE, "proto: CALIBRATE_RESULT time %g", out->ms);
  return err;
}

int
sw_proto_encode_error(sw_msgbuf *b, uint32_t id, const sw_msg_error *m, sw_diag *diag)
{
  size_t len = strnlen(m->text, sizeof m->text);
  if (len > SW_PROTO_TEXT_MAX || !sw__text_ok((const uint8_t *)m->text, len))
    return sw_diag_set(diag, SW_EINVAL, "proto: ERROR text must be 0..%d printable bytes",
                       SW_PROTO_TEXT_MAX);
  int err = sw_msgbuf_begin(b, SW_MSG_ERROR, id);
  if (err)
    return sw_diag_set(diag, err, "proto: ERROR: %s", sw_strerror(err));
  sw_msgbuf_put_i32(b, m->code);
  sw_msgbuf_put_u16(b, (uint16_t)len);
  sw_msgbuf_put_bytes(b, m->text, len);
  return sw__finish(b, diag);
}

int
sw_proto_decode_error(sw_msg_error *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint16_t len;
  sw_rd_get_i32(&r, &out->code);
  sw_rd_get_u16(&r, &len);
  if (!r.err && len > SW_PROTO_TEXT_MAX)
    return sw_diag_set(diag, SW_EPARSE, "proto: ERROR text of %u bytes (at most %d)",
                       (unsigned)len, SW_PROTO_TEXT_MAX);
  const uint8_t *text = sw_rd_get_ptr(&r, len);
  int err = sw_rd_end(&r, "ERROR", diag);
  if (err)
    return err;
  if (!sw__text_ok(text, len))
    return sw_diag_set(diag, SW_EPARSE, "proto: ERROR text has non-printable bytes");
  if (len)
    memcpy(out->text, text, len);
  out->text[len] = '\0';
  return 0;
}

/* ---- PEER_PORT, PEERS, PEER_HELLO, PEER_AUTH -------------------------------- */

int
sw_proto_encode_peer_port(sw_msgbuf *b, uint32_t id, const sw_msg_peer_port *m,
                          sw_diag *diag)
{
  if (m->port == 0)
    return sw_diag_set(diag, SW_ERANGE, "proto: PEER_PORT port 0");
  int err = sw_msgbuf_begin(b, SW_MSG_PEER_PORT, id);
  if (err)
    return sw_diag_set(diag, err, "proto: PEER_PORT: %s", sw_strerror(err));
  sw_msgbuf_put_u16(b, m->port);
  sw_msgbuf_put_u16(b, 0);
  return sw__finish(b, diag);
}

int
sw_proto_decode_peer_port(sw_msg_peer_port *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint16_t z16;
  sw_rd_get_u16(&r, &out->port);
  sw_rd_get_u16(&r, &z16);
  int err = sw_rd_end(&r, "PEER_PORT", diag);
  if (err)
    return err;
  if (z16)
    return sw_diag_set(diag, SW_EPARSE, "proto: PEER_PORT padding is not zero");
  if (out->port == 0)
    return sw_diag_set(diag, SW_ERANGE, "proto: PEER_PORT port 0");
  return 0;
}

/* Peer i of a PEERS list, with its host's len bytes h (not yet copied into
 * it): a numeric address (printable, no blank), a port, an id not among
 * peers[0..i).  Shared by the encoder and the decoder. */
static int
sw__peer_check(const sw_peer_addr *peers, uint32_t i, const uint8_t *h, size_t len,
               sw_diag *diag)
{
  if (len < 1 || len > SW_PROTO_HOST_MAX)
    return sw_diag_set(diag, SW_EPARSE, "proto: PEERS host %lu of %zu bytes (1..%d)",
                       (unsigned long)i, len, SW_PROTO_HOST_MAX);
  for (size_t k = 0; k < len; k++)
    if (h[k] < 0x21 || h[k] > 0x7e)
      return sw_diag_set(diag, SW_EPARSE, "proto: PEERS host %lu has a blank or non-printable "
                         "byte", (unsigned long)i);
  if (peers[i].port == 0)
    return sw_diag_set(diag, SW_ERANGE, "proto: PEERS peer %lu has port 0", (unsigned long)i);
  for (uint32_t k = 0; k < i; k++)
    if (peers[k].id == peers[i].id)
      return sw_diag_set(diag, SW_EPARSE, "proto: PEERS lists worker %lu twice",
                         (unsigned long)peers[i].id);
  return 0;
}

int
sw_proto_encode_peers(sw_msgbuf *b, uint32_t id, const sw_msg_peers *m, sw_diag *diag)
{
  if (m->n > SW_PROTO_MAX_PEERS)
    return sw_diag_set(diag, SW_ERANGE, "proto: PEERS with %lu peers (at most %d)",
                       (unsigned long)m->n, SW_PROTO_MAX_PEERS);
  if (m->n && m->peers == NULL)
    return sw_diag_set(diag, SW_EINVAL, "proto: PEERS without its list");
  for (uint32_t i = 0; i < m->n; i++) {
    const char *h = m->peers[i].host;
    int err = sw__peer_check(m->peers, i, (const uint8_t *)h,
                             strnlen(h, sizeof m->peers[i].host), diag);
    if (err)
      return err;
  }
  int err = sw_msgbuf_begin(b, SW_MSG_PEERS, id);
  if (err)
    return sw_diag_set(diag, err, "proto: PEERS: %s", sw_strerror(err));
  sw_msgbuf_put_u32(b, m->self);
  sw_msgbuf_put_u32(b, m->n);
  for (uint32_t i = 0; i < m->n; i++) {
    const sw_peer_addr *a = &m->peers[i];
    size_t len = strlen(a->host);   /* checked above: 1..SW_PROTO_HOST_MAX */
    sw_msgbuf_put_u32(b, a->id);
    sw_msgbuf_put_u16(b, a->port);
    sw_msgbuf_put_u8(b, (uint8_t)len);
    sw_msgbuf_put_u8(b, 0);
    sw_msgbuf_put_bytes(b, a->host, len);
  }
  return sw__finish(b, diag);
}

void
sw_proto_peers_free(sw_msg_peers *m)
{
  free(m->peers);
  m->peers = NULL;
  m->n = 0;
}

int
sw_proto_decode_peers(sw_msg_peers *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  uint32_t self, count;
  sw_rd_get_u32(&r, &self);
  sw_rd_get_u32(&r, &count);
  if (r.err)
    return sw_rd_end(&r, "PEERS", diag);
  if (count > SW_PROTO_MAX_PEERS)
    return sw_diag_set(diag, SW_ERANGE, "proto: PEERS with %lu peers (at most %d)",
                       (unsigned long)count, SW_PROTO_MAX_PEERS);
  /* Every entry takes at least its fixed part (and a host byte, which the
   * entry's own check asks for). */
  if (sw_rd_left(&r) / PEER_ENTRY < count)
    return sw_diag_set(diag, SW_ETRUNC, "proto: PEERS lists %lu peers in %zu bytes",
                       (unsigned long)count, sw_rd_left(&r));
  out->peers = calloc((size_t)count + 1, sizeof *out->peers);
  if (out->peers == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "proto: PEERS: out of memory");
  out->self = self;
  out->n = count;
  int err = 0;
  for (uint32_t i = 0; i < count; i++) {
    sw_peer_addr *a = &out->peers[i];
    uint8_t len, z8;
    sw_rd_get_u32(&r, &a->id);
    sw_rd_get_u16(&r, &a->port);
    sw_rd_get_u8(&r, &len);
    sw_rd_get_u8(&r, &z8);
    const uint8_t *h = sw_rd_get_ptr(&r, len);
    if (r.err) {
      err = sw_rd_end(&r, "PEERS", diag);
      goto fail;
    }
    if (z8) {
      err = sw_diag_set(diag, SW_EPARSE, "proto: PEERS padding is not zero");
      goto fail;
    }
    if ((err = sw__peer_check(out->peers, i, h, len, diag)) != 0)
      goto fail;
    memcpy(a->host, h, len);
    a->host[len] = '\0';
  }
  if ((err = sw_rd_end(&r, "PEERS", diag)) != 0)
    goto fail;
  return 0;
fail:
  sw_proto_peers_free(out);
  return err;
}

/* PEER_HELLO and PEER_CHALLENGE: an id and a nonce. */
static int
sw__encode_id_nonce(sw_msgbuf *b, int type, uint32_t id, const sw_msg_peer_hello *m,
                    sw_diag *diag)
{
  int err = sw_msgbuf_begin(b, type, id);
  if (err)
    return sw_diag_set(diag, err, "proto: %s: %s", sw_wire_type_name(type), sw_strerror(err));
  sw_msgbuf_put_u32(b, m->id);
  sw_msgbuf_put_bytes(b, m->nonce, sizeof m->nonce);
  return sw__finish(b, diag);
}

int
sw_proto_encode_peer_hello(sw_msgbuf *b, uint32_t id, const sw_msg_peer_hello *m,
                           sw_diag *diag)
{
  return sw__encode_id_nonce(b, SW_MSG_PEER_HELLO, id, m, diag);
}

int
sw_proto_encode_peer_challenge(sw_msgbuf *b, uint32_t id, const sw_msg_peer_hello *m,
                               sw_diag *diag)
{
  return sw__encode_id_nonce(b, SW_MSG_PEER_CHALLENGE, id, m, diag);
}

static int
sw__decode_id_nonce(sw_msg_peer_hello *out, const char *what, const uint8_t *p, size_t n,
                    sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  sw_rd_get_u32(&r, &out->id);
  sw_rd_get_bytes(&r, out->nonce, sizeof out->nonce);
  return sw_rd_end(&r, what, diag);
}

int
sw_proto_decode_peer_hello(sw_msg_peer_hello *out, const uint8_t *p, size_t n,
                           sw_diag *diag)
{
  return sw__decode_id_nonce(out, "PEER_HELLO", p, n, diag);
}

int
sw_proto_encode_peer_auth(sw_msgbuf *b, uint32_t id, const sw_msg_peer_auth *m,
                          sw_diag *diag)
{
  int err = sw_msgbuf_begin(b, SW_MSG_PEER_AUTH, id);
  if (err)
    return sw_diag_set(diag, err, "proto: PEER_AUTH: %s", sw_strerror(err));
  sw_msgbuf_put_u32(b, m->id);
  sw_msgbuf_put_bytes(b, m->mac, sizeof m->mac);
  return sw__finish(b, diag);
}

int
sw_proto_decode_peer_auth(sw_msg_peer_auth *out, const uint8_t *p, size_t n, sw_diag *diag)
{
  sw_rd r;
  sw_rd_init(&r, p, n);
  memset(out, 0, sizeof *out);
  sw_rd_get_u32(&r, &out->id);
  sw_rd_get_bytes(&r, out->mac, sizeof out->mac);
  return sw_rd_end(&r, "PEER_AUTH", diag);
}

/* ---- Any message ----------------------------------------------------------- */

static int
sw__decode_empty(const char *what, size_t n, sw_diag *diag)
{
  return n ? sw_diag_set(diag, SW_EPARSE, "proto: %s carries %zu bytes", what, n) : 0;
}

int
sw_proto_decode(sw_msg *out, const sw_msg_header *h, const uint8_t *p, sw_diag *diag)
{
  memset(out, 0, sizeof *out);
  if (!sw__type_ok(h->type))
    return sw_diag_set(diag, SW_EPARSE, "proto: unknown message type %u", (unsigned)h->type);
  out->h = *h;
  size_t n = h->length;
  int err;
  switch ((sw_msg_type)h->type) {
  case SW_MSG_HELLO: err = sw_proto_decode_hello(&out->u.hello, p, n, diag); break;
  case SW_MSG_CHALLENGE: err = sw_proto_decode_challenge(&out->u.challenge, p, n, diag); break;
  case SW_MSG_AUTH:
  case SW_MSG_AUTH_OK: err = sw_proto_decode_auth(&out->u.auth, p, n, diag); break;
  case SW_MSG_AUTH_FAIL:
  case SW_MSG_BYE: err = sw__decode_empty(sw_wire_type_name(h->type), n, diag); break;
  case SW_MSG_SCENE: err = sw_proto_decode_scene(&out->u.scene, p, n, diag); break;
  case SW_MSG_ROWS: err = sw_proto_decode_rows(&out->u.rows, p, n, diag); break;
  case SW_MSG_DROP_ROWS: err = sw_proto_decode_drop_rows(&out->u.drop_rows, p, n, diag); break;
  case SW_MSG_FRAME: err = sw_proto_decode_frame(&out->u.frame, p, n, diag); break;
  case SW_MSG_STRIP: err = sw_proto_decode_strip(&out->u.strip, p, n, diag); break;
  case SW_MSG_HEARTBEAT: err = sw_proto_decode_heartbeat(&out->u.heartbeat, p, n, diag); break;
  case SW_MSG_CALIBRATE: err = sw_proto_decode_calibrate(&out->u.calibrate, p, n, diag); break;
  case SW_MSG_CALIBRATE_RESULT:
    err = sw_proto_decode_calibrate_result(&out->u.calibrate_result, p, n, diag);
    break;
  case SW_MSG_ERROR: err = sw_proto_decode_error(&out->u.error, p, n, diag); break;
  case SW_MSG_PEER_PORT: err = sw_proto_decode_peer_port(&out->u.peer_port, p, n, diag); break;
  case SW_MSG_PEERS: err = sw_proto_decode_peers(&out->u.peers, p, n, diag); break;
  case SW_MSG_PEER_HELLO:
    err = sw_proto_decode_peer_hello(&out->u.peer_hello, p, n, diag);
    break;
  case SW_MSG_PEER_AUTH: err = sw_proto_decode_peer_auth(&out->u.peer_auth, p, n, diag); break;
  case SW_MSG_PEER_CHALLENGE:
    err = sw__decode_id_nonce(&out->u.peer_hello, "PEER_CHALLENGE", p, n, diag);
    break;
  default: err = sw_diag_set(diag, SW_EPARSE, "proto: unknown message type %u", (unsigned)h->type);
  }
  if (err)
    memset(out, 0, sizeof *out);
  return err;
}

void
sw_proto_msg_free(sw_msg *m)
{
  switch (m->h.type) {
  case SW_MSG_SCENE: sw_proto_scene_free(&m->u.scene); break;
  case SW_MSG_ROWS: sw_proto_rows_free(&m->u.rows); break;
  case SW_MSG_DROP_ROWS: sw_proto_drop_rows_free(&m->u.drop_rows); break;
  case SW_MSG_FRAME: sw_proto_frame_free(&m->u.frame); break;
  case SW_MSG_STRIP: sw_proto_strip_free(&m->u.strip); break;
  case SW_MSG_PEERS: sw_proto_peers_free(&m->u.peers); break;
  default: break;
  }
  memset(m, 0, sizeof *m);
}

/* ---- Connection state ------------------------------------------------------ */

void
sw_proto_conn_init(sw_proto_conn *c, sw_proto_role role)
{
  memset(c, 0, sizeof *c);
  c->role = role;
  c->state = SW_PS_HELLO;
}

int
sw_proto_conn_authenticated(const sw_proto_conn *c)
{
  return c->state == SW_PS_READY;
}

static const char *const sw__state_next[] = {
  [SW_PS_HELLO] = "HELLO", [SW_PS_CHALLENGE] = "CHALLENGE", [SW_PS_AUTH] = "AUTH",
  [SW_PS_VERDICT] = "AUTH_OK or AUTH_FAIL", [SW_PS_READY] = "an authenticated message",
  [SW_PS_CLOSED] = "nothing",
};

/* One step of a peer conversation (SW_ROLE_PEER_*); `from` is the sender's
 * SW__FROM_CONNECTOR or SW__FROM_ACCEPTOR bit.
 * The handshake reuses the first states: SW_PS_HELLO waits for PEER_HELLO
 * from the connector, SW_PS_CHALLENGE for PEER_CHALLENGE from the acceptor,
 * SW_PS_AUTH for PEER_AUTH from the connector, SW_PS_VERDICT for PEER_AUTH
 * from the acceptor (so the acceptor cannot send its proof before the
 * connector's); then SW_PS_READY (STRIP and HEARTBEAT both ways, a STRIP
 * needing no FRAME here) until BYE.  An ERROR before READY ends it. */
static int
sw__peer_step(sw_proto_conn *c, int type, int from, sw_diag *diag)
{
  const char *who = from == SW__FROM_CONNECTOR ? "connecting peer" : "accepting peer";
  if (!sw__type_ok(type))
    return sw_diag_set(diag, SW_EPROTO, "proto: message type %d from the %s", type, who);
  const char *name = sw__msg_info[type].name;
  int dir = sw__msg_info[type].dir & PEER_DIRS;
  if (dir == 0)
    return sw_diag_set(diag, SW_EPROTO, "proto: %s on a peer connection", name);
  if (!(dir & from))
    return sw_diag_set(diag, SW_EPROTO, "proto: %s from the %s (only the %s sends it)", name,
                       who, from == SW__FROM_CONNECTOR ? "accepting peer" : "connecting peer");
  if (c->state == SW_PS_CLOSED)
    return sw_diag_set(diag, SW_EPROTO, "proto: %s after the conversation ended", name);
  if (type == SW_MSG_BYE) {
    c->state = SW_PS_CLOSED;
    return 0;
  }
  if (type == SW_MSG_ERROR) {
    if (c->state != SW_PS_READY)
      c->state = SW_PS_CLOSED;
    return 0;
  }
  static const struct { int type, from; const char *what; } next_of[] = {
    [SW_PS_HELLO] = { SW_MSG_PEER_HELLO, SW__FROM_CONNECTOR,
                      "PEER_HELLO from the connecting peer" },
    [SW_PS_CHALLENGE] = { SW_MSG_PEER_CHALLENGE, SW__FROM_ACCEPTOR,
                          "PEER_CHALLENGE from the accepting peer" },
    [SW_PS_AUTH] = { SW_MSG_PEER_AUTH, SW__FROM_CONNECTOR, "PEER_AUTH from the connecting peer" },
    [SW_PS_VERDICT] = { SW_MSG_PEER_AUTH, SW__FROM_ACCEPTOR,
                        "PEER_AUTH from the accepting peer" },
  };
  switch (c->state) {
  case SW_PS_HELLO:
  case SW_PS_CHALLENGE:
  case SW_PS_AUTH:
  case SW_PS_VERDICT:
    if (type == next_of[c->state].type && from == next_of[c->state].from) {
      c->state = (sw_proto_state)(c->state + 1);
      return 0;
    }
    if (type == SW_MSG_STRIP || type == SW_MSG_HEARTBEAT)
      return sw_diag_set(diag, SW_EPROTO, "proto: %s from the %s before authentication",
                         name, who);
    return sw_diag_set(diag, SW_EPROTO, "proto: %s from the %s out of order (expected %s)",
                       name, who, next_of[c->state].what);
  case SW_PS_READY:
    if (type == SW_MSG_STRIP || type == SW_MSG_HEARTBEAT)
      return 0;
    return sw_diag_set(diag, SW_EPROTO, "proto: %s after the peer handshake", name);
  case SW_PS_CLOSED:
    break;
  }
  return sw_diag_set(diag, SW_EPROTO, "proto: %s in peer state %d", name, (int)c->state);
}

/* One step of the conversation; `from` is the sender's SW_PROTO_FROM_* bit. */
static int
sw__conn_step(sw_proto_conn *c, int type, int from, sw_diag *diag)
{
  if (from & PEER_DIRS)
    return sw__peer_step(c, type, from, diag);
  const char *who = from == SW_PROTO_FROM_WORKER ? "worker" : "coordinator";
  if (!sw__type_ok(type))
    return sw_diag_set(diag, SW_EPROTO, "proto: message type %d from the %s", type, who);
  const char *name = sw__msg_info[type].name;
  if (!(sw__msg_info[type].dir & CW_DIRS))
    return sw_diag_set(diag, SW_EPROTO, "proto: %s on a coordinator connection", name);
  if (!(sw__msg_info[type].dir & from))
    return sw_diag_set(diag, SW_EPROTO, "proto: %s from the %s (only the %s sends it)", name,
                       who, from == SW_PROTO_FROM_WORKER ? "coordinator" : "worker");
  if (c->state == SW_PS_CLOSED)
    return sw_diag_set(diag, SW_EPROTO, "proto: %s after the conversation ended", name);
  if (type == SW_MSG_BYE) {
    c->state = SW_PS_CLOSED;
    return 0;
  }
  if (type == SW_MSG_ERROR) {
    /* Before authentication an error ends the handshake; after it, it is
     * a report the transport logs. */
    if (c->state != SW_PS_READY)
      c->state = SW_PS_CLOSED;
    return 0;
  }
  static const int next_of[] = { [SW_PS_HELLO] = SW_MSG_HELLO,
                                 [SW_PS_CHALLENGE] = SW_MSG_CHALLENGE,
                                 [SW_PS_AUTH] = SW_MSG_AUTH };
  switch (c->state) {
  case SW_PS_HELLO:
  case SW_PS_CHALLENGE:
  case SW_PS_AUTH:
    if (type != next_of[c->state])
      break;
    c->state = (sw_proto_state)(c->state + 1);
    return 0;
  case SW_PS_VERDICT:
    if (type == SW_MSG_AUTH_OK) {
      c->state = SW_PS_READY;
      return 0;
    }
    if (type == SW_MSG_AUTH_FAIL) {
      c->state = SW_PS_CLOSED;
      return 0;
    }
    break;
  case SW_PS_READY:
    switch ((sw_msg_type)type) {
    case SW_MSG_SCENE: c->have_scene = 1; return 0;
    case SW_MSG_ROWS:
    case SW_MSG_DROP_ROWS:
    case SW_MSG_FRAME:
      if (!c->have_scene)
        return sw_diag_set(diag, SW_EPROTO, "proto: %s before SCENE", name);
      if (type == SW_MSG_FRAME && c->frames < UINT32_MAX)
        c->frames++;
      return 0;
    case SW_MSG_STRIP:
      if (c->frames == 0)
        return sw_diag_set(diag, SW_EPROTO, "proto: STRIP before any FRAME");
      return 0;
    case SW_MSG_HEARTBEAT: return 0;
    case SW_MSG_CALIBRATE:
      if (c->calibrations == UINT32_MAX)
        return sw_diag_set(diag, SW_EPROTO, "proto: too many CALIBRATE outstanding");
      c->calibrations++;
      return 0;
    case SW_MSG_CALIBRATE_RESULT:
      if (c->calibrations == 0)
        return sw_diag_set(diag, SW_EPROTO, "proto: CALIBRATE_RESULT without a CALIBRATE");
      c->calibrations--;
      return 0;
    case SW_MSG_PEER_PORT:
    case SW_MSG_PEERS: return 0;
    default:
      return sw_diag_set(diag, SW_EPROTO, "proto: %s after authentication", name);
    }
  case SW_PS_CLOSED:
    break;
  }
  if (c->state != SW_PS_READY && type > SW_MSG_AUTH_FAIL)
    return sw_diag_set(diag, SW_EPROTO, "proto: %s from the %s before authentication", name,
                       who);
  return sw_diag_set(diag, SW_EPROTO, "proto: %s out of order (expected %s)", name,
                     sw__state_next[c->state]);
}

/* The sender's bit for a message from this end (remote 0) or the other. */
static int
sw__sender(const sw_proto_conn *c, int remote)
{
  switch (c->role) {
  case SW_ROLE_COORDINATOR: return remote ? SW_PROTO_FROM_WORKER : SW_PROTO_FROM_COORDINATOR;
  case SW_ROLE_PEER_CONNECT: return remote ? SW__FROM_ACCEPTOR : SW__FROM_CONNECTOR;
  case SW_ROLE_PEER_ACCEPT: return remote ? SW__FROM_CONNECTOR : SW__FROM_ACCEPTOR;
  default: return remote ? SW_PROTO_FROM_COORDINATOR : SW_PROTO_FROM_WORKER;
  }
}

int
sw_proto_conn_expect(sw_proto_conn *c, int type, sw_diag *diag)
{
  return sw__conn_step(c, type, sw__sender(c, 1), diag);
}

int
sw_proto_conn_sending(sw_proto_conn *c, int type, sw_diag *diag)
{
  return sw__conn_step(c, type, sw__sender(c, 0), diag);
}

int
sw_proto_conn_sending_all(sw_proto_conn *c, const sw_msgbuf *b, sw_diag *diag)
{
  size_t off = 0;
  while (off + SW_PROTO_HEADER_SIZE <= b->n) {
    sw_msg_header h;
    int err = sw_wire_parse_header(b->p + off, &h, diag);
    if (!err)
      err = sw_proto_conn_sending(c, h.type, diag);
    if (err)
      return err;
    off += SW_PROTO_HEADER_SIZE + (size_t)h.length;
  }
  return 0;
}

/* ---- Stream decoding ------------------------------------------------------- */

void
sw_proto_stream_init(sw_proto_stream *s, size_t cap, sw_proto_conn *conn)
{
  memset(s, 0, sizeof *s);
  s->cap = cap;
  s->conn = conn;
}

void
sw_proto_stream_destroy(sw_proto_stream *s)
{
  free(s->buf);
  s->buf = NULL;
  s->bcap = 0;
  s->bn = 0;
}

uint8_t *
sw_proto_stream_take(sw_proto_stream *s)
{
  if (!s->ready || s->hdr.length == 0)
    return NULL;
  uint8_t *p = s->buf;
  s->buf = NULL;
  s->bcap = 0;
  return p;
}

int
sw_proto_stream_decode(sw_proto_stream *s, sw_msg *out, sw_diag *diag)
{
  sw_msg_header h = s->hdr;
  uint8_t *payload = sw_proto_stream_take(s);   /* NULL when empty */
  static const uint8_t none[1] = { 0 };
  memset(out, 0, sizeof *out);
  int err = sw_proto_decode(out, &h, payload != NULL ? payload : none, diag);
  free(payload);
  if (err)
    sw_proto_msg_free(out);
  return err;
}

int
sw_proto_stream_feed(sw_proto_stream *s, const void *data, size_t n, size_t *used,
                     sw_diag *diag)
{
  const uint8_t *p = data;
  size_t off = 0;
  *used = 0;
  if (s->err)
    return sw_diag_set(diag, s->err, "proto: stream already failed: %s", sw_strerror(s->err));
  if (s->ready) {
    s->ready = 0;
    s->have_header = 0;
    s->hn = 0;
    s->bn = 0;
  }
  if (!s->have_header) {
    size_t k = SW_PROTO_HEADER_SIZE - s->hn;
    if (k > n)
      k = n;
    memcpy(s->hbuf + s->hn, p, k);
    s->hn += k;
    off += k;
    *used = off;
    if (s->hn < SW_PROTO_HEADER_SIZE)
      return 0;
    int err = sw_wire_parse_header(s->hbuf, &s->hdr, diag);
    if (!err && s->cap != 0 && s->hdr.length > s->cap)
      err = sw_diag_set(diag, SW_ETOOBIG,
                        "proto: %s declares %lu payload bytes, this connection takes %zu",
                        sw_wire_type_name(s->hdr.type), (unsigned long)s->hdr.length, s->cap);
    if (!err && s->conn != NULL)
      err = sw_proto_conn_expect(s->conn, s->hdr.type, diag);
    if (err)
      return s->err = err;
    s->have_header = 1;
    s->bn = 0;
  }
  size_t want = s->hdr.length - s->bn;
  size_t k = n - off < want ? n - off : want;
  if (k > 0) {
    if (s->bn + k > s->bcap) {
      /* Grow with what arrived (doubling), never past the declared length. */
      size_t ncap = s->bcap ? s->bcap : 4096;
      while (ncap < s->bn + k)
        ncap *= 2;
      if (ncap > s->hdr.length)
        ncap = s->hdr.length;
      uint8_t *nb = realloc(s->buf, ncap);
      if (nb == NULL)
        return s->err = sw_diag_set(diag, SW_ENOMEM, "proto: out of memory for a %s",
                                    sw_wire_type_name(s->hdr.type));
      s->buf = nb;
      s->bcap = ncap;
    }
    memcpy(s->buf + s->bn, p + off, k);
    s->bn += k;
    off += k;
  }
  *used = off;
  if (s->bn < s->hdr.length)
    return 0;
  s->ready = 1;
  return 1;
}
