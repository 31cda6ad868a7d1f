/* prt-worker: the worker process. Until the farm lands it only answers --version and --help. */
#include <stdio.h>
#include <string.h>

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-worker --connect ENDPOINT [--threads T]\n"
            "       prt-worker --version\n"
            "Computes occlusion, transfer and image jobs for a prt-coordinator.\n");
}

int main(int argc, char **argv)
{
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--version")) {
            printf("prt-worker %s\n", PRT_VERSION);
            return 0;
        }
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        }
    }
    fprintf(stderr, "prt-worker: the job loop is not built yet (see the farm issue); try --version\n");
    return 2;
}
