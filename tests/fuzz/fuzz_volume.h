/* fuzz_volume.h: shared body of the header-parser fuzz targets: the input
 * is written to a private temporary file with the reader's extension (the
 * readers take paths, as users give them) and read with a small voxel cap. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include "sw_volume.h"

static int
fuzz_volume_file(const uint8_t *data, size_t n, const char *ext,
                 int (*reader)(sw_volume **, const char *, const sw_volume_opts *, sw_diag *))
{
  char path[256];
  snprintf(path, sizeof path, "/tmp/swfuzz-%ld%s", (long)getpid(), ext);
  FILE *f = fopen(path, "wb");
  if (f == NULL)
    return 0;
  fwrite(data, 1, n, f);
  fclose(f);
  sw_volume_opts o = { 0 };
  o.max_voxels = 1 << 20;
  sw_volume *v = NULL;
  sw_diag d;
  if (reader(&v, path, &o, &d) == 0)
    sw_volume_free(v);
  remove(path);
  return 0;
}
