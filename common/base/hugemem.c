/* hugemem.c: large arrays in huge pages (see sw_hugemem.h). */
#include "sw_hugemem.h"

#include <stdint.h>
#include <sys/mman.h>

static size_t
sw__map_len(size_t bytes)
{
  return (bytes + SW_HUGE_PAGE - 1) & ~(SW_HUGE_PAGE - 1);
}

void *
sw_huge_map(size_t bytes)
{
  size_t len = sw__map_len(bytes);
  if (len < bytes)
    return NULL;
  /* One page more than needed, so that an aligned start lies inside. */
  char *p = mmap(NULL, len + SW_HUGE_PAGE, PROT_READ | PROT_WRITE,
                 MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED)
    return NULL;
  char *a = (char *)(((uintptr_t)p + SW_HUGE_PAGE - 1) & ~(uintptr_t)(SW_HUGE_PAGE - 1));
  if (a > p)
    munmap(p, (size_t)(a - p));
  if (p + len + SW_HUGE_PAGE > a + len)
    munmap(a + len, (size_t)(p + len + SW_HUGE_PAGE - (a + len)));
#ifdef MADV_HUGEPAGE
  madvise(a, len, MADV_HUGEPAGE);   /* a hint: without it, small pages */
#endif
  return a;
}

void
sw_huge_unmap(void *p, size_t bytes)
{
  if (p != NULL)
    munmap(p, sw__map_len(bytes));
}
