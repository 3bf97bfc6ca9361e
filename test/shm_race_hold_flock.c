/* LD_PRELOAD shim for test_shm_race.py: freeze a participant inside Fast DDS's port creation.
 *
 * The SHIM_NTH-th (default 1st) exclusive flock() a process takes on the lock file
 * "/dev/shm/fastrtps_port<SHIM_PORT>_el" first writes the file's path to $SHIM_DIR/reached, then
 * waits until $SHIM_DIR/go exists, then takes the lock. For port 7000 the 1st such flock is Fast
 * DDS's own zombie test (SharedMemGlobal::Port::is_zombie) and the 2nd is the new port's own
 * read-exclusive lock (init_port), taken while the process holds the port's named mutex: holding
 * the 2nd is a participant that is slow (or descheduled) half-way through creating its port.
 * Nothing else is changed. Build: cc -shared -fPIC -o hold_flock.so shm_race_hold_flock.c -ldl
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <unistd.h>

static int held = 0;
static int seen = 0;

int flock(int fd, int op) {
    static int (*real)(int, int) = NULL;
    if (!real) real = (int (*)(int, int))dlsym(RTLD_NEXT, "flock");
    const char *dir = getenv("SHIM_DIR");
    const char *port = getenv("SHIM_PORT");
    if (dir && port && !held && (op & LOCK_EX)) {
        char link[64], path[512] = {0}, want[128], f[600];
        snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
        snprintf(want, sizeof want, "/fastrtps_port%s_el", port);
        ssize_t n = readlink(link, path, sizeof path - 1);
        size_t w = strlen(want);
        if (n >= (ssize_t)w && strcmp(path + n - w, want) == 0) {
            const char *nth = getenv("SHIM_NTH");
            if (++seen >= (nth ? atoi(nth) : 1)) {
                held = 1;
                snprintf(f, sizeof f, "%s/reached", dir);
                FILE *o = fopen(f, "w");
                if (o) { fprintf(o, "%s\n", path); fclose(o); }
                snprintf(f, sizeof f, "%s/go", dir);
                while (access(f, F_OK) != 0) usleep(10000);
            }
        }
    }
    return real(fd, op);
}
