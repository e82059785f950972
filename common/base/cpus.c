/* cpus.c: the CPUs this process may use (sw_cpus.h). */
#define _GNU_SOURCE
#include "sw_cpus.h"

#include <math.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* The quota in CPUs of one cgroup folder (0: none, or unreadable). */
static double
sw__quota(const char *dir, int v2)
{
  char path[8500];
  double q = 0, per = 0;
  if (v2) {
    snprintf(path, sizeof path, "%s/cpu.max", dir);
    FILE *f = fopen(path, "r");
    if (f == NULL)
      return 0;
    char a[32] = "";
    if (fscanf(f, "%31s %lf", a, &per) == 2 && strcmp(a, "max") != 0)
      q = strtod(a, NULL);
    fclose(f);
  } else {
    snprintf(path, sizeof path, "%s/cpu.cfs_quota_us", dir);
    FILE *f = fopen(path, "r");
    if (f == NULL)
      return 0;
    if (fscanf(f, "%lf", &q) != 1)
      q = 0;
    fclose(f);
    snprintf(path, sizeof path, "%s/cpu.cfs_period_us", dir);
    if ((f = fopen(path, "r")) == NULL)
      return 0;
    if (fscanf(f, "%lf", &per) != 1)
      per = 0;
    fclose(f);
  }
  return q > 0 && per > 0 ? q / per : 0;
}

/* The smallest quota along the cgroup path under mount (its parents too). */
static double
sw__quota_path(const char *mount, const char *cg, int v2)
{
  char dir[8400];
  double best = 0;
  snprintf(dir, sizeof dir, "%s%s", mount, strcmp(cg, "/") == 0 ? "" : cg);
  size_t base = strlen(mount);
  while (1) {
    double q = sw__quota(dir, v2);
    if (q > 0 && (best == 0 || q < best))
      best = q;
    char *slash = strrchr(dir, '/');
    if (slash == NULL || (size_t)(slash - dir) < base)
      break;
    *slash = '\0';
  }
  return best;
}

double
sw_cpus_quota(const char *root)
{
  if (root == NULL)
    root = "";
  char path[4200], line[4096];
  snprintf(path, sizeof path, "%s/proc/self/cgroup", root);
  FILE *f = fopen(path, "r");
  double quota = 0;
  if (f == NULL)
    return 0;
  while (fgets(line, sizeof line, f) != NULL) {
    line[strcspn(line, "\n")] = '\0';
    /* ID:CONTROLLERS:PATH; v2 is "0::PATH". */
    char *c1 = strchr(line, ':');
    char *c2 = c1 ? strchr(c1 + 1, ':') : NULL;
    if (c2 == NULL)
      continue;
    *c2 = '\0';
    const char *ctl = c1 + 1, *cg = c2 + 1;
    double q = 0;
    char mount[4200];
    if (*ctl == '\0') {
      snprintf(mount, sizeof mount, "%s/sys/fs/cgroup", root);
      q = sw__quota_path(mount, cg, 1);
    } else {
      /* v1: the controller list holds "cpu" (e.g. "cpu,cpuacct"). */
      char list[256];
      snprintf(list, sizeof list, ",%s,", ctl);
      if (strstr(list, ",cpu,") == NULL)
        continue;
      snprintf(mount, sizeof mount, "%s/sys/fs/cgroup/%s", root, ctl);
      q = sw__quota_path(mount, cg, 0);
      if (q == 0) {
        snprintf(mount, sizeof mount, "%s/sys/fs/cgroup/cpu", root);
        q = sw__quota_path(mount, cg, 0);
      }
    }
    if (q > 0 && (quota == 0 || q < quota))
      quota = q;
  }
  fclose(f);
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
