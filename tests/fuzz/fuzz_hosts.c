/* fuzz_hosts.c: the hosts-file parser. */
#include <stdint.h>

#include "hosts.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t n);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t n)
{
  sw_host *h = NULL;
  size_t count = 0;
  sw_diag d;
  if (sw_hosts_parse(&h, &count, (const char *)data, n, "fuzz.hosts", &d) == 0)
    sw_hosts_free(h);
  return 0;
}
