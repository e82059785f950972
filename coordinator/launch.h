/* launch.h: starting bin/worker processes for the coordinator.
 *
 * A worker is started with the shared secret on its standard input (a pipe
 * holding the secret's line, then end of file), never on a command line
 * that `ps` shows.  Locally the worker binary is executed directly; on a lab
 * machine it is `ssh -o BatchMode=yes [-l USER] -- HOST 'PATH' '--connect'
 * ...`, whose standard input ssh forwards to the remote worker.  No shell
 * runs on this side: every process gets an argv array, and the one string
 * that the remote shell sees is built of single-quoted words from validated
 * parts.  Standard output and error are inherited.  A child that cannot be
 * executed exits 127 and the launcher reports why (through a close-on-exec
 * status pipe), so a wrong --worker-path fails at once with a clear error.
 *
 * Every function here may be called from a program with other threads: the
 * child runs only async-signal-safe calls between fork and exec.  Nothing
 * here depends on the rest of the coordinator.
 *
 * sw_launch_children is the cluster's table of the workers it started: it
 * reaps them, says how a lost one ended, starts a lost local one again
 * (respawn), and stops them all at the end.
 */
#ifndef SW_LAUNCH_H
#define SW_LAUNCH_H

#include <stddef.h>
#include <sys/types.h>

#include "hosts.h"
#include "sw_error.h"
#include "sw_shmring.h"
#include "sw_wire.h"

/* Starts argv[0] (a path, or a name looked up in $PATH) with argv and the
 * secret's line on its standard input.  *pid is the child. */
int sw_launch_argv(pid_t *pid, char *const argv[], const char *secret, sw_diag *diag);
/* The same, the child also inheriting keep_fd (> 2; -1: none), whose
 * close-on-exec is cleared in the child only. */
int sw_launch_argv_keep(pid_t *pid, char *const argv[], const char *secret, int keep_fd,
                        sw_diag *diag);

/* What every worker we start is told about liveness: a heartbeat every
 * 100 ms, also while it renders (the coordinator's silence rule drops one
 * silent for 500 ms), and to exit after 4 s without a byte from us (we
 * heartbeat every 100 ms), so that a worker cut off by a partition, and
 * its ssh session, go on their own. */
#define SW_LAUNCH_WORKER_HEARTBEAT_MS "100"
#define SW_LAUNCH_PEER_TIMEOUT_MS "4000"

/* Starts a local worker: WORKER_PATH --connect CONNECT --heartbeat-ms 100
 * --peer-timeout-ms 4000 [--name NAME] [--threads K] [--slow F].  name NULL:
 * the worker's default (hostname:pid); threads <= 0: all cores; slow <= 1:
 * not slowed. */
int sw_launch_local(pid_t *pid, const char *worker_path, const char *connect,
                    const char *name, int threads, double slow, const char *secret,
                    sw_diag *diag);
/* The same with a strip ring's fd (sw_shmring.h; > 2, -1: none) inherited
 * and named by --shm-fd FD. */
int sw_launch_local_shm(pid_t *pid, const char *worker_path, const char *connect,
                        const char *name, int threads, double slow, int shm_fd,
                        const char *secret, sw_diag *diag);

/* Starts worker number `slot` of host h over ssh:
 *   ssh -o BatchMode=yes [-l USER] -- HOST 'REMOTE_PATH' '--connect' 'CONNECT'
 *       '--heartbeat-ms' '100' '--peer-timeout-ms' '4000' '--name' 'HOST#SLOT'
 *       ['--threads' 'K']
 * The ssh binary is $SHEARWARP_SSH when set, else "ssh" from $PATH.  The
 * host, the user, CONNECT and REMOTE_PATH are checked first (SW_EINVAL). */
int sw_launch_ssh(pid_t *pid, const sw_host *h, int slot, const char *remote_worker_path,
                  const char *connect, int threads, const char *secret, sw_diag *diag);

/* Reaps pid: wait != 0 blocks until it ends.  Returns 1 with the raw wait
 * status in *status (WIFEXITED, ...) once it has ended, 0 when it is still
 * running (wait == 0 only), or SW_ENOTFOUND when pid is not our child. */
int sw_launch_reap(pid_t pid, int *status, int wait);
/* "exited with status 1", "killed by signal 9 (Killed)". */
void sw_launch_describe(char *buf, size_t cap, int status);

/* The default --remote-worker: the absolute path of "worker" beside the
 * running coordinator (realpath of /proc/self/exe's folder), for hosts
 * that see the same file system path (a shared home or an identical
 * install); SW_ENOTFOUND asking for --remote-worker when it cannot tell. */
int sw_launch_self_worker(char *out, size_t cap, sw_diag *diag);

/* The worker binary to run: `option` (the coordinator's --worker-path) when
 * set, else $SHEARWARP_WORKER when set, else "worker" beside the running
 * executable (/proc/self/exe).  Fails with SW_ENOTFOUND, naming the path
 * and where it came from, when that is not an executable file. */
int sw_launch_worker_path(char *out, size_t cap, const char *option, sw_diag *diag);

typedef struct sw_launch_child {
  pid_t pid;
  int reaped;
  int status;       /* its wait status, once reaped */
  int joined;       /* its connection has joined (the cluster's to set) */
  int local;        /* started by sw_launch_spawn, so it can be respawned */
  double slow;
  /* Its strip ring (sw_shmring.h), owned here until its connection takes
   * it (sw_launch_take_ring); NULL: its strips go over TCP. */
  sw_shmring *ring;
  char name[SW_PROTO_NAME_MAX + 1];
} sw_launch_child;

typedef struct sw_launch_children {
  sw_launch_child *kids;    /* by launch index */
  int n, cap;
  char worker_path[4096];   /* the local worker binary (sw_launch_worker_path) */
  const char *connect;      /* what workers connect to (borrowed) */
  const char *secret;       /* the shared secret (borrowed) */
  int threads;              /* each local worker's threads; 0: cores / workers */
  int workers;              /* local workers planned, for that share */
  int respawn;              /* start a lost local worker again */
  int quiet;                /* no notes on stderr (losses are still said) */
  int closing;              /* stopping: losses are neither said nor respawned */
  int shm;                  /* each local worker gets a strip ring (--transport shm|auto) */
  size_t shm_size;          /* its data bytes; 0: SW_SHMRING_SIZE */
} sw_launch_children;

/* Starts one more local worker, "local#I" (slow >= 1) at the next launch
 * index I, which it returns; or an error. */
int sw_launch_spawn(sw_launch_children *ch, double slow, sw_diag *diag);
/* Starts a worker over ssh on every slot of hosts[0..n), named HOST#SLOT;
 * a host that cannot be started is said on stderr and skipped.  *started
 * counts them; SW_EIO when none was. */
int sw_launch_spawn_hosts(sw_launch_children *ch, const sw_host *hosts, size_t n,
                          const char *remote_worker, int *started, sw_diag *diag);
/* Reaps the children that have ended (wait: blocks for each), saying how a
 * lost one ended and respawning a lost local one when asked to. */
void sw_launch_reap_all(sw_launch_children *ch, int wait);
/* Children not yet reaped. */
int sw_launch_running(const sw_launch_children *ch);
/* The launch index of the child named name that has not joined, or -1. */
int sw_launch_find(const sw_launch_children *ch, const char *name);
/* "NAME how; NAME how" for every child, into buf (for "all exited"). */
void sw_launch_describe_all(const sw_launch_children *ch, char *buf, size_t cap);
/* Waits up to grace_ms for every child to exit, kills what is left and
 * reaps it. */
void sw_launch_stop_all(sw_launch_children *ch, double grace_ms);
/* Child i's strip ring, now the caller's (NULL: none, or taken). */
sw_shmring *sw_launch_take_ring(sw_launch_children *ch, int i);
void sw_launch_children_free(sw_launch_children *ch);

#endif
