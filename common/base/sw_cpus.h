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
/* The CPU quota alone, in CPUs (0.25 for a quarter of a core): the smallest
 * along its cgroup paths, 0 when there is none or it cannot be read.  Read
 * anew on each call (a few small files), so a quota changed mid-run shows
 * at once: a worker reports it with each frame's strips (issue 11). */
double sw_cpus_quota(const char *root);

/* The quota's files, kept open: reading the quota again is then a pread
 * of each (a few microseconds), where sw_cpus_quota opens and parses
 * /proc/self/cgroup and every file (tens of microseconds, about 2% of a
 * small frame when a worker read it with every FRAME).  The caller owns
 * the descriptors until sw_cpus_quota_close. */
#define SW_CPUS_QUOTA_FILES 32
typedef struct {
  int n;
  int quota_fd[SW_CPUS_QUOTA_FILES];    /* v2 cpu.max, v1 cpu.cfs_quota_us */
  int period_fd[SW_CPUS_QUOTA_FILES];   /* v1 cpu.cfs_period_us; -1 for v2 */
} sw_cpus_quota_files;
/* Finds and opens this process's quota files (none: n == 0). */
void sw_cpus_quota_open(sw_cpus_quota_files *q, const char *root);
/* The quota now, as sw_cpus_quota would read it. */
double sw_cpus_quota_read(const sw_cpus_quota_files *q);
void sw_cpus_quota_close(sw_cpus_quota_files *q);

#endif
