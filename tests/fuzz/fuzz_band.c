/* fuzz_band.c: the BAND decoder (runs of final pixels and border rows in a zlib body). */
#include <stdint.h>

#include "sw_proto.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t n);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t n)
{
  sw_msg_band m;
  sw_diag d;
  if (sw_proto_decode_band(&m, data, n, &d) == 0)
    sw_proto_band_free(&m);
  return 0;
}
