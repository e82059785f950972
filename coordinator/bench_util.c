/* bench_util.c: statistics, memory and progress for every bench run
 * (bench_int.h). */
#include "bench_int.h"

#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

static int
sw__cmp_double(const void *pa, const void *pb)
{
  double a = *(const double *)pa, b = *(const double *)pb;
  return a < b ? -1 : a > b ? 1 : 0;
}

double
sw_bench_median(double *v, int n)
{
  if (n <= 0)
    return NAN;
  qsort(v, (size_t)n, sizeof *v, sw__cmp_double);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int
sw_bench_spread_of(const double *v, int n, sw_bench_spread *s)
{
  double *t = malloc((size_t)n * sizeof *t);
  if (t == NULL)
    return SW_ENOMEM;
  memcpy(t, v, (size_t)n * sizeof *t);
  s->median = sw_bench_median(t, n);
  s->min = t[0];
  s->max = t[n - 1];
  free(t);
  return 0;
}

double
sw_bench_peak_rss(void)
{
  struct rusage ru;
  if (getrusage(RUSAGE_SELF, &ru) != 0)
    return 0.0;
  return (double)ru.ru_maxrss * 1024.0;   /* Linux reports KiB */
}

double
sw_bench_rss(void)
{
  FILE *f = fopen("/proc/self/statm", "r");
  long pages = 0, resident = 0;
  if (f == NULL)
    return 0.0;
  int n = fscanf(f, "%ld %ld", &pages, &resident);
  fclose(f);
  return n == 2 ? (double)resident * (double)sysconf(_SC_PAGESIZE) : 0.0;
}

double
sw_bench_mib(double bytes)
{
  return bytes / 1048576.0;
}

void
sw_bench_progress(const sw_bench_ctx *c, const char *what, int i, int n)
{
  if (c->progress)
    fprintf(stderr, "\rbench: %s %d/%d   ", what, i, n);
}

void
sw_bench_progress_end(const sw_bench_ctx *c)
{
  if (c->progress)
    fputs("\r                                                              \r", stderr);
}


double
sw_bench_unix_ms(void)
{
  struct timespec ts;
  if (clock_gettime(CLOCK_REALTIME, &ts) != 0)
    return 0.0;
  return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

double
sw_bench_proc_cpu_ms(pid_t pid)
{
  char path[64];
  snprintf(path, sizeof path, "/proc/%d/task", (int)pid);
  DIR *dir = opendir(path);
  if (dir == NULL)
    return NAN;
  double ns = 0;
  int seen = 0;
  struct dirent *e;
  while ((e = readdir(dir)) != NULL) {
    if (e->d_name[0] == '.' || strlen(e->d_name) > 20)
      continue;
    char stat[320];   /* d_name is at most 255 */
    snprintf(stat, sizeof stat, "/proc/%d/task/%s/schedstat", (int)pid, e->d_name);
    FILE *f = fopen(stat, "r");
    unsigned long long run = 0;
    if (f != NULL && fscanf(f, "%llu", &run) == 1) {
      ns += (double)run;
      seen = 1;
    }
    if (f != NULL)
      fclose(f);
  }
  closedir(dir);
  return seen ? ns * 1e-6 : NAN;
}

double
sw_bench_thread_cpu_ms(void)
{
  struct timespec ts;
  if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) != 0)
    return 0.0;
  return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}
