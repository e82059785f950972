/* fuzz_tf.c: the transfer-function parser. */
#include <stdint.h>

#include "sw_tf.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t n);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t n)
{
  sw_tf *tf = NULL;
  sw_diag d;
  if (sw_tf_parse(&tf, (const char *)data, n, "fuzz.tf", &d) == 0) {
    double a, c[3];
    sw_tf_eval(tf, tf->value[0] - 1.0, &a, c);
    sw_tf_eval(tf, tf->value[tf->npoints - 1] + 1.0, &a, c);
    (void)sw_tf_max_alpha(tf, tf->value[0], tf->value[tf->npoints - 1]);
    sw_tf_free(tf);
  }
  return 0;
}
