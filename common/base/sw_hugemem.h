/* sw_hugemem.h: large arrays in huge pages.
 *
 * A fresh 4 KiB page costs about 10 us to touch on the machines measured
 * (a quarter of a shaded encoding's time went to page faults); a mapping
 * aligned to 2 MiB with MADV_HUGEPAGE takes 2 MiB pages where the kernel
 * offers them.  The caller owns what it maps and gives the same size back.
 */
#ifndef SW_HUGEMEM_H
#define SW_HUGEMEM_H

#include <stddef.h>

#define SW_HUGE_PAGE ((size_t)2 << 20)

/* `bytes` of zero-filled memory, 2 MiB aligned, or NULL. */
void *sw_huge_map(size_t bytes);
/* Releases what sw_huge_map(bytes) gave; accepts NULL. */
void sw_huge_unmap(void *p, size_t bytes);

#endif
