/* reader.c: what the volume readers share (reader.h): size and limit
 * checks, header line reading, and streaming the voxel payload (raw or
 * gzip/zlib) into a volume.
 *
 * Rules the readers follow, whatever the format:
 * - The payload must hold exactly nx*ny*nz samples: fewer is SW_ETRUNC, more
 *   (extra bytes in a raw file, or a compressed stream that inflates to more
 *   than that or is followed by more bytes) is SW_EPARSE ("oversized").
 * - nx*ny*nz may not exceed opts->max_voxels (SW_VOLUME_DEFAULT_MAX_VOXELS
 *   when 0); the message names the --max-voxels flag that raises it.
 * - A float32 volume holding NaN or an infinity is rejected (SW_ERANGE naming
 *   the first such voxel): the scene contract gives it no meaning.
 */
#include "reader.h"
#include "sw_file.h"

#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <zlib.h>

/* Size of the input buffer used while inflating. */
#define SW__ZCHUNK ((size_t)1 << 16)

/* ---- Small parsing helpers ---------------------------------------------- */

int
sw__streq_nocase(const char *a, const char *b)
{
  for (; *a != '\0' && *b != '\0'; a++, b++)
    if (tolower((unsigned char)*a) != tolower((unsigned char)*b))
      return 0;
  return *a == *b;
}

char *
sw__trim(char *s)
{
  while (*s == ' ' || *s == '\t')
    s++;
  size_t n = strlen(s);
  while (n > 0 && (s[n - 1] == ' ' || s[n - 1] == '\t' || s[n - 1] == '\r'))
    s[--n] = '\0';
  return s;
}

static const char *
sw__skip_blanks(const char *s)
{
  while (*s == ' ' || *s == '\t')
    s++;
  return s;
}

int
sw__at_end(const char *s)
{
  return *sw__skip_blanks(s) == '\0';
}

int
sw__parse_size(const char **s, size_t *out)
{
  const char *p = sw__skip_blanks(*s);
  size_t v = 0;
  if (!isdigit((unsigned char)*p))
    return SW_EPARSE;
  int over = 0;
  for (; isdigit((unsigned char)*p); p++) {
    size_t digit = (size_t)(*p - '0');
    if (v > (SIZE_MAX - digit) / 10)
      over = 1;
    else
      v = v * 10 + digit;
  }
  if (*p != '\0' && *p != ' ' && *p != '\t')
    return SW_EPARSE;
  *s = p;
  if (over)
    return SW_ERANGE;
  *out = v;
  return 0;
}

int
sw__parse_ll(const char **s, long long *out)
{
  const char *p = sw__skip_blanks(*s);
  char *end;
  if (*p != '-' && *p != '+' && !isdigit((unsigned char)*p))
    return SW_EPARSE;
  errno = 0;
  long long v = strtoll(p, &end, 10);
  if (end == p || (*end != '\0' && *end != ' ' && *end != '\t'))
    return SW_EPARSE;
  *s = end;
  if (errno == ERANGE)
    return SW_ERANGE;
  *out = v;
  return 0;
}

int
sw__parse_double(const char **s, double *out)
{
  const char *p = sw__skip_blanks(*s);
  char *end;
  if (*p == '\0')
    return SW_EPARSE;
  double v = strtod(p, &end);
  if (end == p)
    return SW_EPARSE;
  *s = end;
  *out = v;
  return 0;
}

/* ---- Files and lines ------------------------------------------------------ */

int
sw__open(FILE **out, const char *path, const char *what, sw_diag *d)
{
  /* Regular files only: a FIFO named as a header or data file would hang. */
  return sw_file_open_read(out, path, what, d);
}

int
sw__read_line(FILE *f, char *buf, size_t cap, const char *path, int *lineno,
              sw_diag *d)
{
  size_t n = 0;
  int c;
  int any = 0;
  while ((c = getc(f)) != EOF) {
    any = 1;
    if (c == '\n')
      break;
    if (c == '\0') {
      (*lineno)++;
      return sw_diag_set(d, SW_EPARSE, "%s:%d: NUL byte in header line",
                         path, *lineno);
    }
    if (n + 1 >= cap) {
      (*lineno)++;
      return sw_diag_set(d, SW_EPARSE,
                         "%s:%d: header line longer than %zu bytes", path,
                         *lineno, cap - 1);
    }
    buf[n++] = (char)c;
  }
  if (c == EOF && ferror(f))
    return sw_diag_set(d, SW_EIO, "%s: read error in header: %s", path,
                       strerror(errno));
  if (!any)
    return 0;
  if (n > 0 && buf[n - 1] == '\r')
    n--;
  buf[n] = '\0';
  (*lineno)++;
  return 1;
}

int
sw__path_beside(char **out, const char *base_path, const char *rel,
                sw_diag *d)
{
  size_t dir_len = 0;
  if (rel[0] != '/') {
    const char *slash = strrchr(base_path, '/');
    if (slash != NULL)
      dir_len = (size_t)(slash - base_path) + 1;
  }
  size_t rel_len = strlen(rel);
  char *p = malloc(dir_len + rel_len + 1);
  if (p == NULL)
    return sw_diag_set(d, SW_ENOMEM, "%s: out of memory", base_path);
  memcpy(p, base_path, dir_len);
  memcpy(p + dir_len, rel, rel_len + 1);
  *out = p;
  return 0;
}

/* ---- Sizes, limits and byte order ----------------------------------------- */

int
sw__check_dims(size_t *nvoxels, size_t *nbytes, const size_t dims[3],
               sw_scalar_type type, const sw_volume_opts *opts,
               const char *path, int line, const char *what, sw_diag *d)
{
  char where[32] = "";
  size_t n;
  if (line > 0)
    snprintf(where, sizeof where, ":%d", line);
  for (int a = 0; a < 3; a++)
    if (dims[a] == 0)
      return sw_diag_set(d, SW_EPARSE, "%s%s: %s: axis %d has size 0", path,
                         where, what, a);
  if (sw_size_mul(&n, dims[0], dims[1]) != 0 ||
      sw_size_mul(&n, n, dims[2]) != 0 ||
      sw_size_mul(nbytes, n, sw_scalar_size(type)) != 0)
    return sw_diag_set(d, SW_ETOOBIG,
                       "%s%s: %s: %zu x %zu x %zu voxels overflow the size "
                       "arithmetic", path, where, what, dims[0], dims[1],
                       dims[2]);
  uint64_t limit = (opts != NULL && opts->max_voxels != 0)
                       ? opts->max_voxels : SW_VOLUME_DEFAULT_MAX_VOXELS;
  if ((uint64_t)n > limit)
    return sw_diag_set(d, SW_ETOOBIG,
                       "%s%s: %s: %zu x %zu x %zu = %zu voxels exceeds the "
                       "limit of %llu voxels (raise it with --max-voxels)",
                       path, where, what, dims[0], dims[1], dims[2], n,
                       (unsigned long long)limit);
  *nvoxels = n;
  return 0;
}

int
sw__host_big_endian(void)
{
  const uint16_t one = 1;
  unsigned char b;
  memcpy(&b, &one, 1);
  return b == 0;
}

void
sw__swap_bytes(void *data, size_t n, size_t size)
{
  unsigned char *p = data;
  if (size == 2) {
    for (size_t i = 0; i < n; i++, p += 2) {
      unsigned char t = p[0];
      p[0] = p[1];
      p[1] = t;
    }
  } else if (size == 4) {
    for (size_t i = 0; i < n; i++, p += 4) {
      unsigned char t0 = p[0], t1 = p[1];
      p[0] = p[3];
      p[1] = p[2];
      p[2] = t1;
      p[3] = t0;
    }
  }
}

/* ---- Payload streaming ----------------------------------------------------- */

static int
sw__read_raw_payload(FILE *f, const char *path, unsigned char *dst,
                     size_t nbytes, int check_tail, sw_diag *d)
{
  size_t got = fread(dst, 1, nbytes, f);
  if (got < nbytes) {
    if (ferror(f))
      return sw_diag_set(d, SW_EIO, "%s: read error: %s", path,
                         strerror(errno));
    return sw_diag_set(d, SW_ETRUNC,
                       "%s: truncated data: %zu of the expected %zu bytes",
                       path, got, nbytes);
  }
  if (check_tail && getc(f) != EOF)
    return sw_diag_set(d, SW_EPARSE,
                       "%s: oversized data: more than the expected %zu bytes "
                       "(check the sizes and type)", path, nbytes);
  return 0;
}

/* Inflates the gzip or zlib stream at f's position into dst, which must be
 * filled exactly.  Concatenated gzip members are read as one stream, as
 * gzip(1) does. */
static int
sw__read_zlib_payload(FILE *f, const char *path, unsigned char *dst,
                      size_t nbytes, sw_diag *d)
{
  z_stream zs;
  memset(&zs, 0, sizeof zs);
  unsigned char *in = malloc(SW__ZCHUNK);
  if (in == NULL)
    return sw_diag_set(d, SW_ENOMEM, "%s: out of memory", path);
  if (inflateInit2(&zs, 15 + 32) != Z_OK) {
    free(in);
    return sw_diag_set(d, SW_ENOMEM, "%s: cannot initialise zlib", path);
  }
  size_t done = 0;
  int eof = 0, rc = 0, ended = 0;
  unsigned char probe;
  for (;;) {
    if (zs.avail_in == 0 && !eof) {
      size_t got = fread(in, 1, SW__ZCHUNK, f);
      if (got == 0) {
        if (ferror(f)) {
          rc = sw_diag_set(d, SW_EIO, "%s: read error: %s", path,
                           strerror(errno));
          break;
        }
        eof = 1;
      }
      zs.next_in = in;
      zs.avail_in = (uInt)got;
    }
    if (ended) {
      /* A stream ended with the volume full: anything that follows is more
       * data than the header describes. */
      if (zs.avail_in > 0) {
        rc = sw_diag_set(d, SW_EPARSE,
                         "%s: oversized data: bytes follow the compressed "
                         "stream after the expected %zu bytes", path, nbytes);
      }
      if (zs.avail_in > 0 || eof)
        break;
      continue;
    }
    /* Once the volume is full, inflate into a one-byte probe: any output
     * there means the stream is longer than expected. */
    int full = (done == nbytes);
    size_t want = nbytes - done;
    zs.next_out = full ? &probe : dst + done;
    zs.avail_out = full ? 1u : (uInt)(want > (1u << 30) ? (1u << 30) : want);
    uInt before = zs.avail_out;
    int zr = inflate(&zs, Z_NO_FLUSH);
    size_t produced = before - zs.avail_out;
    if (full && produced > 0) {
      rc = sw_diag_set(d, SW_EPARSE,
                       "%s: oversized data: the compressed stream holds more "
                       "than the expected %zu bytes (check the sizes and "
                       "type)", path, nbytes);
      break;
    }
    done += produced;
    if (zr == Z_STREAM_END) {
      if (done == nbytes) {
        ended = 1;
        continue;
      }
      /* Another gzip member may follow. */
      if (zs.avail_in == 0 && !eof) {
        size_t got = fread(in, 1, SW__ZCHUNK, f);
        if (got == 0 && ferror(f)) {
          rc = sw_diag_set(d, SW_EIO, "%s: read error: %s", path,
                           strerror(errno));
          break;
        }
        if (got == 0)
          eof = 1;
        zs.next_in = in;
        zs.avail_in = (uInt)got;
      }
      if (zs.avail_in == 0) {
        rc = sw_diag_set(d, SW_ETRUNC,
                         "%s: truncated data: the compressed stream holds %zu "
                         "of the expected %zu bytes", path, done, nbytes);
        break;
      }
      if (inflateReset(&zs) != Z_OK) {
        rc = sw_diag_set(d, SW_EPARSE, "%s: corrupt compressed data", path);
        break;
      }
      continue;
    }
    if (zr == Z_BUF_ERROR && zs.avail_in == 0 && eof) {
      if (done == nbytes)
        rc = sw_diag_set(d, SW_ETRUNC,
                         "%s: truncated data: the compressed stream lacks its "
                         "end (the file was cut short)", path);
      else
        rc = sw_diag_set(d, SW_ETRUNC,
                         "%s: truncated data: the compressed stream ends early "
                         "after %zu of the expected %zu bytes", path, done,
                         nbytes);
      break;
    }
    if (zr == Z_MEM_ERROR) {
      rc = sw_diag_set(d, SW_ENOMEM, "%s: out of memory in zlib", path);
      break;
    }
    if (zr != Z_OK && zr != Z_BUF_ERROR) {
      rc = sw_diag_set(d, SW_EPARSE, "%s: corrupt compressed data (zlib: %s)",
                       path, zs.msg != NULL ? zs.msg : "invalid stream");
      break;
    }
  }
  inflateEnd(&zs);
  free(in);
  return rc;
}

/* Moves f to the payload; for raw data in a regular file, also checks the
 * file holds exactly the payload, before anything is allocated. */
static int
sw__seek_payload(FILE *f, const char *path, const sw__payload *p,
                 size_t nbytes, sw_diag *d)
{
  struct stat st;
  int regular = fstat(fileno(f), &st) == 0 && S_ISREG(st.st_mode);
  if (p->skip == -1) {
    if (p->encoding != SW__ENC_RAW)
      return sw_diag_set(d, SW_EUNSUPPORTED,
                         "%s: a skip of -1 (data at the end of the file) "
                         "needs uncompressed data", path);
    if (!regular)
      return sw_diag_set(d, SW_EUNSUPPORTED,
                         "%s: a skip of -1 needs a regular file", path);
    if ((uintmax_t)st.st_size < (uintmax_t)nbytes)
      return sw_diag_set(d, SW_ETRUNC,
                         "%s: truncated data: the file has %jd bytes, fewer "
                         "than the expected %zu", path, (intmax_t)st.st_size,
                         nbytes);
    if (fseeko(f, st.st_size - (off_t)nbytes, SEEK_SET) != 0)
      return sw_diag_set(d, SW_EIO, "%s: cannot seek: %s", path,
                         strerror(errno));
    return 0;
  }
  if (p->skip < -1)
    return sw_diag_set(d, SW_EPARSE, "%s: negative byte skip %lld", path,
                       p->skip);
  if (p->skip > 0) {
    if (regular) {
      off_t pos = ftello(f);
      if (pos < 0 || (uintmax_t)(st.st_size - pos) < (uintmax_t)p->skip)
        return sw_diag_set(d, SW_ETRUNC,
                           "%s: truncated data: the file ends inside the %lld "
                           "bytes to skip", path, p->skip);
      if (fseeko(f, (off_t)p->skip, SEEK_CUR) != 0)
        return sw_diag_set(d, SW_EIO, "%s: cannot seek: %s", path,
                           strerror(errno));
    } else {
      for (long long i = 0; i < p->skip; i++)
        if (getc(f) == EOF)
          return sw_diag_set(d, SW_ETRUNC,
                             "%s: truncated data: the file ends inside the "
                             "%lld bytes to skip", path, p->skip);
    }
  }
  if (p->encoding == SW__ENC_RAW && regular) {
    off_t pos = ftello(f);
    if (pos >= 0) {
      uintmax_t left = (uintmax_t)(st.st_size - pos);
      if (left < (uintmax_t)nbytes)
        return sw_diag_set(d, SW_ETRUNC,
                           "%s: truncated data: %ju of the expected %zu bytes",
                           path, left, nbytes);
      if (left > (uintmax_t)nbytes)
        return sw_diag_set(d, SW_EPARSE,
                           "%s: oversized data: %ju bytes where %zu are "
                           "expected (check the sizes and type)", path, left,
                           nbytes);
    }
  }
  return 0;
}

int
sw__volume_load_payload(sw_volume **out, FILE *f, const char *path,
                        const sw__payload *p, const sw_volume_opts *opts,
                        sw_diag *d)
{
  size_t nvox, nbytes;
  sw_volume *v = NULL;
  *out = NULL;
  int rc = sw__check_dims(&nvox, &nbytes, p->dims, p->type, opts, path, 0,
                          "sizes", d);
  if (rc != 0)
    return rc;
  /* The readers check at the field's line; this covers every reader. */
  sw_diag sd;
  if (sw_spacing_check(p->spacing, &sd) != 0)
    return sw_diag_set(d, SW_ERANGE, "%s: %s", path, sd.msg);
  rc = sw__seek_payload(f, path, p, nbytes, d);
  if (rc != 0)
    return rc;
  rc = sw_volume_create(&v, p->dims[0], p->dims[1], p->dims[2], p->type, d);
  if (rc != 0)
    return rc;
  for (int a = 0; a < 3; a++)
    v->spacing[a] = p->spacing[a];
  if (p->encoding == SW__ENC_ZLIB)
    rc = sw__read_zlib_payload(f, path, v->data, nbytes, d);
  else
    rc = sw__read_raw_payload(f, path, v->data, nbytes, p->skip != -1, d);
  if (rc == 0) {
    size_t size = sw_scalar_size(p->type);
    if (size > 1 && (p->big_endian != 0) != sw__host_big_endian())
      sw__swap_bytes(v->data, v->nvoxels, size);
    rc = sw_volume_update_range_as(v, path, d);
  }
  if (rc != 0) {
    sw_volume_free(v);
    return rc;
  }
  *out = v;
  return 0;
}

int
sw__open_data_file(char **data_path, FILE **f, const char *header_path,
                   const char *rel, int line, const char *field, sw_diag *d)
{
  int rc = sw__path_beside(data_path, header_path, rel, d);
  if (rc != 0)
    return rc;
  rc = sw__open(f, *data_path, "data file", d);
  if (rc != 0 && d != NULL) {
    char msg[sizeof d->msg];
    memcpy(msg, d->msg, sizeof msg);
    sw_diag_set(d, rc, "%s:%d: %s: %s", header_path, line, field, msg);
  }
  return rc;
}

int
sw__parse_sizes3(size_t out[3], const char *v, const char *path, int ln,
                 const char *field, const char *trailing_hint, sw_diag *d)
{
  const char *s = v;
  for (int a = 0; a < 3; a++) {
    int rc = sw__parse_size(&s, &out[a]);
    if (rc == SW_ERANGE)
      return sw_diag_set(d, SW_ETOOBIG, "%s:%d: %s: '%s' has a size too large to represent",
                         path, ln, field, v);
    if (rc != 0)
      return sw_diag_set(d, SW_EPARSE, "%s:%d: %s: expected 3 positive integers, got '%s'",
                         path, ln, field, v);
    if (out[a] == 0)
      return sw_diag_set(d, SW_EPARSE, "%s:%d: %s: axis %d has size 0", path, ln, field, a);
  }
  if (!sw__at_end(s))
    return sw_diag_set(d, SW_EPARSE, "%s:%d: %s: expected 3 positive integers%s, got '%s'",
                       path, ln, field, trailing_hint, v);
  return 0;
}

int
sw__load_described(sw_volume **out, FILE *f, const char *path, const sw__payload *p,
                   const sw__described *where, const sw_volume_opts *opts, sw_diag *d)
{
  size_t nvox, nbytes;
  int rc = sw__check_dims(&nvox, &nbytes, p->dims, p->type, opts, path, where->dims_line,
                          where->dims_field, d);
  if (rc != 0)
    return rc;
  char *data_path = NULL;
  FILE *df = NULL, *in = f;
  const char *src = path;
  if (where->data_file != NULL) {
    rc = sw__open_data_file(&data_path, &df, path, where->data_file, where->data_line,
                            where->data_field, d);
    if (rc != 0) {
      free(data_path);   /* made even when the open failed */
      return rc;
    }
    src = data_path;
    in = df;
  }
  if (where->prep != NULL)
    rc = where->prep(where->arg, in, src, d);
  if (rc == 0)
    rc = sw__volume_load_payload(out, in, src, p, opts, d);
  if (df != NULL)
    fclose(df);
  free(data_path);
  return rc;
}

int
sw__field_once(int *line, int ln, const char *path, const char *name, sw_diag *d)
{
  if (*line != 0)
    return sw_diag_set(d, SW_EPARSE, "%s:%d: field '%s' given twice (first on line %d)",
                       path, ln, name, *line);
  *line = ln;
  return 0;
}

int
sw__fields_required(const int *line, const sw__required *req, size_t n, const char *path,
                    const char *format, sw_diag *d)
{
  char missing[128] = "";
  for (size_t i = 0; i < n; i++)
    if (line[req[i].field] == 0) {
      if (missing[0] != '\0')
        strcat(missing, ", ");
      strcat(missing, req[i].name);
    }
  if (missing[0] != '\0')
    return sw_diag_set(d, SW_EPARSE, "%s: missing required %s field(s): %s", path, format,
                       missing);
  return 0;
}
