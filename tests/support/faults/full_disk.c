/* A full data disk for tests, where no small tmpfs can be mounted (no root, no CAP_SYS_ADMIN).
 *
 * Loaded into the real service with LD_PRELOAD (tests/support/faults/__init__.py builds it with gcc and says
 * how), it stands between the process and libc's write calls. While the file named by
 * TANKSIDE_FAULT_FLAG exists, every write to a file under the directory TANKSIDE_FAULT_DIR fails with
 * -1 and errno ENOSPC, as on a disk with no space left; SQLite then answers "database or disk is full"
 * exactly as on a real one. The test creates and removes the flag file from outside the process to fill
 * and free the "disk". Everything else (other files, sockets, pipes, the flag file off) passes through
 * unchanged to the next definition (libc's), found with dlsym(RTLD_NEXT, ...).
 *
 * Intercepted: write, pwrite(64), writev, pwritev(64), fallocate(64), posix_fallocate(64): what SQLite,
 * HDF5 and Python call to put bytes in a file (checked with strace and objdump -T on their libraries).
 * Not intercepted, because a full tmpfs does not refuse them either: ftruncate (growth makes a sparse
 * file), fsync/fdatasync (the data was refused at write; a file system with delayed allocation may also
 * refuse an fsync, not modelled here). Not reachable by any preload: writes through mmap (SQLite's -shm
 * file) and libc's internal writes behind fwrite (none of the service's data files use stdio).
 *
 * Build: gcc -shared -fPIC -O2 -o full_disk.so full_disk.c -ldl
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <sys/uio.h>
#include <unistd.h>

static char fault_dir[PATH_MAX];  /* the "disk": TANKSIDE_FAULT_DIR resolved, without a trailing '/' */
static const char *fault_flag;    /* TANKSIDE_FAULT_FLAG: while this file exists, the disk is full */

__attribute__((constructor)) static void read_settings(void) {
    const char *dir = getenv("TANKSIDE_FAULT_DIR");
    fault_flag = getenv("TANKSIDE_FAULT_FLAG");
    /* /proc/self/fd/N links to the resolved path, so compare against the resolved directory */
    if (dir == NULL || fault_flag == NULL || realpath(dir, fault_dir) == NULL)
        fault_dir[0] = '\0';  /* not configured: pass everything through */
}

/* True if a write to `fd` must fail now: the flag file exists and fd is a file under the fault dir.
 * Only access() and readlink() are called here, never a write, so this cannot recurse. */
static int disk_full_for(int fd) {
    char link[64], path[PATH_MAX];
    size_t n = strlen(fault_dir);
    if (n == 0 || access(fault_flag, F_OK) != 0)
        return 0;
    snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
    ssize_t len = readlink(link, path, sizeof path - 1);
    if (len < 0 || (size_t)len < n)
        return 0;  /* not a path (socket:[...], pipe:[...]) or shorter than the dir */
    path[len] = '\0';
    return strncmp(path, fault_dir, n) == 0 && (path[n] == '/' || path[n] == '\0');
}

/* -1 with errno ENOSPC: what a write call answers on a disk with no space left */
static int refuse(void) {
    errno = ENOSPC;
    return -1;
}

/* Each wrapper looks up the next definition of its name (libc's) on its first call; two threads that
 * race there store the same pointer. A write of 0 bytes needs no space and passes. */

ssize_t write(int fd, const void *buf, size_t count) {
    static ssize_t (*next)(int, const void *, size_t);
    if (!next) next = dlsym(RTLD_NEXT, "write");
    if (count > 0 && disk_full_for(fd)) return refuse();
    return next(fd, buf, count);
}

ssize_t pwrite(int fd, const void *buf, size_t count, off_t offset) {
    static ssize_t (*next)(int, const void *, size_t, off_t);
    if (!next) next = dlsym(RTLD_NEXT, "pwrite");
    if (count > 0 && disk_full_for(fd)) return refuse();
    return next(fd, buf, count, offset);
}

ssize_t pwrite64(int fd, const void *buf, size_t count, off64_t offset) {
    static ssize_t (*next)(int, const void *, size_t, off64_t);
    if (!next) next = dlsym(RTLD_NEXT, "pwrite64");
    if (count > 0 && disk_full_for(fd)) return refuse();
    return next(fd, buf, count, offset);
}

ssize_t writev(int fd, const struct iovec *iov, int iovcnt) {
    static ssize_t (*next)(int, const struct iovec *, int);
    if (!next) next = dlsym(RTLD_NEXT, "writev");
    if (iovcnt > 0 && disk_full_for(fd)) return refuse();
    return next(fd, iov, iovcnt);
}

ssize_t pwritev(int fd, const struct iovec *iov, int iovcnt, off_t offset) {
    static ssize_t (*next)(int, const struct iovec *, int, off_t);
    if (!next) next = dlsym(RTLD_NEXT, "pwritev");
    if (iovcnt > 0 && disk_full_for(fd)) return refuse();
    return next(fd, iov, iovcnt, offset);
}

ssize_t pwritev64(int fd, const struct iovec *iov, int iovcnt, off64_t offset) {
    static ssize_t (*next)(int, const struct iovec *, int, off64_t);
    if (!next) next = dlsym(RTLD_NEXT, "pwritev64");
    if (iovcnt > 0 && disk_full_for(fd)) return refuse();
    return next(fd, iov, iovcnt, offset);
}

/* fallocate reserves space (refused like a write); punching or collapsing a range frees it (passes) */
#define FREES_SPACE (FALLOC_FL_PUNCH_HOLE | FALLOC_FL_COLLAPSE_RANGE)

int fallocate(int fd, int mode, off_t offset, off_t len) {
    static int (*next)(int, int, off_t, off_t);
    if (!next) next = dlsym(RTLD_NEXT, "fallocate");
    if (!(mode & FREES_SPACE) && len > 0 && disk_full_for(fd)) return refuse();
    return next(fd, mode, offset, len);
}

int fallocate64(int fd, int mode, off64_t offset, off64_t len) {
    static int (*next)(int, int, off64_t, off64_t);
    if (!next) next = dlsym(RTLD_NEXT, "fallocate64");
    if (!(mode & FREES_SPACE) && len > 0 && disk_full_for(fd)) return refuse();
    return next(fd, mode, offset, len);
}

/* posix_fallocate returns the error number instead of setting errno */
int posix_fallocate(int fd, off_t offset, off_t len) {
    static int (*next)(int, off_t, off_t);
    if (!next) next = dlsym(RTLD_NEXT, "posix_fallocate");
    if (len > 0 && disk_full_for(fd)) return ENOSPC;
    return next(fd, offset, len);
}

int posix_fallocate64(int fd, off64_t offset, off64_t len) {
    static int (*next)(int, off64_t, off64_t);
    if (!next) next = dlsym(RTLD_NEXT, "posix_fallocate64");
    if (len > 0 && disk_full_for(fd)) return ENOSPC;
    return next(fd, offset, len);
}
