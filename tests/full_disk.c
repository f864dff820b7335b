/* A disk that fills up, for the tests: preloaded (LD_PRELOAD), it makes every write to a file under
 * $FULL_DISK_DIR fail with $FULL_DISK_ERRNO (ENOSPC by default) once $FULL_DISK_BYTES bytes have been
 * written there; with $FULL_DISK_FILES (a shell pattern), only to the files whose name matches it (a disk
 * that fails under one file, at a chosen write). Writes through write, pwrite and sendfile all count.
 * Space reserved ahead (fallocate) is refused as a full disk refuses it: for ENOSPC and EDQUOT when it
 * exceeds what is left; for another errno (EIO) it is granted and the writes fail. With $FULL_DISK_REPORT
 * set, the bytes written there are written to that file at exit (what a run needs); with $FULL_DISK_LOG,
 * the offset and size of every write there are appended to that file, one write a line (where a run's
 * writes fall: which of them extend the file). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <fnmatch.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/sendfile.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

static long long left = -1, spent;
static const char *dir, *files;
static int code = ENOSPC;

static int watched(int fd)
{
    char link[64], path[4096];
    ssize_t n;
    if (left < 0) {
        const char *bytes = getenv("FULL_DISK_BYTES"), *err = getenv("FULL_DISK_ERRNO");
        dir = getenv("FULL_DISK_DIR");
        files = getenv("FULL_DISK_FILES");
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
    if (strncmp(path, dir, n) != 0 || (path[n] != '/' && path[n] != 0))
        return 0;
    return !files || fnmatch(files, strrchr(path, '/') + 1, 0) == 0;
}

static int spend(int fd, size_t n, off_t at)
{
    const char *log = getenv("FULL_DISK_LOG");
    FILE *fh;
    if (!n || !watched(fd))
        return 0;
    if (log && (fh = fopen(log, "a"))) {
        fprintf(fh, "%lld %zu\n", (long long)(at < 0 ? lseek(fd, 0, SEEK_CUR) : at), n);
        fclose(fh);
    }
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
    return spend(fd, n, -1) ? -1 : real(fd, buf, n);
}

ssize_t pwrite(int fd, const void *buf, size_t n, off_t at)
{
    static ssize_t (*real)(int, const void *, size_t, off_t);
    if (!real)
        real = dlsym(RTLD_NEXT, "pwrite");
    return spend(fd, n, at) ? -1 : real(fd, buf, n, at);
}

ssize_t pwrite64(int fd, const void *buf, size_t n, off_t at)
{
    static ssize_t (*real)(int, const void *, size_t, off_t);
    if (!real)
        real = dlsym(RTLD_NEXT, "pwrite64");
    return spend(fd, n, at) ? -1 : real(fd, buf, n, at);
}

/* what a sendfile of n bytes from `in` writes: at most what is left of it (callers ask for more) */
static size_t sent(int in, off_t *at, size_t n)
{
    struct stat st;
    off_t from = at ? *at : lseek(in, 0, SEEK_CUR);
    if (fstat(in, &st) || from < 0 || st.st_size <= from)
        return 0;
    return (size_t)(st.st_size - from) < n ? (size_t)(st.st_size - from) : n;
}

ssize_t sendfile(int out, int in, off_t *at, size_t n)
{
    static ssize_t (*real)(int, int, off_t *, size_t);
    if (!real)
        real = dlsym(RTLD_NEXT, "sendfile");
    return spend(out, sent(in, at, n), -1) ? -1 : real(out, in, at, n);
}

ssize_t sendfile64(int out, int in, off_t *at, size_t n)
{
    static ssize_t (*real)(int, int, off_t *, size_t);
    if (!real)
        real = dlsym(RTLD_NEXT, "sendfile64");
    return spend(out, sent(in, at, n), -1) ? -1 : real(out, in, at, n);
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
