/* fuzz_nrrd.c: the NRRD header parser (attached data, raw or gzip). */
#include "fuzz_volume.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t n);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t n)
{
  return fuzz_volume_file(data, n, ".nrrd", sw_volume_read_nrrd);
}
