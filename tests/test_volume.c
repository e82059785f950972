/* test_volume.c: the volume object, the NRRD, MetaImage and raw readers, the
 * phantom, and the real datasets of the shared data folder.
 *
 * Fixtures are written at run time into temporary files; every error path
 * checks the code and that the message names what the user must fix.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "sw_test.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include "sw_volume.h"

/* ---- Helpers ------------------------------------------------------------- */

typedef struct {
  char path[4096];
} tpath;

static tpath
tmp(const char *suffix)
{
  tpath t;
  snprintf(t.path, sizeof t.path, "%s", sw_test_tmp_path(suffix));
  return t;
}

static const char *
base_name(const char *path)
{
  const char *s = strrchr(path, '/');
  return s != NULL ? s + 1 : path;
}

/* Deflates src: wbits 31 makes a gzip member, 15 a zlib stream. */
static unsigned char *
deflate_buf(const void *src, size_t len, int wbits, size_t *outlen)
{
  z_stream zs;
  memset(&zs, 0, sizeof zs);
  assert_int_equal(deflateInit2(&zs, 6, Z_DEFLATED, wbits, 8,
                                Z_DEFAULT_STRATEGY), Z_OK);
  size_t cap = deflateBound(&zs, (uLong)len) + 64;
  unsigned char *out = malloc(cap);
  assert_non_null(out);
  zs.next_in = (Bytef *)(uintptr_t)src;
  zs.avail_in = (uInt)len;
  zs.next_out = out;
  zs.avail_out = (uInt)cap;
  assert_int_equal(deflate(&zs, Z_FINISH), Z_STREAM_END);
  *outlen = zs.total_out;
  deflateEnd(&zs);
  return out;
}

/* Writes hdr followed by len bytes of data. */
static void
write_attached(const char *path, const char *hdr, const void *data,
               size_t len)
{
  size_t hl = strlen(hdr);
  unsigned char *buf = malloc(hl + len + 1);
  assert_non_null(buf);
  memcpy(buf, hdr, hl);
  if (len > 0)
    memcpy(buf + hl, data, len);
  sw_test_write_file(path, buf, hl + len);
  free(buf);
}

static int
host_little(void)
{
  const uint16_t one = 1;
  unsigned char b;
  memcpy(&b, &one, 1);
  return b == 1;
}

/* Reverses each of n 4-byte groups. */
static void
swap4(unsigned char *p, size_t n)
{
  for (size_t i = 0; i < n; i++, p += 4) {
    unsigned char t = p[0];
    p[0] = p[3];
    p[3] = t;
    t = p[1];
    p[1] = p[2];
    p[2] = t;
  }
}

static void
write_text(const char *path, const char *text)
{
  sw_test_write_file(path, text, strlen(text));
}

static void
expect_fail(int rc, const sw_volume *v, int code, const sw_diag *d,
            const char *needle)
{
  if (rc != code)
    fail_msg("expected %s, got %s: %s", sw_err_name(code), sw_err_name(rc),
             d->msg);
  assert_null(v);
  if (needle != NULL && strstr(d->msg, needle) == NULL)
    fail_msg("message '%s' lacks '%s'", d->msg, needle);
}

/* The call runs before its output volume is inspected. */
#define EXPECT_FAIL(call, vol, code, d, needle)                              \
  do {                                                                        \
    int rc_ = (call);                                                         \
    expect_fail(rc_, vol, code, d, needle);                                   \
  } while (0)

static sw_volume *
load_ok(const char *spec, const sw_volume_opts *o)
{
  sw_volume *v = NULL;
  sw_diag d;
  d.msg[0] = '\0';
  int rc = sw_volume_load(&v, spec, o, &d);
  if (rc != 0)
    fail_msg("loading %s failed: %s: %s", spec, sw_err_name(rc), d.msg);
  assert_non_null(v);
  return v;
}

static void
load_fail(const char *spec, const sw_volume_opts *o, int code,
          const char *needle)
{
  sw_volume *v = (sw_volume *)(uintptr_t)1;
  sw_diag d;
  d.msg[0] = '\0';
  int rc = sw_volume_load(&v, spec, o, &d);
  expect_fail(rc, v, code, &d, needle);
}

/* 2x3x4 uint8 samples 0..23, the common small fixture. */
static unsigned char ramp24[24];

static void
init_ramp(void)
{
  for (int i = 0; i < 24; i++)
    ramp24[i] = (unsigned char)(i * 10);
}

static void
check_ramp(const sw_volume *v)
{
  assert_int_equal(v->dims[0], 2);
  assert_int_equal(v->dims[1], 3);
  assert_int_equal(v->dims[2], 4);
  assert_int_equal(v->nvoxels, 24);
  assert_int_equal(v->type, SW_TYPE_UINT8);
  assert_memory_equal(v->data, ramp24, 24);
  assert_true(v->vmin == 0.0);
  assert_true(v->vmax == 230.0);
  assert_true(sw_volume_get(v, sw_volume_index(v, 1, 2, 3)) == 230.0);
  assert_true(sw_volume_get(v, sw_volume_index(v, 1, 0, 1)) == 70.0);
}

#define NRRD_HDR3(type, extra)                                                \
  "NRRD0004\n"                                                                \
  "type: " type "\n"                                                          \
  "dimension: 3\n"                                                            \
  "sizes: 2 3 4\n" extra

/* ---- The volume object ----------------------------------------------------- */

static void
test_scalar_types(void **state)
{
  (void)state;
  assert_int_equal(sw_scalar_size(SW_TYPE_UINT8), 1);
  assert_int_equal(sw_scalar_size(SW_TYPE_INT16), 2);
  assert_int_equal(sw_scalar_size(SW_TYPE_UINT16), 2);
  assert_int_equal(sw_scalar_size(SW_TYPE_FLOAT32), 4);
  assert_int_equal(sw_scalar_size(SW_TYPE_UNKNOWN), 0);
  assert_int_equal(sw_scalar_size(SW_TYPE_LAST), 0);
  for (int t = SW_TYPE_UINT8; t < SW_TYPE_LAST; t++)
    assert_int_equal(sw_scalar_from_name(sw_scalar_name((sw_scalar_type)t)),
                     t);
  assert_string_equal(sw_scalar_name(SW_TYPE_LAST), "unknown");
  assert_int_equal(sw_scalar_from_name("FLOAT32"), SW_TYPE_FLOAT32);
  assert_int_equal(sw_scalar_from_name("double"), SW_TYPE_UNKNOWN);
  assert_int_equal(sw_scalar_from_name(""), SW_TYPE_UNKNOWN);
  assert_int_equal(sw_scalar_from_name(NULL), SW_TYPE_UNKNOWN);
}

static void
test_create_free(void **state)
{
  (void)state;
  sw_volume *v = NULL;
  sw_diag d;
  assert_int_equal(sw_volume_create(&v, 3, 4, 5, SW_TYPE_INT16, &d), 0);
  assert_int_equal(v->nvoxels, 60);
  assert_true(v->spacing[0] == 1.0 && v->spacing[1] == 1.0 &&
              v->spacing[2] == 1.0);
  int16_t *p = v->data;
  for (size_t i = 0; i < v->nvoxels; i++)
    assert_int_equal(p[i], 0);
  p[sw_volume_index(v, 2, 3, 4)] = -7;
  p[0] = 9;
  assert_int_equal(sw_volume_update_range(v, &d), 0);
  assert_true(v->vmin == -7.0 && v->vmax == 9.0);
  assert_true(sw_volume_get(v, 59) == -7.0);
  sw_volume_free(v);
  sw_volume_free(NULL);

  v = (sw_volume *)(uintptr_t)1;
  EXPECT_FAIL(sw_volume_create(&v, 0, 4, 5, SW_TYPE_UINT8, &d), v,
              SW_EINVAL, &d, ">= 1");
  v = (sw_volume *)(uintptr_t)1;
  EXPECT_FAIL(sw_volume_create(&v, 1, 1, 1, SW_TYPE_UNKNOWN, &d), v,
              SW_EINVAL, &d, "type");
  v = (sw_volume *)(uintptr_t)1;
  EXPECT_FAIL(sw_volume_create(&v, SIZE_MAX / 2, 3, 1, SW_TYPE_UINT8, &d), v,
              SW_ETOOBIG, &d, "overflow");
  v = (sw_volume *)(uintptr_t)1;
  EXPECT_FAIL(sw_volume_create(&v, SIZE_MAX / 2, 1, 1, SW_TYPE_FLOAT32, &d),
              v, SW_ETOOBIG, &d, "overflow");
  /* NULL diag is allowed. */
  v = (sw_volume *)(uintptr_t)1;
  assert_int_equal(sw_volume_create(&v, 0, 1, 1, SW_TYPE_UINT8, NULL),
                   SW_EINVAL);
  assert_null(v);
}

static void
test_update_range_float(void **state)
{
  (void)state;
  sw_volume *v;
  sw_diag d;
  assert_int_equal(sw_volume_create(&v, 2, 2, 2, SW_TYPE_FLOAT32, &d), 0);
  float *p = v->data;
  p[3] = -1.5f;
  p[5] = 2.25f;
  assert_int_equal(sw_volume_update_range(v, &d), 0);
  assert_true(v->vmin == -1.5 && v->vmax == 2.25);
  p[sw_volume_index(v, 1, 0, 1)] = NAN;
  assert_int_equal(sw_volume_update_range(v, &d), SW_ERANGE);
  assert_non_null(strstr(d.msg, "(1, 0, 1)"));
  assert_non_null(strstr(d.msg, "NaN"));
  p[sw_volume_index(v, 1, 0, 1)] = 0.0f;
  p[sw_volume_index(v, 0, 1, 1)] = -INFINITY;
  assert_int_equal(sw_volume_update_range(v, &d), SW_ERANGE);
  assert_non_null(strstr(d.msg, "(0, 1, 1)"));
  assert_non_null(strstr(d.msg, "infinite"));
  sw_volume_free(v);

  assert_int_equal(sw_volume_create(&v, 3, 1, 1, SW_TYPE_UINT16, &d), 0);
  uint16_t *q = v->data;
  q[0] = 65535;
  q[1] = 3;
  q[2] = 40000;
  assert_int_equal(sw_volume_update_range(v, &d), 0);
  assert_true(v->vmin == 3.0 && v->vmax == 65535.0);
  sw_volume_free(v);
}

/* ---- Dispatch ------------------------------------------------------------ */

static void
test_load_dispatch(void **state)
{
  (void)state;
  load_fail("volume.xyz", NULL, SW_EUNSUPPORTED, "--dims");
  load_fail("volume", NULL, SW_EUNSUPPORTED, "--type");
  load_fail("", NULL, SW_EINVAL, NULL);
  load_fail("/nonexistent/dir/a.nrrd", NULL, SW_ENOTFOUND,
            "/nonexistent/dir/a.nrrd");
  load_fail("/nonexistent/dir/a.mha", NULL, SW_ENOTFOUND, "a.mha");
  sw_volume_opts o;
  memset(&o, 0, sizeof o);
  o.raw_dims[0] = o.raw_dims[1] = o.raw_dims[2] = 2;
  o.raw_type = SW_TYPE_UINT8;
  load_fail("/nonexistent/dir/a.raw", &o, SW_ENOTFOUND, "a.raw");
  /* An upper-case extension picks the reader too. */
  init_ramp();
  tpath t = tmp(".NRRD");
  write_attached(t.path, NRRD_HDR3("uint8", "encoding: raw\n\n"), ramp24, 24);
  sw_volume *v = load_ok(t.path, NULL);
  check_ramp(v);
  sw_volume_free(v);
  remove(t.path);
}

/* ---- NRRD --------------------------------------------------------------- */

static void
test_nrrd_attached_raw(void **state)
{
  (void)state;
  init_ramp();
  tpath t = tmp(".nrrd");
  write_attached(t.path,
                 "NRRD0005\n"
                 "# a comment\n"
                 "content: ramp\n"
                 "type: unsigned char\n"
                 "dimension: 3\n"
                 "space: right-anterior-superior\n"
                 "sizes: 2 3 4\n"
                 "kinds: domain domain domain\n"
                 "centers: cell cell cell\n"
                 "labels: \"x\" \"y\" \"z\"\n"
                 "spacings: 0.5 1.25 3\n"
                 "endian: big\n"
                 "encoding: raw\n"
                 "my key:=some: value\n"
                 "\n",
                 ramp24, 24);
  sw_volume *v = load_ok(t.path, NULL);
  check_ramp(v);
  assert_true(v->spacing[0] == 0.5 && v->spacing[1] == 1.25 &&
              v->spacing[2] == 3.0);
  sw_volume_free(v);
  remove(t.path);
}

static void
test_nrrd_attached_gzip(void **state)
{
  (void)state;
  init_ramp();
  size_t zl;
  unsigned char *z = deflate_buf(ramp24, 24, 31, &zl);
  tpath t = tmp(".nrrd");
  write_attached(t.path, NRRD_HDR3("uint8", "encoding: gzip\n\n"), z, zl);
  sw_volume *v = load_ok(t.path, NULL);
  check_ramp(v);
  sw_volume_free(v);
  /* "gz" is the same encoding; a zlib stream is accepted too. */
  free(z);
  z = deflate_buf(ramp24, 24, 15, &zl);
  write_attached(t.path, NRRD_HDR3("uint8", "encoding: gz\n\n"), z, zl);
  v = load_ok(t.path, NULL);
  check_ramp(v);
  sw_volume_free(v);
  free(z);
  remove(t.path);
}

static void
test_nrrd_detached(void **state)
{
  (void)state;
  init_ramp();
  tpath h = tmp(".nhdr"), r = tmp(".raw"), g = tmp(".raw.gz");
  char hdr[8192];
  sw_test_write_file(r.path, ramp24, 24);
  snprintf(hdr, sizeof hdr,
           NRRD_HDR3("uchar", "encoding: raw\ndata file: %s\n"),
           base_name(r.path));
  write_text(h.path, hdr);
  sw_volume *v = load_ok(h.path, NULL);
  check_ramp(v);
  sw_volume_free(v);

  size_t zl;
  unsigned char *z = deflate_buf(ramp24, 24, 31, &zl);
  sw_test_write_file(g.path, z, zl);
  free(z);
  /* "datafile" spelling, an absolute path, and a blank line with junk after
   * it, which a detached header ignores. */
  snprintf(hdr, sizeof hdr,
           NRRD_HDR3("uint8_t", "encoding: gzip\ndatafile: %s\n\njunk\n"),
           g.path);
  write_text(h.path, hdr);
  v = load_ok(h.path, NULL);
  check_ramp(v);
  sw_volume_free(v);

  /* Nonexistent data file: the header, its line and the field are named. */
  write_text(h.path, NRRD_HDR3("uint8", "encoding: raw\n"
                               "data file: no-such-file.raw\n"));
  load_fail(h.path, NULL, SW_ENOTFOUND, ":6: data file:");
  load_fail(h.path, NULL, SW_ENOTFOUND, "no-such-file.raw");
  remove(h.path);
  remove(r.path);
  remove(g.path);
}

static void
test_nrrd_int16_big(void **state)
{
  (void)state;
  /* 2x1x2 int16, big-endian: 1, -2, 300, -32768. */
  const unsigned char be[8] = {0x00, 0x01, 0xff, 0xfe, 0x01, 0x2c, 0x80, 0x00};
  tpath t = tmp(".nrrd");
  write_attached(t.path,
                 "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 1 2\n"
                 "endian: big\nencoding: raw\n\n", be, 8);
  sw_volume *v = load_ok(t.path, NULL);
  assert_int_equal(v->type, SW_TYPE_INT16);
  const int16_t *p = v->data;
  assert_int_equal(p[0], 1);
  assert_int_equal(p[1], -2);
  assert_int_equal(p[2], 300);
  assert_int_equal(p[3], -32768);
  assert_true(v->vmin == -32768.0 && v->vmax == 300.0);
  sw_volume_free(v);

  /* The same bytes little-endian. */
  write_attached(t.path,
                 "NRRD0004\ntype: int16\ndimension: 3\nsizes: 2 1 2\n"
                 "endian: little\nencoding: raw\n\n", be, 8);
  v = load_ok(t.path, NULL);
  p = v->data;
  assert_int_equal(p[0], 256);
  assert_int_equal(p[1], -257);
  assert_int_equal(p[3], 128);
  sw_volume_free(v);
  remove(t.path);
}

static void
test_nrrd_uint16_float(void **state)
{
  (void)state;
  const unsigned char le16[4] = {0xff, 0xff, 0x02, 0x01};
  tpath t = tmp(".nrrd");
  write_attached(t.path,
                 "NRRD0004\ntype: unsigned short int\ndimension: 3\n"
                 "sizes: 1 2 1\nendian: little\nencoding: raw\n\n", le16, 4);
  sw_volume *v = load_ok(t.path, NULL);
  assert_int_equal(v->type, SW_TYPE_UINT16);
  assert_true(sw_volume_get(v, 0) == 65535.0);
  assert_true(sw_volume_get(v, 1) == 258.0);
  assert_true(v->vmin == 258.0 && v->vmax == 65535.0);
  sw_volume_free(v);

  /* float32 big-endian: 1.5 = 3fc00000, -2 = c0000000. */
  const unsigned char bef[8] = {0x3f, 0xc0, 0, 0, 0xc0, 0, 0, 0};
  write_attached(t.path,
                 "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 1 1\n"
                 "endian: big\nencoding: raw\n\n", bef, 8);
  v = load_ok(t.path, NULL);
  assert_int_equal(v->type, SW_TYPE_FLOAT32);
  assert_true(sw_volume_get(v, 0) == 1.5);
  assert_true(sw_volume_get(v, 1) == -2.0);
  assert_true(v->vmin == -2.0 && v->vmax == 1.5);
  sw_volume_free(v);

  /* NaN in a float volume: rejected, naming the voxel and the file. */
  float f[4] = {1.0f, 2.0f, 3.0f, 4.0f};
  f[3] = NAN;
  unsigned char fb[16];
  memcpy(fb, f, sizeof fb);
  if (!host_little())
    swap4(fb, 4);
  write_attached(t.path,
                 "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 1\n"
                 "endian: little\nencoding: raw\n\n", fb, 16);
  load_fail(t.path, NULL, SW_ERANGE, "(1, 1, 0)");
  load_fail(t.path, NULL, SW_ERANGE, t.path);
  remove(t.path);
}

static void
test_nrrd_type_synonyms(void **state)
{
  (void)state;
  static const struct {
    const char *name;
    sw_scalar_type type;
  } syn[] = {
    {"uchar", SW_TYPE_UINT8}, {"unsigned char", SW_TYPE_UINT8},
    {"uint8", SW_TYPE_UINT8}, {"uint8_t", SW_TYPE_UINT8},
    {"short", SW_TYPE_INT16}, {"short int", SW_TYPE_INT16},
    {"signed short", SW_TYPE_INT16}, {"signed short int", SW_TYPE_INT16},
    {"int16", SW_TYPE_INT16}, {"int16_t", SW_TYPE_INT16},
    {"ushort", SW_TYPE_UINT16}, {"unsigned short", SW_TYPE_UINT16},
    {"unsigned short int", SW_TYPE_UINT16}, {"uint16", SW_TYPE_UINT16},
    {"uint16_t", SW_TYPE_UINT16}, {"float", SW_TYPE_FLOAT32},
  };
  unsigned char data[32];
  memset(data, 0, sizeof data);
  tpath t = tmp(".nrrd");
  for (size_t i = 0; i < sizeof syn / sizeof syn[0]; i++) {
    char hdr[256];
    snprintf(hdr, sizeof hdr,
             "NRRD0004\ntype: %s\ndimension: 3\nsizes: 2 2 2\n"
             "endian: little\nencoding: raw\n\n", syn[i].name);
    write_attached(t.path, hdr, data, 8 * sw_scalar_size(syn[i].type));
    sw_volume *v = load_ok(t.path, NULL);
    assert_int_equal(v->type, syn[i].type);
    sw_volume_free(v);
  }
  write_attached(t.path, NRRD_HDR3("double", "endian: little\n"
                                   "encoding: raw\n\n"), data, 32);
  load_fail(t.path, NULL, SW_EUNSUPPORTED, ":2: type: 'double'");
  remove(t.path);
}

static void
test_nrrd_space_directions(void **state)
{
  (void)state;
  init_ramp();
  tpath t = tmp(".nrrd");
  write_attached(t.path,
                 NRRD_HDR3("uint8",
                           "space: left-posterior-superior\n"
                           "space directions: (1,0,0) (0, -1.5 ,0) (0,0,2)\n"
                           "space origin: (10,20,30)\n"
                           "measurement frame: (1,0,0) (0,1,0) (0,0,1)\n"
                           "encoding: raw\n\n"),
                 ramp24, 24);
  sw_volume *v = load_ok(t.path, NULL);
  check_ramp(v);
  assert_true(v->spacing[0] == 1.0 && v->spacing[1] == 1.5 &&
              v->spacing[2] == 2.0);
  sw_volume_free(v);

  /* A permuted axis is still axis-aligned; tiny rounding is tolerated. */
  write_attached(t.path,
                 NRRD_HDR3("uint8",
                           "space dimension: 3\n"
                           "space directions: (0,3,1e-12) (4,0,0) (0,0,1)\n"
                           "encoding: raw\n\n"),
                 ramp24, 24);
  v = load_ok(t.path, NULL);
  assert_true(v->spacing[0] == 3.0 && v->spacing[1] == 4.0);
  sw_volume_free(v);

  write_attached(t.path,
                 NRRD_HDR3("uint8",
                           "space directions: (1,0,0) (0,0.7,0.7) (0,0,1)\n"
                           "encoding: raw\n\n"),
                 ramp24, 24);
  load_fail(t.path, NULL, SW_EUNSUPPORTED, ":5: space directions");
  load_fail(t.path, NULL, SW_EUNSUPPORTED, "aligned");
  write_attached(t.path,
                 NRRD_HDR3("uint8", "space directions: (1,0,0) (0,1,0)\n"
                           "encoding: raw\n\n"), ramp24, 24);
  load_fail(t.path, NULL, SW_EPARSE, ":5: space directions");
  write_attached(t.path,
                 NRRD_HDR3("uint8", "space directions: (1,0,0) (0,1) "
                           "(0,0,1)\nencoding: raw\n\n"), ramp24, 24);
  load_fail(t.path, NULL, SW_EPARSE, ":5: space directions");
  write_attached(t.path,
                 NRRD_HDR3("uint8", "spacings: 1 1 1\n"
                           "space directions: (1,0,0) (0,1,0) (0,0,1)\n"
                           "encoding: raw\n\n"), ramp24, 24);
  load_fail(t.path, NULL, SW_EPARSE, "both");
  remove(t.path);
}

static void
test_nrrd_header_errors(void **state)
{
  (void)state;
  init_ramp();
  tpath t = tmp(".nrrd");

  /* Missing fields are reported together, before any data is read. */
  write_attached(t.path, "NRRD0004\ndimension: 3\nencoding: raw\n\n",
                 ramp24, 24);
  load_fail(t.path, NULL, SW_EPARSE, "type, sizes");
  write_text(t.path, "NRRD0004\n");
  load_fail(t.path, NULL, SW_EPARSE, "type, dimension, sizes, encoding");
  write_attached(t.path, "NRRD0004\ntype: short\ndimension: 3\n"
                 "sizes: 2 3 4\nencoding: raw\n\n", ramp24, 24);
  load_fail(t.path, NULL, SW_EPARSE, "endian");

  /* Unknown field, with its line number. */
  write_attached(t.path, NRRD_HDR3("uint8", "colour: blue\nencoding: raw\n\n"),
                 ramp24, 24);
  load_fail(t.path, NULL, SW_EPARSE, ":5: unknown NRRD field 'colour'");
  write_attached(t.path, NRRD_HDR3("uint8", "no colon here\n"), ramp24, 24);
  load_fail(t.path, NULL, SW_EPARSE, ":5:");
  write_attached(t.path, NRRD_HDR3("uint8", "sizes: 2 3 4\n"), ramp24, 24);
  load_fail(t.path, NULL, SW_EPARSE, ":5: field 'sizes' given twice");

  /* Magic. */
  write_text(t.path, "NRRD0006\ntype: uint8\n");
  load_fail(t.path, NULL, SW_EPARSE, ":1: not a NRRD file");
  write_text(t.path, "P5\n2 2\n255\n");
  load_fail(t.path, NULL, SW_EPARSE, "not a NRRD file");
  write_text(t.path, "");
  load_fail(t.path, NULL, SW_EPARSE, "not a NRRD file");

  /* Bad sizes. */
  static const char *const bad_sizes[] = {
    "sizes: 2 3\n", "sizes: 2 3 4 5\n", "sizes: 2 x 4\n", "sizes: 2 0 4\n",
    "sizes: -2 3 4\n", "sizes: 2.5 3 4\n", "sizes:\n",
  };
  for (size_t i = 0; i < sizeof bad_sizes / sizeof bad_sizes[0]; i++) {
    char hdr[256];
    snprintf(hdr, sizeof hdr, "NRRD0004\ntype: uint8\ndimension: 3\n%s"
             "encoding: raw\n\n", bad_sizes[i]);
    write_attached(t.path, hdr, ramp24, 24);
    load_fail(t.path, NULL, SW_EPARSE, ":4: sizes");
  }
  /* Overflowing sizes. */
  write_attached(t.path, "NRRD0004\ntype: uint8\ndimension: 3\n"
                 "sizes: 4294967296 4294967296 4294967296\nencoding: raw\n\n",
                 ramp24, 24);
  load_fail(t.path, NULL, SW_ETOOBIG, "overflow");
  write_attached(t.path, "NRRD0004\ntype: float\ndimension: 3\n"
                 "sizes: 2305843009213693952 2 1\nendian: little\n"
                 "encoding: raw\n\n", ramp24, 24);
  load_fail(t.path, NULL, SW_ETOOBIG, "sizes");
  write_attached(t.path, "NRRD0004\ntype: uint8\ndimension: 3\n"
                 "sizes: 99999999999999999999999 1 1\nencoding: raw\n\n",
                 ramp24, 24);
  load_fail(t.path, NULL, SW_ETOOBIG, ":4: sizes");

  /* The voxel limit names the flag that raises it. */
  write_attached(t.path, NRRD_HDR3("uint8", "encoding: raw\n\n"), ramp24, 24);
  sw_volume_opts o;
  memset(&o, 0, sizeof o);
  o.max_voxels = 23;
  load_fail(t.path, &o, SW_ETOOBIG, "--max-voxels");
  o.max_voxels = 24;
  sw_volume *v = load_ok(t.path, &o);
  sw_volume_free(v);
  write_attached(t.path, "NRRD0004\ntype: uint8\ndimension: 3\n"
                 "sizes: 2048 1024 1024\nencoding: raw\n\n", ramp24, 24);
  load_fail(t.path, NULL, SW_ETOOBIG, "--max-voxels");

  /* Other field values. */
  static const struct {
    const char *line;
    int code;
    const char *needle;
  } bad[] = {
    {"dimension: 4\n", SW_EUNSUPPORTED, ":3: dimension: 4"},
    {"dimension: three\n", SW_EPARSE, ":3: dimension"},
    {"encoding: bzip2\n", SW_EUNSUPPORTED, ":3: encoding: 'bzip2'"},
    {"encoding: ascii\n", SW_EUNSUPPORTED, ":3: encoding"},
    {"endian: middle\n", SW_EPARSE, ":3: endian"},
    {"spacings: 1 0 1\n", SW_EPARSE, ":3: spacings"},
    {"spacings: 1 -1 1\n", SW_EPARSE, ":3: spacings"},
    {"spacings: 1 1\n", SW_EPARSE, ":3: spacings"},
    {"spacings: 1 1 inf\n", SW_EPARSE, ":3: spacings"},
    {"byte skip: -2\n", SW_EPARSE, ":3: byte skip"},
    {"line skip: x\n", SW_EPARSE, ":3: line skip"},
    {"data file: LIST\n", SW_EUNSUPPORTED, ":3: data file"},
    {"data file: slice%03d.raw 1 10 1\n", SW_EUNSUPPORTED, ":3: data file"},
  };
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    char hdr[256];
    snprintf(hdr, sizeof hdr, "NRRD0004\ntype: uint8\n%s", bad[i].line);
    write_attached(t.path, hdr, ramp24, 24);
    load_fail(t.path, NULL, bad[i].code, bad[i].needle);
  }

  /* NaN spacing means "unknown": 1. */
  write_attached(t.path, NRRD_HDR3("uint8", "spacings: nan 2 NaN\n"
                                   "encoding: raw\n\n"), ramp24, 24);
  v = load_ok(t.path, NULL);
  assert_true(v->spacing[0] == 1.0 && v->spacing[1] == 2.0 &&
              v->spacing[2] == 1.0);
  sw_volume_free(v);

  /* A header line longer than the cap, and a NUL byte in the header. */
  size_t big = 10000;
  char *longline = malloc(big + 64);
  assert_non_null(longline);
  strcpy(longline, "NRRD0004\ncontent: ");
  size_t l = strlen(longline);
  memset(longline + l, 'a', big);
  strcpy(longline + l + big, "\n");
  write_text(t.path, longline);
  free(longline);
  load_fail(t.path, NULL, SW_EPARSE, ":2: header line longer");
  sw_test_write_file(t.path, "NRRD0004\ntype: ui\0nt8\n", 22);
  load_fail(t.path, NULL, SW_EPARSE, ":2: NUL");
  remove(t.path);
}

static void
test_nrrd_data_errors(void **state)
{
  (void)state;
  init_ramp();
  tpath t = tmp(".nrrd");
  const char *hraw = NRRD_HDR3("uint8", "encoding: raw\n\n");
  const char *hgz = NRRD_HDR3("uint8", "encoding: gzip\n\n");

  write_attached(t.path, hraw, ramp24, 23);
  load_fail(t.path, NULL, SW_ETRUNC, "23 of the expected 24");
  write_attached(t.path, hraw, ramp24, 0);
  load_fail(t.path, NULL, SW_ETRUNC, "truncated");
  write_text(t.path, NRRD_HDR3("uint8", "encoding: raw\n"));
  load_fail(t.path, NULL, SW_ETRUNC, "truncated");
  unsigned char more[25];
  memcpy(more, ramp24, 24);
  more[24] = '\n';
  write_attached(t.path, hraw, more, 25);
  load_fail(t.path, NULL, SW_EPARSE, "oversized");

  size_t zl;
  unsigned char *z = deflate_buf(ramp24, 24, 31, &zl);
  /* Cut inside the deflate data, and cut in the gzip trailer. */
  write_attached(t.path, hgz, z, zl / 2);
  load_fail(t.path, NULL, SW_ETRUNC, "truncated");
  write_attached(t.path, hgz, z, zl - 4);
  load_fail(t.path, NULL, SW_ETRUNC, "truncated");
  write_attached(t.path, hgz, z, 0);
  load_fail(t.path, NULL, SW_ETRUNC, "truncated");
  /* Corrupt: a broken header, then flipped bits in the body. */
  unsigned char *c = malloc(zl + 8);
  assert_non_null(c);
  memcpy(c, z, zl);
  c[2] = 99;   /* unknown compression method */
  write_attached(t.path, hgz, c, zl);
  load_fail(t.path, NULL, SW_EPARSE, "corrupt");
  memcpy(c, z, zl);
  for (size_t i = 10; i < zl - 8; i++)
    c[i] ^= 0x5a;
  write_attached(t.path, hgz, c, zl);
  sw_volume *v = (sw_volume *)(uintptr_t)1;
  sw_diag d;
  int rc = sw_volume_load(&v, t.path, NULL, &d);
  assert_true(rc == SW_EPARSE || rc == SW_ETRUNC);
  assert_null(v);
  /* Junk after the stream. */
  memcpy(c, z, zl);
  memcpy(c + zl, "JUNK", 4);
  write_attached(t.path, hgz, c, zl + 4);
  load_fail(t.path, NULL, SW_EPARSE, "oversized");
  free(c);
  free(z);

  /* A stream that inflates to more than the sizes say. */
  unsigned char big[25] = {0};
  z = deflate_buf(big, 25, 31, &zl);
  write_attached(t.path, hgz, z, zl);
  load_fail(t.path, NULL, SW_EPARSE, "oversized");
  free(z);
  /* ... or to less. */
  z = deflate_buf(ramp24, 20, 31, &zl);
  write_attached(t.path, hgz, z, zl);
  load_fail(t.path, NULL, SW_ETRUNC, "20 of the expected 24");
  /* Two gzip members that together hold the data are one stream. */
  size_t zl2;
  unsigned char *z2 = deflate_buf(ramp24 + 20, 4, 31, &zl2);
  unsigned char *both = malloc(zl + zl2);
  assert_non_null(both);
  memcpy(both, z, zl);
  memcpy(both + zl, z2, zl2);
  write_attached(t.path, hgz, both, zl + zl2);
  v = load_ok(t.path, NULL);
  check_ramp(v);
  sw_volume_free(v);
  free(both);
  free(z2);
  free(z);
  remove(t.path);
}

static void
test_nrrd_skips(void **state)
{
  (void)state;
  init_ramp();
  tpath h = tmp(".nhdr"), r = tmp(".raw");
  unsigned char buf[64];
  memcpy(buf, "line one\nline two\nXYZ", 21);
  memcpy(buf + 21, ramp24, 24);
  sw_test_write_file(r.path, buf, 45);
  char hdr[8192];
  snprintf(hdr, sizeof hdr, NRRD_HDR3("uint8", "encoding: raw\nline skip: 2\n"
           "byte skip: 3\ndata file: %s\n"), base_name(r.path));
  write_text(h.path, hdr);
  sw_volume *v = load_ok(h.path, NULL);
  check_ramp(v);
  sw_volume_free(v);
  /* byte skip -1: the data ends the file. */
  snprintf(hdr, sizeof hdr, NRRD_HDR3("uint8", "encoding: raw\n"
           "byte skip: -1\ndata file: %s\n"), base_name(r.path));
  write_text(h.path, hdr);
  v = load_ok(h.path, NULL);
  check_ramp(v);
  sw_volume_free(v);
  /* Skips past the end of the file. */
  snprintf(hdr, sizeof hdr, NRRD_HDR3("uint8", "encoding: raw\n"
           "line skip: 5\ndata file: %s\n"), base_name(r.path));
  write_text(h.path, hdr);
  load_fail(h.path, NULL, SW_ETRUNC, "lines to skip");
  snprintf(hdr, sizeof hdr, NRRD_HDR3("uint8", "encoding: raw\n"
           "byte skip: 100\ndata file: %s\n"), base_name(r.path));
  write_text(h.path, hdr);
  load_fail(h.path, NULL, SW_ETRUNC, "skip");
  snprintf(hdr, sizeof hdr, NRRD_HDR3("uint8", "encoding: gzip\n"
           "byte skip: 4\ndata file: %s\n"), base_name(r.path));
  write_text(h.path, hdr);
  load_fail(h.path, NULL, SW_EUNSUPPORTED, "byte skip");
  sw_test_write_file(r.path, ramp24, 10);
  snprintf(hdr, sizeof hdr, NRRD_HDR3("uint8", "encoding: raw\n"
           "byte skip: -1\ndata file: %s\n"), base_name(r.path));
  write_text(h.path, hdr);
  load_fail(h.path, NULL, SW_ETRUNC, "truncated");
  remove(h.path);
  remove(r.path);
}

/* ---- MetaImage --------------------------------------------------------- */

#define MHA_HDR3(type, extra)                                                 \
  "ObjectType = Image\n"                                                      \
  "NDims = 3\n"                                                               \
  "DimSize = 2 3 4\n"                                                         \
  "ElementType = " type "\n" extra

static void
test_mha_local(void **state)
{
  (void)state;
  init_ramp();
  tpath t = tmp(".mha");
  write_attached(t.path,
                 "ObjectType = Image\n"
                 "NDims = 3\n"
                 "BinaryData = True\n"
                 "BinaryDataByteOrderMSB = False\n"
                 "CompressedData = False\n"
                 "TransformMatrix = 1 0 0 0 1 0 0 0 1\n"
                 "Offset = -10 0 5.5\n"
                 "CenterOfRotation = 0 0 0\n"
                 "AnatomicalOrientation = RAI\n"
                 "ElementNumberOfChannels = 1\n"
                 "ElementSpacing = 0.5 0.75 2\n"
                 "DimSize = 2 3 4\n"
                 "HeaderSize = 0\n"
                 "ElementType = MET_UCHAR\n"
                 "ElementDataFile = LOCAL\n",
                 ramp24, 24);
  sw_volume *v = load_ok(t.path, NULL);
  check_ramp(v);
  assert_true(v->spacing[0] == 0.5 && v->spacing[1] == 0.75 &&
              v->spacing[2] == 2.0);
  sw_volume_free(v);

  /* ElementSize is the fallback spacing; CRLF line ends are fine. */
  write_attached(t.path,
                 "NDims = 3\r\nDimSize = 2 3 4\r\nElementSize = 3 2 1\r\n"
                 "ElementType = MET_UCHAR\r\nElementDataFile = LOCAL\r\n",
                 ramp24, 24);
  v = load_ok(t.path, NULL);
  check_ramp(v);
  assert_true(v->spacing[0] == 3.0 && v->spacing[1] == 2.0 &&
              v->spacing[2] == 1.0);
  sw_volume_free(v);
  remove(t.path);
}

static void
test_mhd_detached_types(void **state)
{
  (void)state;
  tpath h = tmp(".mhd"), r = tmp(".raw");
  char hdr[8192];

  /* MET_SHORT, big-endian. */
  const unsigned char be[8] = {0x00, 0x01, 0xff, 0xfe, 0x01, 0x2c, 0x80, 0x00};
  sw_test_write_file(r.path, be, 8);
  snprintf(hdr, sizeof hdr,
           "NDims = 3\nDimSize = 2 1 2\nElementType = MET_SHORT\n"
           "BinaryData = True\nBinaryDataByteOrderMSB = True\n"
           "ElementDataFile = %s\n", base_name(r.path));
  write_text(h.path, hdr);
  sw_volume *v = load_ok(h.path, NULL);
  assert_int_equal(v->type, SW_TYPE_INT16);
  const int16_t *p = v->data;
  assert_int_equal(p[0], 1);
  assert_int_equal(p[1], -2);
  assert_int_equal(p[2], 300);
  assert_int_equal(p[3], -32768);
  sw_volume_free(v);

  /* MET_USHORT with the ElementByteOrderMSB synonym. */
  snprintf(hdr, sizeof hdr,
           "NDims = 3\nDimSize = 2 1 2\nElementType = MET_USHORT\n"
           "ElementByteOrderMSB = True\nElementDataFile = %s\n",
           base_name(r.path));
  write_text(h.path, hdr);
  v = load_ok(h.path, NULL);
  assert_int_equal(v->type, SW_TYPE_UINT16);
  assert_true(sw_volume_get(v, 1) == 65534.0);
  assert_true(sw_volume_get(v, 3) == 32768.0);
  sw_volume_free(v);

  /* MET_FLOAT big-endian, with a HeaderSize to skip. */
  const unsigned char bef[12] = {9, 9, 9, 9, 0x3f, 0xc0, 0, 0, 0xc0, 0, 0, 0};
  sw_test_write_file(r.path, bef, 12);
  snprintf(hdr, sizeof hdr,
           "NDims = 3\nDimSize = 2 1 1\nElementType = MET_FLOAT\n"
           "HeaderSize = 4\nBinaryDataByteOrderMSB = True\n"
           "ElementDataFile = %s\n", base_name(r.path));
  write_text(h.path, hdr);
  v = load_ok(h.path, NULL);
  assert_int_equal(v->type, SW_TYPE_FLOAT32);
  assert_true(sw_volume_get(v, 0) == 1.5 && sw_volume_get(v, 1) == -2.0);
  sw_volume_free(v);
  /* HeaderSize = -1: the data ends the file. */
  snprintf(hdr, sizeof hdr,
           "NDims = 3\nDimSize = 2 1 1\nElementType = MET_FLOAT\n"
           "HeaderSize = -1\nElementByteOrderMSB = True\n"
           "ElementDataFile = %s\n", base_name(r.path));
  write_text(h.path, hdr);
  v = load_ok(h.path, NULL);
  assert_true(sw_volume_get(v, 0) == 1.5 && sw_volume_get(v, 1) == -2.0);
  sw_volume_free(v);

  /* NaN float. */
  const unsigned char nanf[8] = {0x3f, 0xc0, 0, 0, 0x7f, 0xc0, 0, 0};
  sw_test_write_file(r.path, nanf, 8);
  snprintf(hdr, sizeof hdr,
           "NDims = 3\nDimSize = 1 1 2\nElementType = MET_FLOAT\n"
           "BinaryDataByteOrderMSB = True\nElementDataFile = %s\n",
           base_name(r.path));
  write_text(h.path, hdr);
  load_fail(h.path, NULL, SW_ERANGE, "(0, 0, 1)");

  /* Nonexistent data file. */
  write_text(h.path, MHA_HDR3("MET_UCHAR", "ElementDataFile = nope.raw\n"));
  load_fail(h.path, NULL, SW_ENOTFOUND, ":5: ElementDataFile");
  load_fail(h.path, NULL, SW_ENOTFOUND, "nope.raw");
  remove(h.path);
  remove(r.path);
}

static void
test_mha_compressed(void **state)
{
  (void)state;
  init_ramp();
  size_t zl;
  unsigned char *z = deflate_buf(ramp24, 24, 15, &zl);
  tpath t = tmp(".mha"), h = tmp(".mhd"), r = tmp(".zraw");
  char hdr[8192];
  snprintf(hdr, sizeof hdr,
           MHA_HDR3("MET_UCHAR", "CompressedData = True\n"
                    "CompressedDataSize = %zu\nElementDataFile = LOCAL\n"),
           zl);
  write_attached(t.path, hdr, z, zl);
  sw_volume *v = load_ok(t.path, NULL);
  check_ramp(v);
  sw_volume_free(v);

  sw_test_write_file(r.path, z, zl);
  snprintf(hdr, sizeof hdr,
           MHA_HDR3("MET_UCHAR", "CompressedData = True\n"
                    "ElementDataFile = %s\n"), base_name(r.path));
  write_text(h.path, hdr);
  v = load_ok(h.path, NULL);
  check_ramp(v);
  sw_volume_free(v);

  /* Compressed big-endian int16. */
  const unsigned char be[8] = {0x00, 0x01, 0xff, 0xfe, 0x01, 0x2c, 0x80, 0x00};
  size_t bl;
  unsigned char *bz = deflate_buf(be, 8, 15, &bl);
  write_attached(t.path, "NDims = 3\nDimSize = 2 2 1\n"
                 "ElementType = MET_SHORT\nCompressedData = True\n"
                 "BinaryDataByteOrderMSB = True\nElementDataFile = LOCAL\n",
                 bz, bl);
  v = load_ok(t.path, NULL);
  assert_true(sw_volume_get(v, 1) == -2.0 && sw_volume_get(v, 3) == -32768.0);
  sw_volume_free(v);
  free(bz);

  /* Truncated, corrupt and oversized streams. */
  const char *hz = MHA_HDR3("MET_UCHAR", "CompressedData = True\n"
                            "ElementDataFile = LOCAL\n");
  write_attached(t.path, hz, z, zl - 3);
  load_fail(t.path, NULL, SW_ETRUNC, "truncated");
  write_attached(t.path, hz, z, zl / 2);
  load_fail(t.path, NULL, SW_ETRUNC, "truncated");
  unsigned char *c = malloc(zl);
  assert_non_null(c);
  memcpy(c, z, zl);
  c[0] = 0x12;
  write_attached(t.path, hz, c, zl);
  load_fail(t.path, NULL, SW_EPARSE, "corrupt");
  free(c);
  free(z);
  unsigned char zeros[30] = {0};
  z = deflate_buf(zeros, 30, 15, &zl);
  write_attached(t.path, hz, z, zl);
  load_fail(t.path, NULL, SW_EPARSE, "oversized");
  free(z);
  snprintf(hdr, sizeof hdr, MHA_HDR3("MET_UCHAR", "CompressedData = True\n"
           "HeaderSize = -1\nElementDataFile = LOCAL\n"));
  write_attached(t.path, hdr, ramp24, 24);
  load_fail(t.path, NULL, SW_EUNSUPPORTED, "HeaderSize");
  remove(t.path);
  remove(h.path);
  remove(r.path);
}

static void
test_mha_errors(void **state)
{
  (void)state;
  init_ramp();
  tpath t = tmp(".mha");
  const char *hraw = MHA_HDR3("MET_UCHAR", "ElementDataFile = LOCAL\n");
  write_attached(t.path, hraw, ramp24, 23);
  load_fail(t.path, NULL, SW_ETRUNC, "23 of the expected 24");
  unsigned char more[26] = {0};
  memcpy(more, ramp24, 24);
  write_attached(t.path, hraw, more, 26);
  load_fail(t.path, NULL, SW_EPARSE, "oversized");

  write_attached(t.path, "NDims = 3\nElementDataFile = LOCAL\n", ramp24, 24);
  load_fail(t.path, NULL, SW_EPARSE, "DimSize, ElementType");
  write_text(t.path, "");
  load_fail(t.path, NULL, SW_EPARSE,
            "NDims, DimSize, ElementType, ElementDataFile");
  write_attached(t.path, MHA_HDR3("MET_UCHAR", "Colour = blue\n"
                 "ElementDataFile = LOCAL\n"), ramp24, 24);
  load_fail(t.path, NULL, SW_EPARSE, ":5: unknown MetaImage field 'Colour'");
  write_attached(t.path, MHA_HDR3("MET_UCHAR", "NDims = 3\n"), ramp24, 24);
  load_fail(t.path, NULL, SW_EPARSE, ":5: field 'NDims' given twice");
  write_attached(t.path, "NDims 3\n", ramp24, 24);
  load_fail(t.path, NULL, SW_EPARSE, ":1: expected");

  static const struct {
    const char *lines;
    int code;
    const char *needle;
  } bad[] = {
    {"NDims = 2\n", SW_EUNSUPPORTED, ":1: NDims: 2"},
    {"ObjectType = Mesh\n", SW_EUNSUPPORTED, ":1: ObjectType"},
    {"DimSize = 2 3\n", SW_EPARSE, ":1: DimSize"},
    {"DimSize = 2 0 4\n", SW_EPARSE, ":1: DimSize"},
    {"DimSize = a b c\n", SW_EPARSE, ":1: DimSize"},
    {"ElementType = MET_DOUBLE\n", SW_EUNSUPPORTED, ":1: ElementType"},
    {"ElementType = MET_CHAR\n", SW_EUNSUPPORTED, ":1: ElementType"},
    {"ElementSpacing = 1 0 1\n", SW_EPARSE, ":1: ElementSpacing"},
    {"ElementSpacing = 1 1\n", SW_EPARSE, ":1: ElementSpacing"},
    {"BinaryData = False\n", SW_EUNSUPPORTED, ":1: BinaryData"},
    {"BinaryData = Maybe\n", SW_EPARSE, ":1: BinaryData"},
    {"BinaryDataByteOrderMSB = yes\n", SW_EPARSE, ":1: BinaryDataByteOrderMSB"},
    {"CompressedData = 2\n", SW_EPARSE, ":1: CompressedData"},
    {"CompressedDataSize = -5\n", SW_EPARSE, ":1: CompressedDataSize"},
    {"HeaderSize = -3\n", SW_EPARSE, ":1: HeaderSize"},
    {"ElementNumberOfChannels = 3\n", SW_EUNSUPPORTED,
     ":1: ElementNumberOfChannels"},
    {"TransformMatrix = 0.7 0.7 0 -0.7 0.7 0 0 0 1\n", SW_EUNSUPPORTED,
     ":1: TransformMatrix"},
    {"TransformMatrix = 1 0 0\n", SW_EPARSE, ":1: TransformMatrix"},
    {"ElementDataFile = LIST\n", SW_EUNSUPPORTED, ":1: ElementDataFile"},
    {"ElementDataFile = s%03d.raw 1 5 1\n", SW_EUNSUPPORTED,
     ":1: ElementDataFile"},
  };
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    write_attached(t.path, bad[i].lines, ramp24, 24);
    load_fail(t.path, NULL, bad[i].code, bad[i].needle);
  }
  /* A signed permutation is axis-aligned. */
  write_attached(t.path, MHA_HDR3("MET_UCHAR",
                 "TransformMatrix = 0 -1 0 1 0 0 0 0 1\n"
                 "ElementDataFile = LOCAL\n"), ramp24, 24);
  sw_volume *v = load_ok(t.path, NULL);
  check_ramp(v);
  sw_volume_free(v);

  /* Sizes: overflow and the voxel limit. */
  write_attached(t.path, "NDims = 3\n"
                 "DimSize = 4294967296 4294967296 4294967296\n"
                 "ElementType = MET_UCHAR\nElementDataFile = LOCAL\n",
                 ramp24, 24);
  load_fail(t.path, NULL, SW_ETOOBIG, "overflow");
  write_attached(t.path, hraw, ramp24, 24);
  sw_volume_opts o;
  memset(&o, 0, sizeof o);
  o.max_voxels = 10;
  load_fail(t.path, &o, SW_ETOOBIG, "--max-voxels");
  load_fail(t.path, &o, SW_ETOOBIG, ":3: DimSize");
  remove(t.path);
}

/* ---- Raw -------------------------------------------------------------- */

static void
test_raw(void **state)
{
  (void)state;
  init_ramp();
  tpath t = tmp(".raw"), g = tmp(".raw.gz");
  sw_volume_opts o;
  memset(&o, 0, sizeof o);
  o.raw_dims[0] = 2;
  o.raw_dims[1] = 3;
  o.raw_dims[2] = 4;
  o.raw_type = SW_TYPE_UINT8;
  o.raw_spacing[2] = 2.5;
  sw_test_write_file(t.path, ramp24, 24);
  sw_volume *v = load_ok(t.path, &o);
  check_ramp(v);
  assert_true(v->spacing[0] == 1.0 && v->spacing[1] == 1.0 &&
              v->spacing[2] == 2.5);
  sw_volume_free(v);

  /* Raw geometry wins over the extension. */
  tpath n = tmp(".nrrd");
  sw_test_write_file(n.path, ramp24, 24);
  v = load_ok(n.path, &o);
  check_ramp(v);
  sw_volume_free(v);
  remove(n.path);

  size_t zl;
  unsigned char *z = deflate_buf(ramp24, 24, 31, &zl);
  sw_test_write_file(g.path, z, zl);
  v = load_ok(g.path, &o);
  check_ramp(v);
  sw_volume_free(v);
  sw_test_write_file(g.path, z, zl - 5);
  load_fail(g.path, &o, SW_ETRUNC, "truncated");
  free(z);
  unsigned char zeros[40] = {0};
  z = deflate_buf(zeros, 40, 31, &zl);
  sw_test_write_file(g.path, z, zl);
  load_fail(g.path, &o, SW_EPARSE, "oversized");
  free(z);

  sw_test_write_file(t.path, ramp24, 20);
  load_fail(t.path, &o, SW_ETRUNC, "20 of the expected 24");
  unsigned char more[30] = {0};
  sw_test_write_file(t.path, more, 30);
  load_fail(t.path, &o, SW_EPARSE, "oversized");

  /* int16 big-endian and float little-endian. */
  const unsigned char be[8] = {0x00, 0x01, 0xff, 0xfe, 0x01, 0x2c, 0x80, 0x00};
  sw_test_write_file(t.path, be, 8);
  o.raw_dims[0] = 4;
  o.raw_dims[1] = 1;
  o.raw_dims[2] = 1;
  o.raw_type = SW_TYPE_INT16;
  o.raw_big_endian = 1;
  v = load_ok(t.path, &o);
  assert_true(sw_volume_get(v, 0) == 1.0 && sw_volume_get(v, 1) == -2.0 &&
              sw_volume_get(v, 2) == 300.0 && sw_volume_get(v, 3) == -32768.0);
  sw_volume_free(v);
  const unsigned char lef[8] = {0, 0, 0xc0, 0x3f, 0, 0, 0x80, 0x7f};
  sw_test_write_file(t.path, lef, 8);
  o.raw_dims[0] = 2;
  o.raw_type = SW_TYPE_FLOAT32;
  o.raw_big_endian = 0;
  load_fail(t.path, &o, SW_ERANGE, "(1, 0, 0)");

  /* Bad options. */
  o.raw_type = SW_TYPE_UNKNOWN;
  load_fail(t.path, &o, SW_EINVAL, "--type");
  o.raw_type = SW_TYPE_UINT8;
  o.raw_dims[1] = 0;
  load_fail(t.path, &o, SW_EINVAL, ">= 1");
  o.raw_dims[1] = 1;
  o.raw_spacing[0] = -1.0;
  load_fail(t.path, &o, SW_EINVAL, "spacing");
  o.raw_spacing[0] = 0.0;
  o.raw_dims[0] = o.raw_dims[1] = o.raw_dims[2] = 4294967296u;
  load_fail(t.path, &o, SW_ETOOBIG, "overflow");
  o.raw_dims[0] = o.raw_dims[1] = o.raw_dims[2] = 2048;
  load_fail(t.path, &o, SW_ETOOBIG, "--max-voxels");
  sw_volume *w = (sw_volume *)(uintptr_t)1;
  sw_diag d;
  EXPECT_FAIL(sw_volume_read_raw(&w, t.path, NULL, &d), w, SW_EINVAL, &d,
              "--dims");
  remove(t.path);
  remove(g.path);
}

/* ---- Phantom ---------------------------------------------------------- */

static void
test_phantom(void **state)
{
  (void)state;
  sw_volume *v = load_ok("phantom:1", NULL);
  assert_int_equal(v->nvoxels, 1);
  assert_int_equal(v->type, SW_TYPE_UINT8);
  /* The origin is brain tissue: 1 - 0.8 = 0.2, so 51. */
  assert_int_equal(((uint8_t *)v->data)[0], 51);
  sw_volume_free(v);

  v = load_ok("phantom:2", NULL);
  assert_int_equal(v->nvoxels, 8);
  /* The corners (+-1, +-1, +-1) lie outside the skull. */
  for (size_t i = 0; i < 8; i++)
    assert_int_equal(((uint8_t *)v->data)[i], 0);
  assert_true(v->vmin == 0.0 && v->vmax == 0.0);
  sw_volume_free(v);

  v = load_ok("phantom:64", NULL);
  sw_volume *w = load_ok("phantom:64", NULL);
  assert_int_equal(v->dims[0], 64);
  assert_int_equal(v->dims[2], 64);
  assert_true(v->spacing[0] == 1.0 && v->spacing[2] == 1.0);
  assert_memory_equal(v->data, w->data, v->nvoxels);
  sw_volume_free(w);
  const uint8_t *p = v->data;
  assert_true(v->vmin == 0.0 && v->vmax == 255.0);
  /* Middle: brain (51); skull on the x axis near x = +-0.66 (255); the
   * ventricle at about (0.22, 0, 0) is 0; a small tumour near
   * (-0.08, -0.6, 0) and the large ellipsoid at y = 0.35 are 0.3 (76). */
  assert_int_equal(p[sw_volume_index(v, 32, 32, 32)], 51);
  assert_int_equal(p[sw_volume_index(v, 31, 31, 31)], 51);
  assert_int_equal(p[sw_volume_index(v, 31, 32, 32)], 51);
  /* The skull is about one voxel thick at N = 64, so anti-aliasing softens it. */
  assert_true(p[sw_volume_index(v, 10, 32, 32)] > 90);
  assert_true(p[sw_volume_index(v, 53, 32, 32)] > 90);
  assert_int_equal(p[sw_volume_index(v, 0, 32, 32)], 0);
  assert_int_equal(p[sw_volume_index(v, 38, 32, 32)], 0);
  assert_true(p[sw_volume_index(v, 29, 12, 32)] > 51);   /* small: anti-aliased */
  assert_int_equal(p[sw_volume_index(v, 32, 40, 32)], 76);
  /* The skull (ellipsoids 1 and 2) is mirror-symmetric in x; the interior
   * is deliberately not (Shepp-Logan's ventricles differ). */
  size_t skull = 0, asym = 0;
  for (size_t k = 0; k < 64; k++)
    for (size_t j = 0; j < 64; j++)
      for (size_t i = 0; i < 64; i++) {
        uint8_t a = p[sw_volume_index(v, i, j, k)];
        uint8_t b = p[sw_volume_index(v, 63 - i, j, k)];
        assert_int_equal(a >= 90, b >= 90);
        skull += (a >= 90);
        asym += (a != b);
      }
  assert_true(skull > 1000);
  assert_true(asym > 0);
  sw_volume_free(v);

  load_fail("phantom:abc", NULL, SW_EINVAL, "phantom:abc");
  load_fail("phantom:", NULL, SW_EINVAL, "1 to 1024");
  load_fail("phantom:0", NULL, SW_EINVAL, "1 to 1024");
  load_fail("phantom:1025", NULL, SW_EINVAL, "1 to 1024");
  load_fail("phantom:-5", NULL, SW_EINVAL, NULL);
  load_fail("phantom:64x", NULL, SW_EINVAL, NULL);
  load_fail("phantom:99999999999999999999999", NULL, SW_EINVAL, NULL);
  sw_volume_opts o;
  memset(&o, 0, sizeof o);
  o.max_voxels = 1000;
  load_fail("phantom:16", &o, SW_ETOOBIG, "--max-voxels");
  sw_diag d;
  w = (sw_volume *)(uintptr_t)1;
  EXPECT_FAIL(sw_volume_phantom(&w, 0, &d), w, SW_EINVAL, &d, NULL);
}

/* ---- The real datasets ------------------------------------------------- */

static void
test_real_datasets(void **state)
{
  (void)state;
  static const struct {
    const char *name;
    size_t nx, ny, nz;
    sw_scalar_type type;
    double sx, sy, sz;
    double vmin, vmax;
  } sets[] = {
    {"cthead.nhdr", 256, 256, 113, SW_TYPE_INT16, 1, 1, 2, 0, 3272},
    {"brainsmall.nhdr", 128, 128, 84, SW_TYPE_UINT8, 1, 1, 1, 0, 202},
    {"headsq.nhdr", 64, 64, 93, SW_TYPE_INT16, 3.2, 3.2, 1.5, 0, 3926},
    {"engine.nhdr", 256, 256, 128, SW_TYPE_UINT8, 1, 1, 1, 0, 255},
    {"bonsai.nhdr", 256, 256, 256, SW_TYPE_UINT8, 1, 1, 1, 0, 255},
    {"lobster.nhdr", 301, 324, 56, SW_TYPE_UINT8, 1, 1, 1.4, 0, 255},
    {"BostonTeapot.nhdr", 256, 256, 178, SW_TYPE_UINT8, 1, 1, 1, 0, 255},
    {"neghip.nhdr", 64, 64, 64, SW_TYPE_UINT8, 1, 1, 1, 0, 255},
    {"fuel.nhdr", 64, 64, 64, SW_TYPE_UINT8, 1, 1, 1, 0, 255},
    {"hydrogenAtom.nhdr", 128, 128, 128, SW_TYPE_UINT8, 1, 1, 1, 0, 250},
    {"nucleon.nhdr", 41, 41, 41, SW_TYPE_UINT8, 1, 1, 1, 0, 249},
    {"marschnerlobb.nhdr", 41, 41, 41, SW_TYPE_UINT8, 1, 1, 1, 0, 255},
    {"silicium.nhdr", 98, 34, 34, SW_TYPE_UINT8, 1, 1, 1, 0, 255},
    {"shockwave.nhdr", 64, 64, 512, SW_TYPE_UINT8, 1, 1, 1, 0, 255},
    {"ironProt.nhdr", 68, 68, 68, SW_TYPE_UINT8, 1, 1, 1, 0, 255},
  };
  for (size_t i = 0; i < sizeof sets / sizeof sets[0]; i++) {
    const char *path = sw_test_data_path(sets[i].name);
    sw_volume *v = load_ok(path, NULL);
    if (v->dims[0] != sets[i].nx || v->dims[1] != sets[i].ny ||
        v->dims[2] != sets[i].nz || v->type != sets[i].type ||
        v->spacing[0] != sets[i].sx || v->spacing[1] != sets[i].sy ||
        v->spacing[2] != sets[i].sz || v->vmin != sets[i].vmin ||
        v->vmax != sets[i].vmax)
      fail_msg("%s: got %zux%zux%zu %s spacing %g %g %g range %g..%g",
               sets[i].name, v->dims[0], v->dims[1], v->dims[2],
               sw_scalar_name(v->type), v->spacing[0], v->spacing[1],
               v->spacing[2], v->vmin, v->vmax);
    sw_volume_free(v);
  }
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_scalar_types),
    cmocka_unit_test(test_create_free),
    cmocka_unit_test(test_update_range_float),
    cmocka_unit_test(test_load_dispatch),
    cmocka_unit_test(test_nrrd_attached_raw),
    cmocka_unit_test(test_nrrd_attached_gzip),
    cmocka_unit_test(test_nrrd_detached),
    cmocka_unit_test(test_nrrd_int16_big),
    cmocka_unit_test(test_nrrd_uint16_float),
    cmocka_unit_test(test_nrrd_type_synonyms),
    cmocka_unit_test(test_nrrd_space_directions),
    cmocka_unit_test(test_nrrd_header_errors),
    cmocka_unit_test(test_nrrd_data_errors),
    cmocka_unit_test(test_nrrd_skips),
    cmocka_unit_test(test_mha_local),
    cmocka_unit_test(test_mhd_detached_types),
    cmocka_unit_test(test_mha_compressed),
    cmocka_unit_test(test_mha_errors),
    cmocka_unit_test(test_raw),
    cmocka_unit_test(test_phantom),
    cmocka_unit_test(test_real_datasets),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
