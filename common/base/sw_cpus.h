/* sw_cpus.h: how many CPUs this process may use.
 *
 * The smaller of its affinity mask (sched_getaffinity) and its CPU quota:
 * cgroup v2 cpu.max or v1 cpu.cfs_quota_us / cpu.cfs_period_us of its own
 * cgroup (from /proc/self/cgroup) and every parent, rounded up; at least 1.
 * A worker under a one-core quota on an 8-core host then renders with one
 * thread, not eight that the quota stalls in turn.
 */
#ifndef SW_CPUS_H
#define SW_CPUS_H

/* root prefixes /proc and /sys (tests); NULL or "" for the real ones. */
int sw_cpus_allowed(const char *root);

#endif
