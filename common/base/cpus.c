/* cpus.c: the CPUs this process may use (sw_cpus.h). */
#define _GNU_SOURCE
#include "sw_cpus.h"

#include <fcntl.h>
#include <math.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* One cgroup folder's quota files, opened (read-only, close-on-exec) into
 * q's next entry: v2 cpu.max, or v1 cpu.cfs_quota_us and cpu.cfs_period_us.
 * A folder without them adds nothing; past SW_CPUS_QUOTA_FILES folders the
 * deeper ones are left out (a real path is a few levels). */
static void
sw__quota_open_dir(sw_cpus_quota_files *q, const char *dir, int v2)
{
  if (q->n >= SW_CPUS_QUOTA_FILES)
    return;
  char path[8500];
  snprintf(path, sizeof path, "%s/%s", dir, v2 ? "cpu.max" : "cpu.cfs_quota_us");
  int a = open(path, O_RDONLY | O_CLOEXEC), b = -1;
  if (a < 0)
    return;
  if (!v2) {
    snprintf(path, sizeof path, "%s/cpu.cfs_period_us", dir);
    if ((b = open(path, O_RDONLY | O_CLOEXEC)) < 0) {
      close(a);
      return;
    }
  }
  q->quota_fd[q->n] = a;
  q->period_fd[q->n] = b;
  q->n++;
}

/* Every folder along the cgroup path under mount, its parents too. */
static void
sw__quota_open_path(sw_cpus_quota_files *q, const char *mount, const char *cg, int v2)
{
  char dir[8400];
  snprintf(dir, sizeof dir, "%s%s", mount, strcmp(cg, "/") == 0 ? "" : cg);
  size_t base = strlen(mount);
  while (1) {
    sw__quota_open_dir(q, dir, v2);
    char *slash = strrchr(dir, '/');
    if (slash == NULL || (size_t)(slash - dir) < base)
      break;
    *slash = '\0';
  }
}

/* A small file's text from its start (pread: the fd stays where it is, and
 * a cgroup file gives its current value on every read). */
static int
sw__read_text(int fd, char *buf, size_t cap)
{
  ssize_t n = pread(fd, buf, cap - 1, 0);
  if (n <= 0)
    return -1;
  buf[n] = '\0';
  return 0;
}

void
sw_cpus_quota_open(sw_cpus_quota_files *q, const char *root)
{
  q->n = 0;
  if (root == NULL)
    root = "";
  char path[4200], line[4096];
  snprintf(path, sizeof path, "%s/proc/self/cgroup", root);
  FILE *f = fopen(path, "r");
  if (f == NULL)
    return;
  while (fgets(line, sizeof line, f) != NULL) {
    line[strcspn(line, "\n")] = '\0';
    /* ID:CONTROLLERS:PATH; v2 is "0::PATH". */
    char *c1 = strchr(line, ':');
    char *c2 = c1 ? strchr(c1 + 1, ':') : NULL;
    if (c2 == NULL)
      continue;
    *c2 = '\0';
    const char *ctl = c1 + 1, *cg = c2 + 1;
    char mount[4200];
    if (*ctl == '\0') {
      snprintf(mount, sizeof mount, "%s/sys/fs/cgroup", root);
      sw__quota_open_path(q, mount, cg, 1);
    } else {
      /* v1: the controller list holds "cpu" (e.g. "cpu,cpuacct"). */
      char list[256];
      snprintf(list, sizeof list, ",%s,", ctl);
      if (strstr(list, ",cpu,") == NULL)
        continue;
      const int before = q->n;
      snprintf(mount, sizeof mount, "%s/sys/fs/cgroup/%s", root, ctl);
      sw__quota_open_path(q, mount, cg, 0);
      if (q->n == before) {
        snprintf(mount, sizeof mount, "%s/sys/fs/cgroup/cpu", root);
        sw__quota_open_path(q, mount, cg, 0);
      }
    }
  }
  fclose(f);
}

double
sw_cpus_quota_read(const sw_cpus_quota_files *q)
{
  double quota = 0;
  for (int i = 0; i < q->n; i++) {
    char a[64], b[64];
    double qv = 0, per = 0;
    if (sw__read_text(q->quota_fd[i], a, sizeof a) != 0)
      continue;
    if (q->period_fd[i] < 0) {
      /* v2: "QUOTA PERIOD", QUOTA "max" for none. */
      char word[32] = "";
      if (sscanf(a, "%31s %lf", word, &per) == 2 && strcmp(word, "max") != 0)
        qv = strtod(word, NULL);
    } else {
      if (sw__read_text(q->period_fd[i], b, sizeof b) != 0 || sscanf(a, "%lf", &qv) != 1 ||
          sscanf(b, "%lf", &per) != 1)
        continue;
    }
    const double c = qv > 0 && per > 0 ? qv / per : 0;
    if (c > 0 && (quota == 0 || c < quota))
      quota = c;
  }
  return quota;
}

void
sw_cpus_quota_close(sw_cpus_quota_files *q)
{
  for (int i = 0; i < q->n; i++) {
    close(q->quota_fd[i]);
    if (q->period_fd[i] >= 0)
      close(q->period_fd[i]);
  }
  q->n = 0;
}

double
sw_cpus_quota(const char *root)
{
  sw_cpus_quota_files q;
  sw_cpus_quota_open(&q, root);
  const double quota = sw_cpus_quota_read(&q);
  sw_cpus_quota_close(&q);
  return quota;
}

int
sw_cpus_allowed(const char *root)
{
  if (root == NULL)
    root = "";
  long n = sysconf(_SC_NPROCESSORS_ONLN);
  if (!*root) {
    cpu_set_t set;
    CPU_ZERO(&set);
    if (sched_getaffinity(0, sizeof set, &set) == 0 && CPU_COUNT(&set) > 0)
      n = CPU_COUNT(&set);
  }
  if (n < 1)
    n = 1;
  double quota = sw_cpus_quota(root);
  if (quota > 0) {
    long qn = (long)ceil(quota - 1e-9);
    if (qn < 1)
      qn = 1;
    if (qn < n)
      n = qn;
  }
  return n > 65535 ? 65535 : (int)n;
}
