/* A disk that fills up, for the tests: preloaded (LD_PRELOAD), it makes every write to a file under
 * $FULL_DISK_DIR fail with $FULL_DISK_ERRNO (ENOSPC by default) once $FULL_DISK_BYTES bytes have been
 * written there. Space reserved ahead (fallocate) is refused as a full disk refuses it: for ENOSPC and
 * EDQUOT when it exceeds what is left; for another errno (EIO) it is granted and the writes fail. With
 * $FULL_DISK_REPORT set, the bytes written there are written to that file at exit (what a run needs). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <unistd.h>

static long long left = -1, spent;
static const char *dir;
static int code = ENOSPC;

static int watched(int fd)
{
    char link[64], path[4096];
    ssize_t n;
    if (left < 0) {
        const char *bytes = getenv("FULL_DISK_BYTES"), *err = getenv("FULL_DISK_ERRNO");
        dir = getenv("FULL_DISK_DIR");
        if (!bytes || !dir)
            return 0;
        left = atoll(bytes);
        if (err)
            code = atoi(err);
    }
    snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
    n = readlink(link, path, sizeof path - 1);
    if (n <= 0)
        return 0;
    path[n] = 0;
    n = (ssize_t)strlen(dir);
    return strncmp(path, dir, n) == 0 && (path[n] == '/' || path[n] == 0);
}

static int spend(int fd, size_t n)
{
    if (!watched(fd))
        return 0;
    if ((long long)n > left) {
        left = 0;
        errno = code;
        return -1;
    }
    left -= (long long)n;
    spent += (long long)n;
    return 0;
}

__attribute__((destructor)) static void report(void)
{
    const char *path = getenv("FULL_DISK_REPORT");
    FILE *fh;
    if (path && spent && (fh = fopen(path, "w"))) {      /* not MPI's helper processes, which write nothing */
        fprintf(fh, "%lld\n", spent);
        fclose(fh);
    }
}

ssize_t write(int fd, const void *buf, size_t n)
{
    static ssize_t (*real)(int, const void *, size_t);
    if (!real)
        real = dlsym(RTLD_NEXT, "write");
    return spend(fd, n) ? -1 : real(fd, buf, n);
}

ssize_t pwrite(int fd, const void *buf, size_t n, off_t at)
{
    static ssize_t (*real)(int, const void *, size_t, off_t);
    if (!real)
        real = dlsym(RTLD_NEXT, "pwrite");
    return spend(fd, n) ? -1 : real(fd, buf, n, at);
}

ssize_t pwrite64(int fd, const void *buf, size_t n, off_t at)
{
    static ssize_t (*real)(int, const void *, size_t, off_t);
    if (!real)
        real = dlsym(RTLD_NEXT, "pwrite64");
    return spend(fd, n) ? -1 : real(fd, buf, n, at);
}

int fallocate(int fd, int mode, off_t at, off_t n)
{
    static int (*real)(int, int, off_t, off_t);
    if (!real)
        real = dlsym(RTLD_NEXT, "fallocate");
    if (watched(fd) && (code == ENOSPC || code == EDQUOT) && (long long)n > left) {
        errno = code;
        return -1;
    }
    return real(fd, mode, at, n);
}
