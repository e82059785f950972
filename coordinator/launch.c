/* launch.c: fork/exec of local and ssh workers, the secret on their stdin.
 *
 * The secret's line is written into a fresh pipe before the fork: a line of
 * at most SW_AUTH_SECRET_MAX + 1 bytes fits a pipe's buffer, so the write
 * never blocks and never meets a closed reader (no SIGPIPE), and the child
 * reads the line and then end of file.  A second pipe, close-on-exec, tells
 * the parent whether the exec worked: it closes unread on success and
 * carries errno on failure.
 */
/* pipe2 (close-on-exec from birth, so a fork in another thread cannot
 * inherit these pipes) is a GNU and BSD extension. */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include "launch.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "sw_auth.h"

#define SW__PATH_MAX 4096

/* A secret that sw_auth_read_secret reads back unchanged: one line of
 * printable bytes with no blanks at either end. */
static int
sw__check_secret(const char *secret, sw_diag *diag)
{
  if (secret == NULL || secret[0] == '\0')
    return sw_diag_set(diag, SW_EINVAL, "launch: empty secret");
  size_t n = strnlen(secret, SW_AUTH_SECRET_MAX + 1);
  if (n > SW_AUTH_SECRET_MAX)
    return sw_diag_set(diag, SW_EINVAL, "launch: secret longer than %d bytes", SW_AUTH_SECRET_MAX);
  for (size_t i = 0; i < n; i++) {
    unsigned char c = (unsigned char)secret[i];
    if (c < 0x20 || c == 0x7f)
      return sw_diag_set(diag, SW_EINVAL, "launch: secret has a control byte");
  }
  if (secret[0] == ' ' || secret[n - 1] == ' ')
    return sw_diag_set(diag, SW_EINVAL, "launch: secret begins or ends with a blank");
  return 0;
}

/* Finds an executable `name` in $PATH (the parent does this, so the child
 * needs only execv). */
static int
sw__find_in_path(char *out, size_t cap, const char *name, sw_diag *diag)
{
  if (strchr(name, '/') != NULL) {
    if (strlen(name) >= cap)
      return sw_diag_set(diag, SW_EINVAL, "launch: path too long");
    strcpy(out, name);
    return 0;
  }
  const char *path = getenv("PATH");
  if (path == NULL || path[0] == '\0')
    path = "/usr/local/bin:/usr/bin:/bin";
  const char *p = path;
  while (1) {
    const char *end = strchr(p, ':');
    size_t dn = end ? (size_t)(end - p) : strlen(p);
    int w = dn == 0 ? snprintf(out, cap, "./%s", name)
                    : snprintf(out, cap, "%.*s/%s", (int)dn, p, name);
    if (w > 0 && (size_t)w < cap && access(out, X_OK) == 0) {
      struct stat st;
      if (stat(out, &st) == 0 && S_ISREG(st.st_mode))
        return 0;
    }
    if (end == NULL)
      break;
    p = end + 1;
  }
  return sw_diag_set(diag, SW_ENOTFOUND, "launch: %s not found in $PATH", name);
}

int
sw_launch_argv(pid_t *pid, char *const argv[], const char *secret, sw_diag *diag)
{
  return sw_launch_argv_keep(pid, argv, secret, -1, diag);
}

int
sw_launch_argv_keep(pid_t *pid, char *const argv[], const char *secret, int keep_fd,
                    sw_diag *diag)
{
  *pid = -1;
  if (argv == NULL || argv[0] == NULL)
    return sw_diag_set(diag, SW_EINVAL, "launch: no program");
  int err = sw__check_secret(secret, diag);
  if (err)
    return err;
  char path[SW__PATH_MAX];
  if ((err = sw__find_in_path(path, sizeof path, argv[0], diag)) != 0)
    return err;

  int in[2] = { -1, -1 }, st[2] = { -1, -1 };
  if (pipe2(in, O_CLOEXEC) != 0)
    return sw_diag_set(diag, SW_EIO, "launch: pipe: %s", strerror(errno));
  size_t n = strlen(secret);
  char line[SW_AUTH_SECRET_MAX + 2];
  memcpy(line, secret, n);
  line[n++] = '\n';
  size_t off = 0;
  while (off < n) {
    ssize_t w = write(in[1], line + off, n - off);
    if (w < 0 && errno == EINTR)
      continue;
    if (w < 0) {
      err = sw_diag_set(diag, SW_EIO, "launch: writing the secret: %s", strerror(errno));
      break;
    }
    off += (size_t)w;
  }
  memset(line, 0, sizeof line);
  close(in[1]);
  if (err) {
    close(in[0]);
    return err;
  }
  if (pipe2(st, O_CLOEXEC) != 0) {
    close(in[0]);
    return sw_diag_set(diag, SW_EIO, "launch: pipe: %s", strerror(errno));
  }

  pid_t child = fork();
  if (child < 0) {
    int e = errno;
    close(in[0]);
    close(st[0]);
    close(st[1]);
    return sw_diag_set(diag, SW_EIO, "launch: fork: %s", strerror(e));
  }
  if (child == 0) {
    /* Async-signal-safe calls only from here to exec.  Dispositions the
     * parent set to "ignore" would survive the exec; put them back, and
     * unblock every signal. */
    static const int sigs[] = { SIGPIPE, SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGCHLD };
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = SIG_DFL;
    for (size_t i = 0; i < sizeof sigs / sizeof sigs[0]; i++)
      sigaction(sigs[i], &sa, NULL);
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, NULL);
    int ok = 1;
    /* The one fd the child is given besides its stdio (a strip ring):
     * close-on-exec is cleared here only, so no other child gets it. */
    if (keep_fd > 2)
      ok = fcntl(keep_fd, F_SETFD, 0) == 0;
    if (!ok)
      ;
    else if (in[0] == 0)
      ok = fcntl(0, F_SETFD, 0) == 0;   /* dup2 onto itself keeps close-on-exec */
    else
      ok = dup2(in[0], 0) == 0;
    if (ok)
      execv(path, argv);
    int e = errno;
    ssize_t ignored = write(st[1], &e, sizeof e);
    (void)ignored;
    _exit(127);
  }
  close(in[0]);
  close(st[1]);
  int e = 0;
  ssize_t r;
  do
    r = read(st[0], &e, sizeof e);
  while (r < 0 && errno == EINTR);
  close(st[0]);
  if (r == (ssize_t)sizeof e) {
    int status;
    while (waitpid(child, &status, 0) < 0 && errno == EINTR)
      ;
    return sw_diag_set(diag, e == ENOENT ? SW_ENOTFOUND : SW_EIO, "launch: cannot run %s: %s",
                       path, strerror(e));
  }
  *pid = child;
  return 0;
}

/* "HOST:PORT" or "[V6]:PORT" of characters an address can have. */
static int
sw__check_connect(const char *connect, sw_diag *diag)
{
  size_t n = connect ? strnlen(connect, 300) : 0;
  const char *colon = n ? strrchr(connect, ':') : NULL;
  int ok = n > 0 && n < 300 && colon != NULL && colon != connect && colon[1] != '\0' &&
           connect[0] != '-';
  for (size_t i = 0; ok && i < n; i++) {
    char c = connect[i];
    ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
         c == '.' || c == '-' || c == '_' || c == ':' || c == '[' || c == ']' || c == '%';
  }
  for (const char *p = colon ? colon + 1 : ""; ok && *p; p++)
    ok = *p >= '0' && *p <= '9';
  if (!ok)
    return sw_diag_set(diag, SW_EINVAL, "launch: bad coordinator address \"%s\" (HOST:PORT)",
                       connect ? connect : "");
  return 0;
}

int
sw_launch_local(pid_t *pid, const char *worker_path, const char *connect, const char *name,
                int threads, double slow, const char *secret, sw_diag *diag)
{
  return sw_launch_local_shm(pid, worker_path, connect, name, threads, slow, -1, secret, diag);
}

int
sw_launch_local_shm(pid_t *pid, const char *worker_path, const char *connect, const char *name,
                    int threads, double slow, int shm_fd, const char *secret, sw_diag *diag)
{
  *pid = -1;
  if (worker_path == NULL || worker_path[0] == '\0')
    return sw_diag_set(diag, SW_EINVAL, "launch: no worker path");
  int err = sw__check_connect(connect, diag);
  if (err)
    return err;
  char tbuf[16], sbuf[32], fbuf[16];
  char *argv[18];
  int k = 0;
  argv[k++] = (char *)worker_path;
  argv[k++] = "--connect";
  argv[k++] = (char *)connect;
  argv[k++] = "--heartbeat-ms";
  argv[k++] = SW_LAUNCH_WORKER_HEARTBEAT_MS;
  argv[k++] = "--peer-timeout-ms";
  argv[k++] = SW_LAUNCH_PEER_TIMEOUT_MS;
  if (name != NULL) {
    argv[k++] = "--name";
    argv[k++] = (char *)name;
  }
  if (threads > 0) {
    snprintf(tbuf, sizeof tbuf, "%d", threads);
    argv[k++] = "--threads";
    argv[k++] = tbuf;
  }
  if (slow > 1.0) {
    snprintf(sbuf, sizeof sbuf, "%.17g", slow);
    argv[k++] = "--slow";
    argv[k++] = sbuf;
  }
  if (shm_fd > 2) {
    snprintf(fbuf, sizeof fbuf, "%d", shm_fd);
    argv[k++] = "--shm-fd";
    argv[k++] = fbuf;
  }
  argv[k] = NULL;
  /* A bare name would be looked up in $PATH; a local worker is a file. */
  char path[SW__PATH_MAX];
  if (strchr(worker_path, '/') == NULL) {
    if (snprintf(path, sizeof path, "./%s", worker_path) >= (int)sizeof path)
      return sw_diag_set(diag, SW_EINVAL, "launch: worker path too long");
    argv[0] = path;
  }
  return sw_launch_argv_keep(pid, argv, secret, shm_fd > 2 ? shm_fd : -1, diag);
}

/* Appends word to the remote command, single-quoted for a POSIX shell. */
static int
sw__sq_append(char *buf, size_t cap, size_t *len, const char *word)
{
  size_t o = *len;
  if (o > 0) {
    if (o + 1 >= cap)
      return -1;
    buf[o++] = ' ';
  }
  if (o + 1 >= cap)
    return -1;
  buf[o++] = '\'';
  for (const char *p = word; *p; p++) {
    if (*p == '\'') {
      if (o + 4 >= cap)
        return -1;
      memcpy(buf + o, "'\\''", 4);
      o += 4;
    } else {
      if (o + 1 >= cap)
        return -1;
      buf[o++] = *p;
    }
  }
  if (o + 1 >= cap)
    return -1;
  buf[o++] = '\'';
  buf[o] = '\0';
  *len = o;
  return 0;
}

int
sw_launch_ssh(pid_t *pid, const sw_host *h, int slot, const char *remote_worker_path,
              const char *connect, int threads, const char *secret, sw_diag *diag)
{
  *pid = -1;
  if (h == NULL || !sw_hosts_valid_name(h->name))
    return sw_diag_set(diag, SW_EINVAL, "launch: bad host name");
  if (h->user[0] != '\0' && !sw_hosts_valid_user(h->user))
    return sw_diag_set(diag, SW_EINVAL, "launch: bad user name for %s", h->name);
  if (slot < 0 || slot >= 100000)
    return sw_diag_set(diag, SW_EINVAL, "launch: bad slot %d", slot);
  size_t rn = remote_worker_path ? strnlen(remote_worker_path, SW__PATH_MAX) : 0;
  if (rn == 0 || rn >= SW__PATH_MAX)
    return sw_diag_set(diag, SW_EINVAL, "launch: bad remote worker path");
  for (size_t i = 0; i < rn; i++)
    if ((unsigned char)remote_worker_path[i] < 0x20 || remote_worker_path[i] == 0x7f)
      return sw_diag_set(diag, SW_EINVAL, "launch: remote worker path has a control byte");
  int err = sw__check_connect(connect, diag);
  if (err)
    return err;

  /* The worker's name: "host#slot", the host cut so the whole fits HELLO's
   * 64 bytes. */
  char suffix[16], name[65];
  snprintf(suffix, sizeof suffix, "#%d", slot);
  int keep = (int)(64 - strlen(suffix));
  snprintf(name, sizeof name, "%.*s%s", keep, h->name, suffix);
  char tbuf[16];
  snprintf(tbuf, sizeof tbuf, "%d", threads);

  /* ssh joins its command words with spaces for the remote shell, so the
   * command is one string of quoted words. */
  char cmd[SW__PATH_MAX + 512];
  size_t len = 0;
  cmd[0] = '\0';
  int bad = sw__sq_append(cmd, sizeof cmd, &len, remote_worker_path) ||
            sw__sq_append(cmd, sizeof cmd, &len, "--connect") ||
            sw__sq_append(cmd, sizeof cmd, &len, connect) ||
            sw__sq_append(cmd, sizeof cmd, &len, "--heartbeat-ms") ||
            sw__sq_append(cmd, sizeof cmd, &len, SW_LAUNCH_WORKER_HEARTBEAT_MS) ||
            sw__sq_append(cmd, sizeof cmd, &len, "--peer-timeout-ms") ||
            sw__sq_append(cmd, sizeof cmd, &len, SW_LAUNCH_PEER_TIMEOUT_MS) ||
            sw__sq_append(cmd, sizeof cmd, &len, "--name") ||
            sw__sq_append(cmd, sizeof cmd, &len, name);
  if (!bad && threads > 0)
    bad = sw__sq_append(cmd, sizeof cmd, &len, "--threads") ||
          sw__sq_append(cmd, sizeof cmd, &len, tbuf);
  if (bad)
    return sw_diag_set(diag, SW_EINVAL, "launch: remote command too long");

  const char *ssh = getenv("SHEARWARP_SSH");
  if (ssh == NULL || ssh[0] == '\0')
    ssh = "ssh";
  /* BatchMode: never a password prompt.  ConnectTimeout and ServerAlive*:
   * an unreachable or cut-off host ends the ssh client (within about 10 s
   * and 6 s) instead of leaving it hanging; the cluster has dropped the
   * worker long before, by its own 500 ms silence rule. */
  char *argv[16];
  int k = 0;
  argv[k++] = (char *)ssh;
  argv[k++] = "-o";
  argv[k++] = "BatchMode=yes";
  argv[k++] = "-o";
  argv[k++] = "ConnectTimeout=10";
  argv[k++] = "-o";
  argv[k++] = "ServerAliveInterval=2";
  argv[k++] = "-o";
  argv[k++] = "ServerAliveCountMax=3";
  if (h->user[0] != '\0') {
    argv[k++] = "-l";
    argv[k++] = (char *)h->user;
  }
  argv[k++] = "--";   /* nothing after this is an ssh option */
  argv[k++] = (char *)h->name;
  argv[k++] = cmd;
  argv[k] = NULL;
  return sw_launch_argv(pid, argv, secret, diag);
}

int
sw_launch_reap(pid_t pid, int *status, int wait)
{
  int st = 0;
  pid_t r;
  do
    r = waitpid(pid, &st, wait ? 0 : WNOHANG);
  while (r < 0 && errno == EINTR);
  if (r < 0)
    return SW_ENOTFOUND;
  if (r == 0)
    return 0;
  if (status != NULL)
    *status = st;
  return 1;
}

void
sw_launch_describe(char *buf, size_t cap, int status)
{
  if (WIFEXITED(status))
    snprintf(buf, cap, "exited with status %d", WEXITSTATUS(status));
  else if (WIFSIGNALED(status))
    snprintf(buf, cap, "killed by signal %d (%s)", WTERMSIG(status), strsignal(WTERMSIG(status)));
  else
    snprintf(buf, cap, "wait status 0x%x", (unsigned)status);
}

int
sw_launch_self_worker(char *out, size_t cap, sw_diag *diag)
{
  char self[SW__PATH_MAX], dir[SW__PATH_MAX];
  ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  if (n <= 0 || (size_t)n >= sizeof self - 1)
    return sw_diag_set(diag, SW_ENOTFOUND, "cannot tell where the coordinator is "
                                           "(/proc/self/exe unreadable): give --remote-worker");
  self[n] = '\0';
  char *slash = strrchr(self, '/');
  if (slash == NULL)
    return sw_diag_set(diag, SW_ENOTFOUND, "cannot tell the folder of %s: give --remote-worker",
                       self);
  *slash = '\0';
  if (realpath(self[0] ? self : "/", dir) == NULL)
    return sw_diag_set(diag, SW_ENOTFOUND, "%s: %s (give --remote-worker)", self, strerror(errno));
  if (snprintf(out, cap, "%s/worker", strcmp(dir, "/") == 0 ? "" : dir) >= (int)cap)
    return sw_diag_set(diag, SW_EINVAL, "worker path too long: give --remote-worker");
  return 0;
}

int
sw_launch_worker_path(char *out, size_t cap, const char *option, sw_diag *diag)
{
  const char *from;
  const char *env = getenv("SHEARWARP_WORKER");
  if (option != NULL && option[0] != '\0') {
    from = "--worker-path";
    if (snprintf(out, cap, "%s", option) >= (int)cap)
      return sw_diag_set(diag, SW_EINVAL, "--worker-path: too long");
  } else if (env != NULL && env[0] != '\0') {
    from = "$SHEARWARP_WORKER";
    if (snprintf(out, cap, "%s", env) >= (int)cap)
      return sw_diag_set(diag, SW_EINVAL, "$SHEARWARP_WORKER: too long");
  } else {
    from = "beside the coordinator";
    char self[SW__PATH_MAX];
    ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
    if (n <= 0 || (size_t)n >= sizeof self - 1)
      return sw_diag_set(diag, SW_ENOTFOUND,
                         "cannot find bin/worker (/proc/self/exe unreadable); give "
                         "--worker-path or $SHEARWARP_WORKER");
    self[n] = '\0';
    char *slash = strrchr(self, '/');
    if (slash == NULL)
      return sw_diag_set(diag, SW_ENOTFOUND, "cannot find bin/worker beside %s", self);
    *slash = '\0';
    if (snprintf(out, cap, "%s/worker", self) >= (int)cap)
      return sw_diag_set(diag, SW_EINVAL, "worker path too long");
  }
  struct stat st;
  if (stat(out, &st) != 0 || !S_ISREG(st.st_mode) || access(out, X_OK) != 0)
    return sw_diag_set(diag, SW_ENOTFOUND, "worker %s (%s) is not an executable file%s", out,
                       from, from[0] == 'b' ? "; build it with `make` or give --worker-path" : "");
  return 0;
}

/* ---- the cluster's children ---- */

static double
sw__now_ms(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec / 1e6;
}

static int
sw__add_kid(sw_launch_children *ch, pid_t pid, const char *name)
{
  if (ch->n == ch->cap) {
    int cap = ch->cap ? 2 * ch->cap : 16;
    sw_launch_child *k = realloc(ch->kids, (size_t)cap * sizeof *k);
    if (k == NULL)
      return SW_ENOMEM;
    ch->kids = k;
    ch->cap = cap;
  }
  sw_launch_child *k = &ch->kids[ch->n++];
  memset(k, 0, sizeof *k);
  k->pid = pid;
  snprintf(k->name, sizeof k->name, "%s", name);
  return 0;
}

int
sw_launch_spawn(sw_launch_children *ch, double slow, sw_diag *diag)
{
  char name[SW_PROTO_NAME_MAX + 1];
  int i = ch->n;
  snprintf(name, sizeof name, "local#%d", i);
  int threads = ch->threads;
  if (threads <= 0) {
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    int nw = ch->workers > 0 ? ch->workers : 1;
    threads = cores > nw ? (int)(cores / nw) : 1;
  }
  pid_t pid;
  /* Its strip ring, made for it alone; without one (memfd refused) its
   * strips go over TCP, said once. */
  sw_shmring *ring = NULL;
  if (ch->shm) {
    sw_diag rd = { "" };
    if (sw_shmring_create(&ring, ch->shm_size ? ch->shm_size : SW_SHMRING_SIZE, &rd) != 0 ||
        sw_shmring_fd(ring) <= 2) {
      fprintf(stderr, "cluster: no shared-memory strips for %s (%s); over TCP\n", name,
              rd.msg[0] ? rd.msg : "its fd is a standard one");
      sw_shmring_free(ring);
      ring = NULL;
    }
  }
  int err = sw_launch_local_shm(&pid, ch->worker_path, ch->connect, name, threads,
                                slow > 1 ? slow : 1.0, ring ? sw_shmring_fd(ring) : -1,
                                ch->secret, diag);
  if (ring != NULL)
    sw_shmring_close_fd(ring);   /* the child's copy is its own; the mapping stays ours */
  if (err) {
    sw_shmring_free(ring);
    return err;
  }
  if ((err = sw__add_kid(ch, pid, name)) != 0) {
    kill(pid, SIGKILL);
    int st;
    sw_launch_reap(pid, &st, 1);
    sw_shmring_free(ring);
    return sw_diag_set(diag, err, "cluster: out of memory");
  }
  ch->kids[i].ring = ring;
  ch->kids[i].local = 1;
  ch->kids[i].slow = slow > 1 ? slow : 1.0;
  return i;
}

int
sw_launch_spawn_hosts(sw_launch_children *ch, const sw_host *hosts, size_t n,
                      const char *remote_worker, int *started, sw_diag *diag)
{
  *started = 0;
  for (size_t h = 0; h < n; h++)
    for (int s = 0; s < hosts[h].slots; s++) {
      pid_t pid;
      sw_diag d = { "" };
      if (sw_launch_ssh(&pid, &hosts[h], s, remote_worker, ch->connect, ch->threads, ch->secret,
                        &d) != 0) {
        fprintf(stderr, "cluster: cannot start a worker on %s: %s\n", hosts[h].name, d.msg);
        continue;
      }
      char name[SW_PROTO_NAME_MAX + 1];
      snprintf(name, sizeof name, "%.50s#%d", hosts[h].name, s);
      int err = sw__add_kid(ch, pid, name);
      if (err != 0)
        return sw_diag_set(diag, err, "cluster: out of memory");
      (*started)++;
    }
  return 0;
}

void
sw_launch_reap_all(sw_launch_children *ch, int wait)
{
  for (int i = 0; i < ch->n; i++) {
    sw_launch_child *k = &ch->kids[i];
    if (k->reaped || k->pid <= 0)
      continue;
    int st = 0;
    int r = sw_launch_reap(k->pid, &st, wait);
    if (r == 0)
      continue;
    k->reaped = 1;
    k->status = r == 1 ? st : 0;
    /* A ring no connection took (it died before joining) is nobody's. */
    sw_shmring_free(k->ring);
    k->ring = NULL;
    if (r == 1 && !ch->closing && !(WIFEXITED(st) && WEXITSTATUS(st) == 0)) {
      char how[128];
      sw_launch_describe(how, sizeof how, st);
      fprintf(stderr, "cluster: worker %s (pid %ld) %s\n", k->name, (long)k->pid, how);
    }
    if (ch->respawn && k->local && !ch->closing) {
      /* A lost local worker is started again; it authenticates and takes
       * part from the next frame like any joining worker. */
      double slow = k->slow;
      sw_diag d = { "" };
      if (sw_launch_spawn(ch, slow, &d) < 0)
        fprintf(stderr, "cluster: cannot respawn a worker: %s\n", d.msg);
      else if (!ch->quiet)
        fprintf(stderr, "cluster: worker respawned\n");
      k = &ch->kids[i];   /* the array may have moved */
    }
  }
}

int
sw_launch_running(const sw_launch_children *ch)
{
  int n = 0;
  for (int i = 0; i < ch->n; i++)
    n += !ch->kids[i].reaped;
  return n;
}

int
sw_launch_find(const sw_launch_children *ch, const char *name)
{
  for (int i = 0; i < ch->n; i++)
    if (!ch->kids[i].joined && strcmp(ch->kids[i].name, name) == 0)
      return i;
  return -1;
}

void
sw_launch_describe_all(const sw_launch_children *ch, char *buf, size_t cap)
{
  size_t n = 0;
  buf[0] = '\0';
  for (int i = 0; i < ch->n && n + 80 < cap; i++) {
    char one[128];
    sw_launch_describe(one, sizeof one, ch->kids[i].status);
    n += (size_t)snprintf(buf + n, cap - n, "%s%s %s", i ? "; " : "", ch->kids[i].name, one);
  }
}

void
sw_launch_stop_all(sw_launch_children *ch, double grace_ms)
{
  /* Children exit on BYE or on the closed connection. */
  double end = sw__now_ms() + grace_ms;
  sw_launch_reap_all(ch, 0);
  while (sw_launch_running(ch) > 0 && sw__now_ms() < end) {
    usleep(5000);
    sw_launch_reap_all(ch, 0);
  }
  for (int i = 0; i < ch->n; i++)
    if (!ch->kids[i].reaped && ch->kids[i].pid > 0)
      kill(ch->kids[i].pid, SIGKILL);
  sw_launch_reap_all(ch, 1);
}

sw_shmring *
sw_launch_take_ring(sw_launch_children *ch, int i)
{
  if (i < 0 || i >= ch->n)
    return NULL;
  sw_shmring *r = ch->kids[i].ring;
  ch->kids[i].ring = NULL;
  return r;
}

void
sw_launch_children_free(sw_launch_children *ch)
{
  for (int i = 0; i < ch->n; i++)
    sw_shmring_free(ch->kids[i].ring);
  free(ch->kids);
  ch->kids = NULL;
  ch->n = ch->cap = 0;
}
