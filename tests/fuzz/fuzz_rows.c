/* fuzz_rows.c: the inflate-and-RLE decoder of ROWS payloads, and the check
 * of decoded rows against a scene. */
#include <stdint.h>
#include <string.h>

#include "sw_proto.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t n);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t n)
{
  sw_msg_rows m;
  sw_diag d;
  if (sw_proto_decode_rows(&m, data, n, &d) != 0)
    return 0;
  /* A scene the rows may or may not fit. */
  double alpha[4] = { 0, 0.5, 1, 0.25 };
  float color[4] = { 0, 0.5, 1, 1 };
  sw_msg_scene sc;
  memset(&sc, 0, sizeof sc);
  sc.dims[0] = m.n[0];
  sc.dims[1] = m.n[1];
  sc.dims[2] = m.n[2];
  sc.spacing[0] = sc.spacing[1] = sc.spacing[2] = 1.0;
  sc.type = SW_TYPE_UINT8;
  sc.channels = 1;
  sc.bins = 4;
  sc.vmin = 0;
  sc.qscale = 1;
  sc.qmax = 255;
  sc.tscale = (float)(3.0 / 255.0);
  sc.alpha = alpha;
  sc.color = color;
  sc.shade = m.grad;
  sc.depth = m.depth;
  sc.substeps = 1;
  sc.stop_alpha = 1;
  sc.supersample = 1;
  (void)sw_proto_rows_check(&m, &sc, &d);
  sw_proto_rows_free(&m);
  return 0;
}
