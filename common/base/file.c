/* file.c: opening input files (regular files only; see sw_file.h), and the
 * test of a file name's extension. */
#include "sw_file.h"

#include <errno.h>
#include <fcntl.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

static const char *
sw__file_kind(mode_t m)
{
  if (S_ISDIR(m)) return "is a directory";
  if (S_ISFIFO(m)) return "is a FIFO (named pipe), not a regular file";
  if (S_ISSOCK(m)) return "is a socket, not a regular file";
  if (S_ISCHR(m) || S_ISBLK(m)) return "is a device, not a regular file";
  return "is not a regular file";
}

int
sw_file_open_read(FILE **out, const char *path, const char *what, sw_diag *diag)
{
  *out = NULL;
  const char *sep = what != NULL && what[0] != '\0' ? " " : "";
  if (what == NULL)
    what = "";
  /* O_NONBLOCK: opening a FIFO for reading would otherwise wait for a
   * writer, possibly forever; the check below needs the descriptor. */
  int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) {
    int e = errno;
    return sw_diag_set(diag, e == ENOENT ? SW_ENOTFOUND : SW_EIO, "%s: cannot open%s%s: %s",
                       path, sep, what, strerror(e));
  }
  struct stat st;
  if (fstat(fd, &st) != 0) {
    int e = errno;
    close(fd);
    return sw_diag_set(diag, SW_EIO, "%s: cannot open%s%s: %s", path, sep, what, strerror(e));
  }
  if (!S_ISREG(st.st_mode)) {
    close(fd);
    return sw_diag_set(diag, SW_EIO, "%s: cannot open%s%s: %s", path, sep, what,
                       sw__file_kind(st.st_mode));
  }
  int fl = fcntl(fd, F_GETFL);
  if (fl < 0 || fcntl(fd, F_SETFL, fl & ~O_NONBLOCK) != 0) {
    int e = errno;
    close(fd);
    return sw_diag_set(diag, SW_EIO, "%s: cannot open%s%s: %s", path, sep, what, strerror(e));
  }
  FILE *f = fdopen(fd, "rb");
  if (f == NULL) {
    int e = errno;
    close(fd);
    return sw_diag_set(diag, e == ENOMEM ? SW_ENOMEM : SW_EIO, "%s: cannot open%s%s: %s", path,
                       sep, what, strerror(e));
  }
  *out = f;
  return 0;
}

int
sw_file_has_ext(const char *path, const char *ext)
{
  size_t n = strlen(path), e = strlen(ext);
  return n > e && strcasecmp(path + n - e, ext) == 0;
}
