/* reader.h: what the volume readers share (reader.c; not public).
 *
 * The readers parse their own headers, then hand the voxel payload to
 * sw__volume_load_payload, which checks the sizes against the limits, places
 * the file at the payload, streams it (raw bytes or a gzip/zlib stream
 * inflated straight into the volume), converts it to host byte order and
 * computes the value range.  Header lines are read with sw__read_line, which
 * caps their length.
 */
#ifndef SW_DATA_READER_H
#define SW_DATA_READER_H

#include <stdio.h>

#include "sw_volume.h"

/* Longest header line any reader accepts, terminator included. */
#define SW__LINE_MAX 8192

/* How the payload is stored in the file. */
typedef enum {
  SW__ENC_RAW = 0,
  SW__ENC_ZLIB    /* gzip or zlib stream, told apart by inflate itself */
} sw__encoding;

/* Everything sw__volume_load_payload needs to know about the voxels. */
typedef struct sw__payload {
  size_t dims[3];
  sw_scalar_type type;
  double spacing[3];
  int big_endian;        /* byte order of the file's samples */
  sw__encoding encoding;
  long long skip;        /* bytes before the payload; -1: payload ends the file
                            (raw only) */
} sw__payload;

/* Opens path for binary reading; SW_ENOTFOUND or SW_EIO naming the file and
 * `what` ("header", "data file") on failure. */
int sw__open(FILE **out, const char *path, const char *what, sw_diag *d);

/* Reads one line into buf (cap bytes), without its '\n' or a trailing '\r'.
 * Returns 1 for a line, 0 at end of file before any byte, SW_EPARSE for a
 * line longer than cap-1 or holding a NUL byte, SW_EIO on a read error.
 * *lineno is incremented for each line read; messages name path and line. */
int sw__read_line(FILE *f, char *buf, size_t cap, const char *path,
                  int *lineno, sw_diag *d);

/* The directory of base_path joined with rel (rel itself when it is absolute),
 * malloc'd into *out. */
int sw__path_beside(char **out, const char *base_path, const char *rel,
                    sw_diag *d);

/* Opens a detached data file named in a header: *data_path (caller frees)
 * is rel beside header_path, *f the open file.  A failure names the header,
 * the line and the field that named the file (the user edits the header). */
int sw__open_data_file(char **data_path, FILE **f, const char *header_path,
                       const char *rel, int line, const char *field, sw_diag *d);

/* Checks dims (each >= 1, product without overflow, within the voxel limit
 * of opts) and stores the voxel count and byte size.  `what` names the field
 * in messages, e.g. "sizes" or "DimSize", and line its header line (0 for
 * none). */
int sw__check_dims(size_t *nvoxels, size_t *nbytes, const size_t dims[3],
                   sw_scalar_type type, const sw_volume_opts *opts,
                   const char *path, int line, const char *what, sw_diag *d);

/* Reads the payload described by p from f, which is positioned at the start
 * of the region p->skip counts from, into a new volume stored in *out. */
int sw__volume_load_payload(sw_volume **out, FILE *f, const char *path,
                            const sw__payload *p, const sw_volume_opts *opts,
                            sw_diag *d);

/* Reverses the bytes of each of the n samples of `size` bytes at data. */
void sw__swap_bytes(void *data, size_t n, size_t size);
/* 1 when this host stores multi-byte integers most significant byte first. */
int sw__host_big_endian(void);

/* ASCII case-insensitive string equality. */
int sw__streq_nocase(const char *a, const char *b);
/* Trims leading and trailing blanks in place; returns the trimmed start. */
char *sw__trim(char *s);
/* Parses a decimal size (digits only, no sign) at *s, skipping blanks before
 * it, and advances *s.  Returns 0, SW_EPARSE (not a number) or SW_ERANGE. */
int sw__parse_size(const char **s, size_t *out);
/* The same for a signed decimal long long. */
int sw__parse_ll(const char **s, long long *out);
/* Parses a floating-point number (strtod syntax) at *s and advances *s. */
int sw__parse_double(const char **s, double *out);
/* 1 when only blanks remain at s. */
int sw__at_end(const char *s);

/* Parses the three positive sizes of a header field ("sizes", "DimSize")
 * from v into out; errors name path:ln and the field.  trailing_hint is
 * appended to the message for junk after the third size. */
int sw__parse_sizes3(size_t out[3], const char *v, const char *path, int ln,
                     const char *field, const char *trailing_hint, sw_diag *d);

/* Where a header said its payload lies, for sw__load_described. */
typedef struct sw__described {
  int dims_line;             /* the header line of the sizes, for messages */
  const char *dims_field;    /* its field name ("sizes", "DimSize") */
  const char *data_file;     /* a detached payload, relative to the header; NULL: attached */
  int data_line;
  const char *data_field;    /* "data file", "ElementDataFile" */
  /* Run on the payload's stream before it is read (NRRD's line skip,
   * MetaImage's compressed-size check); may be NULL. */
  int (*prep)(void *arg, FILE *in, const char *src, sw_diag *d);
  void *arg;
} sw__described;

/* The rest of every reader once its header is parsed: the sizes checked
 * against the limits, the detached data file opened (beside the header),
 * prep run, and the payload p streamed into *out.  f (the header's stream,
 * holding an attached payload) stays the caller's to close. */
int sw__load_described(sw_volume **out, FILE *f, const char *path, const sw__payload *p,
                       const sw__described *where, const sw_volume_opts *opts, sw_diag *d);

/* A header field seen on line ln: recorded in *line, or SW_EPARSE when it
 * was given before ("PATH:LN: field 'NAME' given twice (first on line N)"). */
int sw__field_once(int *line, int ln, const char *path, const char *name, sw_diag *d);

/* A required field: its slot in the reader's line table and its name. */
typedef struct sw__required {
  int field;
  const char *name;
} sw__required;

/* SW_EPARSE naming every required field whose line is 0 ("PATH: missing
 * required FORMAT field(s): a, b"), else 0. */
int sw__fields_required(const int *line, const sw__required *req, size_t n,
                        const char *path, const char *format, sw_diag *d);

#endif
