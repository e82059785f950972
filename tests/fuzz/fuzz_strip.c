/* fuzz_strip.c: the STRIP decoder (zlib-compressed float scanlines). */
#include <stdint.h>

#include "sw_proto.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t n);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t n)
{
  sw_msg_strip m;
  sw_diag d;
  if (sw_proto_decode_strip(&m, data, n, &d) == 0)
    sw_proto_strip_free(&m);
  return 0;
}
