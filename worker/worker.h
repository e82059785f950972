/* worker/worker.h: what the files of bin/worker share (private to worker/).
 *
 * main.c runs the conversation with the coordinator and the message loop;
 * options.c parses the command line and logs; link.c connects to the
 * coordinator and writes to it; heartbeat.c is the heartbeat thread and the
 * peer timeout.  One sw_worker holds the state of the process.
 */
#ifndef SW_WORKER_WORKER_H
#define SW_WORKER_WORKER_H

#include <pthread.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "sw_auth.h"
#include "sw_error.h"
#include "sw_proto.h"
#include "sw_wengine.h"

#include "peers.h"

#define SW_WORKER_CONNECT_MS 10000      /* connect() to the coordinator */
#define SW_WORKER_HANDSHAKE_MS 15000    /* from connected to AUTH_OK */
#define SW_WORKER_SEND_TIMEOUT_S 60     /* a coordinator that stops reading */
#define SW_WORKER_READ_CHUNK (256 * 1024)
/* The largest payload this connection accepts: the largest inflated body
 * the protocol allows, plus room for a message's fixed fields.  The per-type
 * maxima (sw_wire_max_payload) are tighter for every type but ROWS. */
#define SW_WORKER_CONN_CAP (SW_PROTO_MAX_RAW + 64 * 1024)

typedef struct sw_worker_opts {
  const char *connect;
  char name[SW_PROTO_NAME_MAX + 1];
  int threads;          /* 0: what the CPU quota and affinity allow (sw_cpus_allowed) */
  double slow;
  int heartbeat_ms;
  int peer_timeout_ms;  /* 0: never give up on a silent coordinator */
  int strip_level;      /* zlib level of strips, -1: by the link (0 on loopback, else 1),
                           or SW_PROTO_LEVEL_RAW, SW_PROTO_LEVEL_RUNS */
  int shm_fd;           /* the coordinator's strip ring (sw_shmring.h), -1: none */
  int verbose;
} sw_worker_opts;

typedef struct sw_worker {
  sw_worker_opts o;
  int fd;
  char secret[SW_AUTH_SECRET_MAX + 1];
  int secret_len;
  sw_wengine *engine;
  sw_shmring *ring;    /* --shm-fd's, mapped; NULL: strips go over TCP */
  sw_peers *peers;     /* NULL until authenticated, or when it cannot listen */
  sw_msgbuf peer_msg;
  sw_proto_conn conn;
  uint8_t nonce[SW_PROTO_NONCE_SIZE];        /* ours, sent in HELLO */
  uint8_t coord_nonce[SW_PROTO_NONCE_SIZE];  /* the coordinator's, from CHALLENGE */
  sw_proto_stream stream;
  sw_msgbuf out;
  uint8_t *rbuf;
  /* Heartbeats come from a thread (sw__hb_main), so that they go on while
   * this one renders a FRAME or inflates ROWS: the coordinator's silence
   * rule holds for a busy worker too.  hb_lock guards the fields below it
   * up to last_rx; wlock serialises writes to fd. */
  pthread_mutex_t hb_lock, wlock;
  pthread_cond_t hb_cond;
  pthread_t hb_thread;
  int hb_started;
  int hb_on;           /* authenticated: heartbeats go */
  int hb_stop;
  int timed_out;       /* the peer timeout shut the socket down */
  int rx_queued;       /* bytes unread in fd at the thread's last look */
  double peer_time;    /* the coordinator's last heartbeat time, for the echo */
  double next_hb;      /* when the next heartbeat is due */
  double last_rx;      /* when the last byte arrived */
  double deadline;     /* the handshake's end */
  int done;            /* set with the exit status once the conversation is over */
  int status;
} sw_worker;

/* options.c: logging.  sw__log_name prefixes every line once known;
 * sw__info prints only with --verbose (sw__verbose). */
extern char sw__log_name[SW_PROTO_NAME_MAX + 1];
extern int sw__verbose;
/* Errors are always printed; events only with --verbose. */
void sw__err(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;
void sw__info(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;

/* options.c: the command line.  Returns -1 to go on, or an exit status. */
int sw__parse_args(sw_worker_opts *o, int argc, char **argv);

/* link.c: the coordinator's socket. */
int sw__connect(const char *addr, int timeout_ms, sw_diag *d);
int sw__loopback(int fd);
int sw__write_all(int fd, const sw_msgbuf *b, sw_diag *d);
int sw__encode_error(sw_msgbuf *b, uint32_t id, int code, const char *text, sw_diag *d);
int sw__flush(sw_worker *w, sw_diag *d);

/* heartbeat.c: the heartbeat thread's body (pthread_create's start). */
void *sw__hb_main(void *arg);

#endif
