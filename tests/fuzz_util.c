/* fuzz_util.c: the private folder and the checks of the libFuzzer targets. */
#include "fuzz_util.h"

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static char dir[256];   /* the private folder, "" until made */
static char path[512];  /* the last path given out */

static void cleanup(void)
{
    DIR *d = opendir(dir);
    if (d) {
        struct dirent *e;
        while ((e = readdir(d)) != NULL) {
            if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0) continue;
            snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
            unlink(path);
        }
        closedir(d);
    }
    rmdir(dir);
}

static void make_dir(void)
{
    const char *base = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : getenv("TMPDIR");
    if (!base || !*base) base = "/tmp";
    snprintf(dir, sizeof dir, "%s/prt-fuzz-XXXXXX", base);
    if (!mkdtemp(dir)) {
        perror("fuzz: mkdtemp");
        abort();
    }
    atexit(cleanup);
}

const char *fuzz_path(const char *name)
{
    if (!dir[0]) make_dir();
    snprintf(path, sizeof path, "%s/%s", dir, name);
    return path;
}

const char *fuzz_write(const char *name, const uint8_t *data, size_t size)
{
    const char *p = fuzz_path(name);
    FILE *f = fopen(p, "wb");
    fuzz_check(f != NULL, "cannot create the input file");
    fuzz_check(size == 0 || fwrite(data, 1, size, f) == size, "cannot write the input file");
    fuzz_check(fclose(f) == 0, "cannot close the input file");
    return p;
}

void fuzz_remove(const char *name)
{
    unlink(fuzz_path(name));
}

void fuzz_check(bool ok, const char *what)
{
    if (ok) return;
    fprintf(stderr, "fuzz: contract broken: %s\n", what);
    cleanup(); /* abort skips atexit; libFuzzer saves the input from memory */
    abort();
}

bool fuzz_msg_names(const char *msg, const char *prefix)
{
    return msg[0] != '\0' && strncmp(msg, prefix, strlen(prefix)) == 0;
}
