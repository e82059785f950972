/* sw_exit.h: the exit statuses of bin/coordinator and bin/worker. */
#ifndef SW_EXIT_H
#define SW_EXIT_H

/* 0 success, 1 a failure (unreadable file, bad data, lost connection), 2 a
 * usage error (unknown option, bad value). */
enum { SW_EXIT_OK = 0, SW_EXIT_FAIL = 1, SW_EXIT_USAGE = 2 };

#endif
