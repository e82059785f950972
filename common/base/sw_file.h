/* sw_file.h: opening the files a user names, for reading.
 *
 * Every input file (volume headers and data, transfer functions, hosts
 * files, cached references) is opened here, so that one rule holds for all
 * of them: only a regular file is read.  A FIFO, a device or a socket would
 * block the open or the read forever (or never end), and a directory reads
 * as nothing; each is refused with a message instead.
 */
#ifndef SW_FILE_H
#define SW_FILE_H

#include <stdio.h>

#include "sw_error.h"

/* Opens path for binary reading.  The open itself cannot block (it is made
 * non-blocking, then the descriptor is checked with fstat and made blocking
 * again), so a FIFO without a writer is refused at once.  On failure *out is
 * NULL and diag reads "PATH: cannot open WHAT: why" (`what` is e.g. "data
 * file"; NULL or "" leaves it out): SW_ENOTFOUND when it does not exist,
 * SW_EIO when it cannot be opened or is not a regular file. */
int sw_file_open_read(FILE **out, const char *path, const char *what, sw_diag *diag);

/* 1 when path ends in ext (which includes the dot, ".png") after at least
 * one other character, ignoring ASCII case; else 0.  Every choice made by a
 * file's name (the volume readers, the image writers, the commands' output
 * paths) is made with this one test. */
int sw_file_has_ext(const char *path, const char *ext);

#endif
