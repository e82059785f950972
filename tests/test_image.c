/* test_image.c: image creation, the PNG writer (decoded back here with zlib:
 * chunks, CRCs, inflate, filters), PFM round trips and reader errors, and
 * SCENE.md's error metrics. */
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

#include "sw_image.h"
#include "sw_imagefile.h"
#include "sw_test.h"

#define assert_close(a, b, eps) check_close((a), (b), (eps), __FILE__, __LINE__)

static void
check_close(double a, double b, double eps, const char *file, int line)
{
  if (!(fabs(a - b) <= eps))
    fail_msg("%s:%d: %.17g != %.17g (tolerance %g)", file, line, a, b, eps);
}

static unsigned char *
read_file(const char *path, size_t *len)
{
  FILE *f = fopen(path, "rb");
  assert_non_null(f);
  assert_int_equal(fseek(f, 0, SEEK_END), 0);
  long n = ftell(f);
  assert_true(n >= 0);
  rewind(f);
  unsigned char *buf = malloc((size_t)n + 1);
  assert_non_null(buf);
  assert_int_equal(fread(buf, 1, (size_t)n, f), (size_t)n);
  fclose(f);
  *len = (size_t)n;
  return buf;
}

static sw_image *
make_image(int w, int h, int ch)
{
  sw_image *img = NULL;
  sw_diag d;
  assert_int_equal(sw_image_create(&img, w, h, ch, &d), 0);
  return img;
}

/* ---- create ------------------------------------------------------------ */

static void
test_create(void **state)
{
  (void)state;
  sw_image *img = NULL;
  sw_diag d;
  assert_int_equal(sw_image_create(&img, 3, 2, 3, &d), 0);
  assert_int_equal(img->width, 3);
  assert_int_equal(img->height, 2);
  assert_int_equal(img->channels, 3);
  for (int i = 0; i < 18; i++)
    assert_true(img->px[i] == 0.0f);
  sw_image_free(img);
  sw_image_free(NULL);

  static const int bad[][4] = {
    { 0, 1, 1, SW_EINVAL }, { 1, 0, 1, SW_EINVAL }, { -5, 1, 1, SW_EINVAL },
    { 1, 1, 2, SW_EINVAL }, { 1, 1, 0, SW_EINVAL }, { 1, 1, 4, SW_EINVAL },
    { 32769, 1, 1, SW_ETOOBIG }, { 1, 32769, 3, SW_ETOOBIG },
    { 1 << 30, 1 << 30, 3, SW_ETOOBIG },
  };
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    img = (sw_image *)&img;
    d.msg[0] = '\0';
    assert_int_equal(sw_image_create(&img, bad[i][0], bad[i][1], bad[i][2], &d),
                     bad[i][3]);
    assert_null(img);
    assert_true(d.msg[0] != '\0');
  }
  assert_int_equal(sw_image_create(&img, 32768, 1, 1, &d), 0);
  sw_image_free(img);
}

/* ---- PNG, decoded back ------------------------------------------------- */

typedef struct png_info {
  uint32_t width, height;
  int bits, color_type;
  int filters_seen;     /* bit t set when filter type t was used */
  int idat_chunks;
  unsigned char *data;  /* unfiltered rows, height * rowbytes */
  size_t rowbytes;
} png_info;

static uint32_t
get32(const unsigned char *p)
{
  return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3];
}

static int
paeth(int a, int b, int c)
{
  int p = a + b - c, pa = abs(p - a), pb = abs(p - b), pc = abs(p - c);
  if (pa <= pb && pa <= pc)
    return a;
  return pb <= pc ? b : c;
}

/* A strict decoder for what the writer may produce. */
static void
png_decode(const char *path, png_info *info)
{
  size_t len;
  unsigned char *buf = read_file(path, &len);
  static const unsigned char sig[8] = { 137, 'P', 'N', 'G', '\r', '\n', 26, '\n' };
  assert_true(len >= 8 && memcmp(buf, sig, 8) == 0);
  memset(info, 0, sizeof *info);
  unsigned char *z = NULL;
  size_t zlen = 0;
  size_t pos = 8;
  int nchunk = 0, seen_iend = 0;
  while (pos < len) {
    assert_false(seen_iend);
    assert_true(len - pos >= 12);
    uint32_t n = get32(buf + pos);
    assert_true(n <= len - pos - 12);
    const unsigned char *type = buf + pos + 4, *data = buf + pos + 8;
    uLong crc = crc32(crc32(0L, Z_NULL, 0), type, 4 + n);
    assert_int_equal(crc, get32(data + n));
    if (nchunk == 0) {
      assert_memory_equal(type, "IHDR", 4);
      assert_int_equal(n, 13);
      info->width = get32(data);
      info->height = get32(data + 4);
      info->bits = data[8];
      info->color_type = data[9];
      assert_int_equal(data[10], 0);
      assert_int_equal(data[11], 0);
      assert_int_equal(data[12], 0);
    } else if (memcmp(type, "IDAT", 4) == 0) {
      z = realloc(z, zlen + n + 1);
      assert_non_null(z);
      memcpy(z + zlen, data, n);
      zlen += n;
      info->idat_chunks++;
    } else {
      assert_memory_equal(type, "IEND", 4);
      assert_int_equal(n, 0);
      seen_iend = 1;
    }
    pos += 12 + n;
    nchunk++;
  }
  assert_true(seen_iend);
  assert_true(info->idat_chunks >= 1);

  size_t ch = info->color_type == 2 ? 3 : 1;
  size_t bpp = ch * (size_t)info->bits / 8;
  info->rowbytes = info->width * bpp;
  size_t rawlen = info->height * (info->rowbytes + 1);
  unsigned char *raw = malloc(rawlen + 1);
  assert_non_null(raw);
  uLongf got = rawlen + 1;   /* one spare byte: more data would show */
  assert_int_equal(uncompress(raw, &got, z, zlen), Z_OK);
  assert_int_equal(got, rawlen);

  info->data = calloc(info->height, info->rowbytes);
  assert_non_null(info->data);
  for (size_t y = 0; y < info->height; y++) {
    const unsigned char *in = raw + y * (info->rowbytes + 1);
    unsigned char *out = info->data + y * info->rowbytes;
    const unsigned char *up = y > 0 ? out - info->rowbytes : NULL;
    int t = in[0];
    assert_true(t <= 4);
    info->filters_seen |= 1 << t;
    for (size_t i = 0; i < info->rowbytes; i++) {
      int a = i >= bpp ? out[i - bpp] : 0;
      int b = up != NULL ? up[i] : 0;
      int c = up != NULL && i >= bpp ? up[i - bpp] : 0;
      int pred = t == 0 ? 0 : t == 1 ? a : t == 2 ? b : t == 3 ? (a + b) / 2
                                                            : paeth(a, b, c);
      out[i] = (unsigned char)(in[1 + i] + pred);
    }
  }
  free(raw);
  free(z);
  free(buf);
}

static unsigned
expect_q(float v, unsigned maxv)
{
  double x = isnan(v) ? 0.0 : v < 0 ? 0.0 : v > 1 ? 1.0 : v;
  return (unsigned)floor(x * maxv + 0.5);
}

/* Fills an image with a mix of smooth, noisy, out-of-range and NaN pixels. */
static void
fill_test_pattern(sw_image *img, unsigned seed)
{
  srand(seed);
  int w = img->width, h = img->height, ch = img->channels;
  for (int y = 0; y < h; y++)
    for (int x = 0; x < w; x++)
      for (int c = 0; c < ch; c++) {
        float v;
        if (y < h / 3)
          v = (float)(x + c) / (float)w;                    /* smooth */
        else if (y < 2 * h / 3)
          v = (float)rand() / (float)RAND_MAX;              /* noise */
        else
          v = (float)(y - x) / 20.0f;                       /* diagonal */
        img->px[((size_t)y * (size_t)w + (size_t)x) * (size_t)ch + (size_t)c] = v;
      }
  static const float special[] = { -1.0f, -0.0f, 0.0f, 0.5f, 1.0f, 2.0f, INFINITY,
                                   -INFINITY, NAN, 1.0f / 255.0f, 0.49f / 255.0f,
                                   0.999999f, 0.001953125f };
  for (size_t i = 0; i < sizeof special / sizeof special[0]; i++)
    img->px[i] = special[i];
}

static void
check_png(int w, int h, int ch, int bits)
{
  sw_image *img = make_image(w, h, ch);
  fill_test_pattern(img, (unsigned)(w * 31 + h + bits));
  const char *path = sw_test_tmp_path(".png");
  sw_diag d;
  if (sw_png_write(img, path, bits, &d) != 0)
    fail_msg("write_png: %s", d.msg);
  png_info info;
  png_decode(path, &info);
  assert_int_equal(info.width, (uint32_t)w);
  assert_int_equal(info.height, (uint32_t)h);
  assert_int_equal(info.bits, bits);
  assert_int_equal(info.color_type, ch == 3 ? 2 : 0);
  unsigned maxv = bits == 8 ? 255u : 65535u;
  size_t n = (size_t)w * (size_t)h * (size_t)ch;
  for (size_t i = 0; i < n; i++) {
    unsigned got = bits == 8 ? info.data[i]
                             : (unsigned)info.data[2 * i] << 8 | info.data[2 * i + 1];
    unsigned want = expect_q(img->px[i], maxv);
    if (got != want)
      fail_msg("%dx%dx%d/%d: sample %zu (%.9g): got %u want %u", w, h, ch, bits,
               i, (double)img->px[i], got, want);
  }
  /* The spot checks the pattern planted. */
  if (bits == 8) {
    assert_int_equal(info.data[0], 0);     /* -1 */
    assert_int_equal(info.data[3], 128);   /* 0.5 */
    assert_int_equal(info.data[5], 255);   /* 2 */
    assert_int_equal(info.data[8], 0);     /* NaN */
    assert_int_equal(info.data[9], 1);     /* 1/255 */
    assert_int_equal(info.data[10], 0);    /* 0.49/255 */
  }
  if (w * h >= 100 * 100)
    assert_true((info.filters_seen & (info.filters_seen - 1)) != 0);   /* >= 2 kinds */
  free(info.data);
  sw_image_free(img);
  assert_int_equal(remove(path), 0);
}

static void
test_png_gray8(void **state)
{
  (void)state;
  check_png(1, 13, 1, 8);
  check_png(13, 1, 1, 8);
  check_png(17, 9, 1, 8);
  check_png(301, 207, 1, 8);
}

static void
test_png_rgb8(void **state)
{
  (void)state;
  check_png(5, 3, 3, 8);
  check_png(256, 300, 3, 8);   /* several IDAT chunks */
}

static void
test_png_gray16(void **state)
{
  (void)state;
  check_png(13, 1, 1, 16);
  check_png(7, 5, 1, 16);
  check_png(200, 150, 1, 16);
}

static void
test_png_multi_idat(void **state)
{
  (void)state;
  /* Noise does not compress: 400x400 RGB is ~480 KB, so many 64 KiB IDATs. */
  sw_image *img = make_image(400, 400, 3);
  srand(3);
  for (size_t i = 0; i < 400 * 400 * 3; i++)
    img->px[i] = (float)rand() / (float)RAND_MAX;
  const char *path = sw_test_tmp_path(".png");
  sw_diag d;
  assert_int_equal(sw_png_write(img, path, 8, &d), 0);
  png_info info;
  png_decode(path, &info);
  assert_true(info.idat_chunks >= 7);
  for (size_t i = 0; i < 400 * 400 * 3; i++)
    assert_int_equal(info.data[i], expect_q(img->px[i], 255));
  free(info.data);
  sw_image_free(img);
  assert_int_equal(remove(path), 0);
}

static void
test_png_errors(void **state)
{
  (void)state;
  sw_image *img = make_image(4, 4, 3);
  sw_diag d;
  const char *path = sw_test_tmp_path(".png");
  assert_int_equal(sw_png_write(img, path, 16, &d), SW_EUNSUPPORTED);
  assert_int_equal(sw_png_write(img, path, 12, &d), SW_EINVAL);
  assert_non_null(strstr(d.msg, path));
  assert_int_equal(sw_png_write(NULL, path, 8, &d), SW_EINVAL);
  assert_int_equal(sw_png_write(img, "/nonexistent-dir/x.png", 8, &d), SW_EIO);
  assert_non_null(strstr(d.msg, "/nonexistent-dir/x.png"));
  sw_image_free(img);
}

/* ---- write by extension ------------------------------------------------ */

static void
test_write_ext(void **state)
{
  (void)state;
  sw_image *img = make_image(2, 2, 1);
  sw_diag d;
  size_t len;
  unsigned char *buf;

  const char *png = sw_test_tmp_path(".PNG");
  assert_int_equal(sw_imagefile_write(img, png, 8, &d), 0);
  buf = read_file(png, &len);
  assert_true(len > 8 && buf[1] == 'P' && buf[2] == 'N' && buf[3] == 'G');
  free(buf);
  png_info info;
  png_decode(png, &info);
  assert_int_equal(info.bits, 8);
  free(info.data);
  assert_int_equal(remove(png), 0);

  const char *pfm = sw_test_tmp_path(".pfm");
  assert_int_equal(sw_imagefile_write(img, pfm, 8, &d), 0);
  buf = read_file(pfm, &len);
  assert_true(len > 2 && buf[0] == 'P' && buf[1] == 'f');
  free(buf);
  assert_int_equal(remove(pfm), 0);

  assert_int_equal(sw_imagefile_write(img, "/tmp/x.jpg", 8, &d), SW_EINVAL);
  assert_non_null(strstr(d.msg, "/tmp/x.jpg"));
  assert_int_equal(sw_imagefile_write(img, ".png", 8, &d), SW_EINVAL);
  sw_image_free(img);
}

/* ---- PFM --------------------------------------------------------------- */

static void
check_pfm_roundtrip(int w, int h, int ch)
{
  sw_image *img = make_image(w, h, ch);
  size_t n = (size_t)w * (size_t)h * (size_t)ch;
  srand((unsigned)n);
  for (size_t i = 0; i < n; i++)
    img->px[i] = (float)rand() / (float)RAND_MAX * 3.0f - 1.0f;
  img->px[0] = 1e-40f;    /* subnormal */
  img->px[n - 1] = -0.0f;
  const char *path = sw_test_tmp_path(".pfm");
  sw_diag d;
  assert_int_equal(sw_pfm_write(img, path, &d), 0);

  /* The file itself: header, then the bottom row first, little-endian. */
  size_t len;
  unsigned char *buf = read_file(path, &len);
  char hdr[64];
  int hl = snprintf(hdr, sizeof hdr, "%s\n%d %d\n-1.0\n", ch == 1 ? "Pf" : "PF", w, h);
  assert_int_equal(len, (size_t)hl + n * 4);
  assert_memory_equal(buf, hdr, (size_t)hl);
  const float *bl = img->px + (size_t)(h - 1) * (size_t)w * (size_t)ch;
  uint32_t u;
  memcpy(&u, bl, 4);
  const unsigned char *p = buf + hl;
  assert_int_equal((uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 |
                   (uint32_t)p[3] << 24, u);
  free(buf);

  sw_image *back = NULL;
  assert_int_equal(sw_pfm_read(&back, path, &d), 0);
  assert_int_equal(back->width, w);
  assert_int_equal(back->height, h);
  assert_int_equal(back->channels, ch);
  assert_memory_equal(back->px, img->px, n * sizeof(float));   /* bit exact */
  sw_image_free(back);
  sw_image_free(img);
  assert_int_equal(remove(path), 0);
}

static void
test_pfm_roundtrip(void **state)
{
  (void)state;
  check_pfm_roundtrip(1, 1, 1);
  check_pfm_roundtrip(7, 5, 1);
  check_pfm_roundtrip(5, 7, 3);
  check_pfm_roundtrip(64, 48, 3);
}

static void
put_be(unsigned char *p, float v)
{
  uint32_t u;
  memcpy(&u, &v, 4);
  p[0] = (unsigned char)(u >> 24);
  p[1] = (unsigned char)(u >> 16);
  p[2] = (unsigned char)(u >> 8);
  p[3] = (unsigned char)u;
}

static void
test_pfm_big_endian(void **state)
{
  (void)state;
  /* Another writer's style: big-endian, scale 1.0, other whitespace. */
  static const char hdr[] = "PF\n2   2\r\n1.0\n";
  unsigned char buf[sizeof hdr - 1 + 2 * 2 * 3 * 4];
  memcpy(buf, hdr, sizeof hdr - 1);
  for (int i = 0; i < 12; i++)
    put_be(buf + sizeof hdr - 1 + 4 * i, (float)i * 0.125f);
  const char *path = sw_test_tmp_path(".pfm");
  sw_test_write_file(path, buf, sizeof buf);
  sw_image *img = NULL;
  sw_diag d;
  if (sw_pfm_read(&img, path, &d) != 0)
    fail_msg("%s", d.msg);
  assert_int_equal(img->channels, 3);
  /* File rows are bottom first: file values 0..5 are image row 1. */
  for (int i = 0; i < 6; i++) {
    assert_true(img->px[6 + i] == (float)i * 0.125f);
    assert_true(img->px[i] == (float)(6 + i) * 0.125f);
  }
  sw_image_free(img);
  assert_int_equal(remove(path), 0);
}

typedef struct pfm_bad {
  const char *hdr;
  size_t data_bytes;   /* zero bytes appended after the header */
  int err;
  const char *what;
} pfm_bad;

static void
test_pfm_errors(void **state)
{
  (void)state;
  static const pfm_bad cases[] = {
    { "", 0, SW_EPARSE, "not a PFM" },
    { "P6\n2 2\n255\n", 12, SW_EPARSE, "not a PFM" },
    { "Pfx\n2 2\n-1\n", 16, SW_EPARSE, "not a PFM" },
    { "pf\n2 2\n-1\n", 16, SW_EPARSE, "not a PFM" },
    { "Pf\n0 2\n-1\n", 0, SW_EPARSE, "width is 0" },
    { "Pf\n2 0\n-1\n", 0, SW_EPARSE, "height is 0" },
    { "Pf\n-2 2\n-1\n", 16, SW_EPARSE, "width" },
    { "Pf\n2x 2\n-1\n", 16, SW_EPARSE, "width" },
    { "Pf\n2 2.0\n-1\n", 16, SW_EPARSE, "height" },
    { "Pf\n40000 2\n-1\n", 0, SW_ETOOBIG, "width 40000" },
    { "Pf\n2 9999999999\n-1\n", 0, SW_EPARSE, "height" },
    { "Pf\n2 2\nabc\n", 16, SW_EPARSE, "scale" },
    { "Pf\n2 2\n0\n", 16, SW_EPARSE, "scale" },
    { "Pf\n2 2\nnan\n", 16, SW_EPARSE, "scale" },
    { "Pf\n2 2\n-1x\n", 16, SW_EPARSE, "scale" },
    { "Pf\n2", 0, SW_ETRUNC, "before the height" },
    { "Pf\n", 0, SW_ETRUNC, "before the width" },
    { "Pf\n2 2\n-1", 0, SW_ETRUNC, "before the data" },
    { "Pf\n2 2\n-1\n", 15, SW_ETRUNC, "truncated" },
    { "PF\n2 2\n-1\n", 16, SW_ETRUNC, "truncated" },
    { "Pf\n2 2\n-1\n", 0, SW_ETRUNC, "truncated" },
    { "Pf\n2 2\n-1\n", 17, SW_EPARSE, "after the 16 data bytes" },
    { "Pf\n32768 32768\n-1\n", 4, SW_ETRUNC, "truncated" },
  };
  const char *path = sw_test_tmp_path(".pfm");
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    size_t hl = strlen(cases[i].hdr), len = hl + cases[i].data_bytes;
    unsigned char *buf = calloc(1, len + 1);
    assert_non_null(buf);
    memcpy(buf, cases[i].hdr, hl);
    sw_test_write_file(path, buf, len);
    free(buf);
    sw_image *img = (sw_image *)&img;
    sw_diag d = { "" };
    int err = sw_pfm_read(&img, path, &d);
    if (err != cases[i].err || strstr(d.msg, cases[i].what) == NULL ||
        strncmp(d.msg, path, strlen(path)) != 0)
      fail_msg("case %zu: got %d '%s', want %d '...%s'", i, err, d.msg,
               cases[i].err, cases[i].what);
    assert_null(img);
  }

  /* A non-finite pixel. */
  static const char hdr[] = "Pf\n2 1\n-1\n";
  unsigned char buf[sizeof hdr - 1 + 8];
  memcpy(buf, hdr, sizeof hdr - 1);
  float v[2] = { 0.5f, NAN };
  memcpy(buf + sizeof hdr - 1, v, 8);   /* little-endian host assumed here */
  sw_test_write_file(path, buf, sizeof buf);
  sw_image *img = NULL;
  sw_diag d;
  assert_int_equal(sw_pfm_read(&img, path, &d), SW_ERANGE);
  assert_non_null(strstr(d.msg, "(1, 0)"));
  assert_null(img);
  assert_int_equal(remove(path), 0);

  assert_int_equal(sw_pfm_read(&img, path, &d), SW_ENOTFOUND);
  assert_non_null(strstr(d.msg, path));
  assert_int_equal(sw_pfm_read(&img, "/", &d), SW_EIO);   /* not a regular file */
  assert_non_null(strstr(d.msg, "is a directory"));
  img = make_image(1, 1, 1);
  assert_int_equal(sw_pfm_write(img, "/nonexistent-dir/x.pfm", &d), SW_EIO);
  assert_non_null(strstr(d.msg, "/nonexistent-dir/x.pfm"));
  sw_image_free(img);
}

/* ---- metrics ----------------------------------------------------------- */

static void
test_compare(void **state)
{
  (void)state;
  sw_image_error e;
  sw_diag d;
  sw_image *a = make_image(8, 6, 1), *b = make_image(8, 6, 1);
  for (size_t i = 0; i < 48; i++) {
    a->px[i] = (float)i / 100.0f;
    b->px[i] = a->px[i];
  }
  assert_int_equal(sw_image_compare(a, b, &e, &d), 0);
  assert_true(e.rmse == 0.0 && e.maxdiff == 0.0);
  assert_true(isinf(e.psnr) && e.psnr > 0);

  /* A constant offset of 0.1: RMSE 0.1, PSNR 20 dB, largest difference 0.1. */
  for (size_t i = 0; i < 48; i++)
    b->px[i] = 0.25f;
  for (size_t i = 0; i < 48; i++)
    a->px[i] = 0.35f;
  assert_int_equal(sw_image_compare(a, b, &e, &d), 0);
  assert_close(e.rmse, 0.1, 1e-7);
  assert_close(e.psnr, 20.0, 1e-5);
  assert_close(e.maxdiff, 0.1, 1e-7);

  /* Half the pixels off by 0.2: RMSE sqrt(0.02), largest 0.2. */
  for (size_t i = 0; i < 48; i++)
    a->px[i] = i % 2 ? 0.45f : 0.25f;
  assert_int_equal(sw_image_compare(a, b, &e, &d), 0);
  assert_close(e.rmse, sqrt(0.02), 1e-7);
  assert_close(e.psnr, 20.0 * log10(1.0 / sqrt(0.02)), 1e-5);
  assert_close(e.maxdiff, 0.2, 1e-7);
  /* Symmetric. */
  sw_image_error e2;
  assert_int_equal(sw_image_compare(b, a, &e2, &d), 0);
  assert_true(e2.rmse == e.rmse && e2.maxdiff == e.maxdiff);

  /* Luminance: pure red, green, blue against black gray. */
  sw_image *c = make_image(8, 6, 3);
  static const double w[3] = { 0.2126, 0.7152, 0.0722 };
  for (int k = 0; k < 3; k++) {
    for (size_t i = 0; i < 48; i++) {
      b->px[i] = 0.0f;
      for (int j = 0; j < 3; j++)
        c->px[3 * i + (size_t)j] = j == k ? 1.0f : 0.0f;
    }
    assert_int_equal(sw_image_compare(c, b, &e, &d), 0);
    assert_close(e.rmse, w[k], 1e-12);
    assert_close(e.maxdiff, w[k], 1e-12);
    /* A gray image compares by its value: equal luminance, no error. */
    for (size_t i = 0; i < 48; i++)
      b->px[i] = (float)w[k];
    assert_int_equal(sw_image_compare(b, c, &e, &d), 0);
    assert_close(e.rmse, 0.0, 1e-7);
  }
  /* Colour against colour goes through luminance too: a hue change that
   * keeps luminance is no error. */
  sw_image *c2 = make_image(8, 6, 3);
  for (size_t i = 0; i < 48; i++) {
    c->px[3 * i] = 0.0f;
    c->px[3 * i + 1] = 0.5f;
    c->px[3 * i + 2] = 0.0f;
    c2->px[3 * i] = (float)(0.5 * 0.7152 / 0.2126 / 2);
    c2->px[3 * i + 1] = 0.25f;
    c2->px[3 * i + 2] = 0.0f;
  }
  assert_int_equal(sw_image_compare(c, c2, &e, &d), 0);
  assert_close(e.rmse, 0.0, 1e-7);

  /* Size mismatch. */
  sw_image *small = make_image(6, 8, 1);
  assert_int_equal(sw_image_compare(a, small, &e, &d), SW_EINVAL);
  assert_non_null(strstr(d.msg, "8x6"));
  assert_non_null(strstr(d.msg, "6x8"));
  assert_int_equal(sw_image_compare(a, NULL, &e, &d), SW_EINVAL);

  /* A NaN pixel is not hidden. */
  b->px[5] = NAN;
  assert_int_equal(sw_image_compare(a, b, &e, &d), 0);
  assert_true(isnan(e.rmse) && isnan(e.maxdiff));

  sw_image_free(a);
  sw_image_free(b);
  sw_image_free(c);
  sw_image_free(c2);
  sw_image_free(small);
}

int
main(void)
{
  const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_create),
    cmocka_unit_test(test_png_gray8),
    cmocka_unit_test(test_png_rgb8),
    cmocka_unit_test(test_png_gray16),
    cmocka_unit_test(test_png_multi_idat),
    cmocka_unit_test(test_png_errors),
    cmocka_unit_test(test_write_ext),
    cmocka_unit_test(test_pfm_roundtrip),
    cmocka_unit_test(test_pfm_big_endian),
    cmocka_unit_test(test_pfm_errors),
    cmocka_unit_test(test_compare),
  };
  return cmocka_run_group_tests_name("image", tests, NULL, NULL);
}
