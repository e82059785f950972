/* pfm.c: Portable FloatMap files, the float images SCENE.md exchanges.
 *
 * "Pf" is one channel, "PF" three; the header is magic, width, height and a
 * scale whose sign gives the byte order (negative: little-endian), each
 * followed by whitespace, the last by exactly one byte.  Rows are stored
 * bottom to top.  We write little-endian; we read either order, check every
 * header field before touching the data, and insist on the exact data length.
 */
#include "sw_file.h"
#include "sw_pfm.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define SW__PFM_MAX_SIDE 32768
#define SW__PFM_MAX_TOKEN 64

static uint32_t
sw__float_bits(float v)
{
  uint32_t u;
  memcpy(&u, &v, 4);
  return u;
}

static float
sw__bits_float(uint32_t u)
{
  float v;
  memcpy(&v, &u, 4);
  return v;
}

int
sw_pfm_write(const sw_image *img, const char *path, sw_diag *diag)
{
  if (img == NULL || path == NULL || img->px == NULL)
    return sw_diag_set(diag, SW_EINVAL, "sw_pfm_write: NULL argument");
  if (img->width < 1 || img->height < 1 ||
      (img->channels != 1 && img->channels != 3))
    return sw_diag_set(diag, SW_EINVAL, "%s: bad image %dx%d with %d channels",
                       path, img->width, img->height, img->channels);
  size_t w = (size_t)img->width, h = (size_t)img->height;
  size_t rowvals = w * (size_t)img->channels;
  unsigned char *row = malloc(rowvals * 4);
  if (row == NULL)
    return sw_diag_set(diag, SW_ENOMEM, "%s: out of memory", path);
  FILE *f = fopen(path, "wb");
  if (f == NULL) {
    int e = errno;
    free(row);
    return sw_diag_set(diag, SW_EIO, "%s: cannot create: %s", path, strerror(e));
  }
  int ok = fprintf(f, "%s\n%d %d\n-1.0\n", img->channels == 1 ? "Pf" : "PF",
                   img->width, img->height) > 0;
  for (size_t y = 0; ok && y < h; y++) {
    const float *src = img->px + (h - 1 - y) * rowvals;
    for (size_t i = 0; i < rowvals; i++) {
      uint32_t u = sw__float_bits(src[i]);
      row[4 * i] = (unsigned char)u;
      row[4 * i + 1] = (unsigned char)(u >> 8);
      row[4 * i + 2] = (unsigned char)(u >> 16);
      row[4 * i + 3] = (unsigned char)(u >> 24);
    }
    ok = fwrite(row, 4, rowvals, f) == rowvals;
  }
  int e = errno;
  if (fclose(f) != 0 && ok) {
    ok = 0;
    e = errno;
  }
  free(row);
  if (!ok) {
    remove(path);
    return sw_diag_set(diag, SW_EIO, "%s: write error: %s", path, strerror(e));
  }
  return 0;
}

/* Reads one whitespace-separated header field into buf (skipping whitespace
 * before it when skip_ws) and stores the byte that ended it, one whitespace
 * byte or EOF, in *term.  SW_ETRUNC when the field is empty, SW_EPARSE when
 * it is longer than any real header field. */
static int
sw__pfm_token(FILE *f, char *buf, int *term, int skip_ws)
{
  int c = getc(f);
  if (skip_ws)
    while (c == ' ' || c == '\t' || c == '\r' || c == '\n')
      c = getc(f);
  size_t n = 0;
  while (c != EOF && c != ' ' && c != '\t' && c != '\r' && c != '\n') {
    if (n == SW__PFM_MAX_TOKEN)
      return SW_EPARSE;
    buf[n++] = (char)c;
    c = getc(f);
  }
  buf[n] = '\0';
  *term = c;
  return n == 0 ? SW_ETRUNC : 0;
}

/* A side length: 1 to 9 decimal digits, no sign. */
static int
sw__pfm_side(const char *s, long *out)
{
  size_t n = strlen(s);
  if (n == 0 || n > 9)
    return 0;
  long v = 0;
  for (size_t i = 0; i < n; i++) {
    if (s[i] < '0' || s[i] > '9')
      return 0;
    v = v * 10 + (s[i] - '0');
  }
  *out = v;
  return 1;
}

int
sw_pfm_read(sw_image **out, const char *path, sw_diag *diag)
{
  if (out == NULL || path == NULL)
    return sw_diag_set(diag, SW_EINVAL, "sw_pfm_read: NULL argument");
  *out = NULL;
  FILE *f;
  int oerr = sw_file_open_read(&f, path, NULL, diag);
  if (oerr != 0)
    return oerr;
  sw_image *img = NULL;
  unsigned char *row = NULL;
  char tok[SW__PFM_MAX_TOKEN + 1];
  int term, err, channels;
  long w = 0, h = 0;

  /* Magic. */
  err = sw__pfm_token(f, tok, &term, 0);
  if (err == 0 && strcmp(tok, "Pf") == 0)
    channels = 1;
  else if (err == 0 && strcmp(tok, "PF") == 0)
    channels = 3;
  else {
    err = sw_diag_set(diag, SW_EPARSE,
                      "%s: not a PFM file (it must start with \"Pf\" or \"PF\")",
                      path);
    goto done;
  }
  /* Width and height. */
  static const char *const side_name[2] = { "width", "height" };
  long *side[2] = { &w, &h };
  for (int s = 0; s < 2; s++) {
    err = sw__pfm_token(f, tok, &term, 1);
    if (err == SW_ETRUNC) {
      err = sw_diag_set(diag, SW_ETRUNC, "%s: PFM header ends before the %s",
                        path, side_name[s]);
      goto done;
    }
    if (err < 0 || !sw__pfm_side(tok, side[s])) {
      err = sw_diag_set(diag, SW_EPARSE, "%s: PFM %s '%.*s' is not a number",
                        path, side_name[s], 20, tok);
      goto done;
    }
    if (*side[s] < 1) {
      err = sw_diag_set(diag, SW_EPARSE, "%s: PFM %s is 0", path, side_name[s]);
      goto done;
    }
    if (*side[s] > SW__PFM_MAX_SIDE) {
      err = sw_diag_set(diag, SW_ETOOBIG, "%s: PFM %s %ld exceeds %d", path,
                        side_name[s], *side[s], SW__PFM_MAX_SIDE);
      goto done;
    }
  }
  /* Scale: its sign is the byte order; it must be followed by exactly one
   * whitespace byte, after which the data begins. */
  err = sw__pfm_token(f, tok, &term, 1);
  if (err == SW_ETRUNC || (err == 0 && term == EOF)) {
    err = sw_diag_set(diag, SW_ETRUNC, "%s: PFM header ends before the data",
                      path);
    goto done;
  }
  char *stop = NULL;
  double scale = err == 0 ? strtod(tok, &stop) : 0.0;
  if (err < 0 || stop == tok || *stop != '\0' || !isfinite(scale) ||
      scale == 0.0) {
    err = sw_diag_set(diag, SW_EPARSE,
                      "%s: PFM scale '%.*s' is not a finite non-zero number",
                      path, 20, tok);
    goto done;
  }
  int big_endian = scale > 0.0;

  /* Sizes checked, now the data: exactly w*h*channels floats. */
  size_t rowvals = (size_t)w * (size_t)channels, need;
  if (sw_size_mul(&need, rowvals * 4, (size_t)h) < 0) {
    err = sw_diag_set(diag, SW_ETOOBIG, "%s: PFM size overflows", path);
    goto done;
  }
  struct stat st;
  long here = ftell(f);
  if (fstat(fileno(f), &st) == 0 && S_ISREG(st.st_mode) && here >= 0) {
    /* A regular file's length is known: refuse a short one before
     * allocating what its header claims. */
    uint64_t have = (uint64_t)st.st_size - (uint64_t)here;
    if ((uint64_t)st.st_size < (uint64_t)here || have < need) {
      err = sw_diag_set(diag, SW_ETRUNC,
                        "%s: truncated: %ldx%ld %s needs %zu data bytes, the "
                        "file has %llu", path, w, h,
                        channels == 1 ? "Pf" : "PF", need,
                        (unsigned long long)((uint64_t)st.st_size < (uint64_t)here
                                             ? 0 : have));
      goto done;
    }
  }
  err = sw_image_create(&img, (int)w, (int)h, channels, diag);
  if (err < 0)
    goto done;
  row = malloc(rowvals * 4);
  if (row == NULL) {
    err = sw_diag_set(diag, SW_ENOMEM, "%s: out of memory", path);
    goto done;
  }
  for (long y = 0; y < h; y++) {
    size_t got = fread(row, 1, rowvals * 4, f);
    if (got != rowvals * 4) {
      err = sw_diag_set(diag, ferror(f) ? SW_EIO : SW_ETRUNC,
                        "%s: truncated: %zu data bytes of %zu", path,
                        (size_t)y * rowvals * 4 + got, need);
      goto done;
    }
    float *dst = img->px + (size_t)(h - 1 - y) * rowvals;
    for (size_t i = 0; i < rowvals; i++) {
      const unsigned char *b = row + 4 * i;
      uint32_t u = big_endian
          ? (uint32_t)b[0] << 24 | (uint32_t)b[1] << 16 | (uint32_t)b[2] << 8 | b[3]
          : (uint32_t)b[3] << 24 | (uint32_t)b[2] << 16 | (uint32_t)b[1] << 8 | b[0];
      dst[i] = sw__bits_float(u);
      if (!isfinite(dst[i])) {
        err = sw_diag_set(diag, SW_ERANGE,
                          "%s: pixel (%zu, %ld) channel %zu is not finite",
                          path, i / (size_t)channels, h - 1 - y,
                          i % (size_t)channels);
        goto done;
      }
    }
  }
  if (getc(f) != EOF) {
    err = sw_diag_set(diag, SW_EPARSE, "%s: bytes after the %zu data bytes",
                      path, need);
    goto done;
  }
  *out = img;
  img = NULL;
  err = 0;
done:
  free(row);
  sw_image_free(img);
  fclose(f);
  return err;
}
