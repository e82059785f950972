/* fuzz_mhd.c: the MetaImage header parser (.mha, data attached). */
#include "fuzz_volume.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t n);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t n)
{
  return fuzz_volume_file(data, n, ".mha", sw_volume_read_metaimage);
}
