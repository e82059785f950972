/* rawvol.c: headerless raw volumes, described entirely by sw_volume_opts.
 *
 * The file holds exactly nx*ny*nz samples of opts->raw_type in the byte
 * order opts->raw_big_endian says, nothing before or after them; a file that
 * starts with the gzip magic (1f 8b) is inflated first, with the same rule
 * applied to the decompressed bytes.
 */
#include <math.h>
#include <stdlib.h>

#include "reader.h"

int
sw_volume_read_raw(sw_volume **out, const char *path,
                   const sw_volume_opts *opts, sw_diag *diag)
{
  *out = NULL;
  if (opts == NULL || opts->raw_dims[0] == 0)
    return sw_diag_set(diag, SW_EINVAL,
                       "%s: raw input needs its dimensions (--dims)", path);
  if (sw_scalar_size(opts->raw_type) == 0)
    return sw_diag_set(diag, SW_EINVAL,
                       "%s: raw input needs its scalar type (--type uint8, "
                       "int16, uint16 or float32)", path);
  sw__payload p;
  int rc0;
  for (int a = 0; a < 3; a++) {
    p.dims[a] = opts->raw_dims[a];
    if (p.dims[a] == 0)
      return sw_diag_set(diag, SW_EINVAL,
                         "%s: raw dimensions %zux%zux%zu must all be >= 1",
                         path, opts->raw_dims[0], opts->raw_dims[1],
                         opts->raw_dims[2]);
    double s = opts->raw_spacing[a];
    if (s == 0.0)
      s = 1.0;
    if (!(s > 0.0) || !isfinite(s))
      return sw_diag_set(diag, SW_EINVAL,
                         "%s: raw spacing %g of axis %d must be finite and > 0",
                         path, opts->raw_spacing[a], a);
    p.spacing[a] = s;
  }
  sw_diag sd;
  if ((rc0 = sw_spacing_check(p.spacing, &sd)) != 0)
    return sw_diag_set(diag, rc0, "%s: --spacing: %s", path, sd.msg);
  p.type = opts->raw_type;
  p.big_endian = opts->raw_big_endian != 0;
  p.skip = 0;

  size_t nvox, nbytes;
  int rc = sw__check_dims(&nvox, &nbytes, p.dims, p.type, opts, path, 0,
                          "--dims", diag);
  if (rc != 0)
    return rc;
  FILE *f;
  rc = sw__open(&f, path, "raw volume", diag);
  if (rc != 0)
    return rc;
  int c0 = getc(f), c1 = getc(f);
  p.encoding = (c0 == 0x1f && c1 == 0x8b) ? SW__ENC_ZLIB : SW__ENC_RAW;
  if (fseek(f, 0, SEEK_SET) != 0) {
    fclose(f);
    return sw_diag_set(diag, SW_EIO, "%s: cannot rewind", path);
  }
  rc = sw__volume_load_payload(out, f, path, &p, opts, diag);
  fclose(f);
  return rc;
}
