/* composite.c: front-to-back compositing of run-length-encoded slices: the
 * portable loop, and the choice of the kernel this CPU runs.
 *
 * The loop's body is composite_int.h, compiled here with the portable span
 * kernel and in composite_avx2.c / composite_avx512.c with vector ones; the
 * kernels give the same image bit for bit, so the choice is only speed.
 */
#define SW__ROWS_NAME sw__rows_portable
#define SW__SPAN sw__span_scalar
#include "composite_int.h"

#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

static const char *const sw__isa_names[SW_COMPOSITE_ISA_LAST] = { "portable", "avx2", "avx512" };

const char *
sw_composite_isa_name(sw_composite_isa isa)
{
  return isa >= 0 && isa < SW_COMPOSITE_ISA_LAST ? sw__isa_names[isa] : "unknown";
}

int
sw_composite_isa_available(sw_composite_isa isa)
{
  switch (isa) {
  case SW_COMPOSITE_PORTABLE:
    return 1;
#if SW_COMPOSITE_X86
  case SW_COMPOSITE_AVX2:
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("bmi2");
  case SW_COMPOSITE_AVX512:
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
           __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq") &&
           __builtin_cpu_supports("bmi2");
#endif
  default:
    return 0;
  }
}

/* -1 until the first frame (or sw_composite_isa_set) picks. */
static atomic_int sw__isa = -1;

static sw_composite_isa
sw__isa_pick(void)
{
  const char *env = getenv("SHEARWARP_SIMD");
  if (env != NULL && *env != '\0') {
    for (int i = 0; i < SW_COMPOSITE_ISA_LAST; i++)
      if (strcmp(env, sw__isa_names[i]) == 0 && sw_composite_isa_available(i))
        return (sw_composite_isa)i;
    /* An unknown or unavailable name falls back to the portable loop, the
     * one that surely runs: forcing is for tests and measurements. */
    return SW_COMPOSITE_PORTABLE;
  }
  for (int i = SW_COMPOSITE_ISA_LAST - 1; i > 0; i--)
    if (sw_composite_isa_available(i))
      return (sw_composite_isa)i;
  return SW_COMPOSITE_PORTABLE;
}

sw_composite_isa
sw_composite_isa_get(void)
{
  int isa = atomic_load(&sw__isa);
  if (isa < 0) {
    isa = (int)sw__isa_pick();
    atomic_store(&sw__isa, isa);
  }
  return (sw_composite_isa)isa;
}

int
sw_composite_isa_set(sw_composite_isa isa)
{
  if (!sw_composite_isa_available(isa))
    return SW_EUNSUPPORTED;
  atomic_store(&sw__isa, (int)isa);
  return 0;
}

void
sw_composite_rows(const sw_composite_job *job, int v0, int v1, float *inter,
                  float *alpha, sw_composite_scratch *scratch,
                  sw_composite_stats *st)
{
  switch (sw_composite_isa_get()) {
#if SW_COMPOSITE_X86
  case SW_COMPOSITE_AVX512:
    sw__composite_rows_avx512(job, v0, v1, inter, alpha, scratch, st);
    return;
  case SW_COMPOSITE_AVX2:
    sw__composite_rows_avx2(job, v0, v1, inter, alpha, scratch, st);
    return;
#endif
  default:
    sw__rows_portable(job, v0, v1, inter, alpha, scratch, st);
    return;
  }
}
