/* cmd_keygen.c: `prt-coordinator keygen NAME`: a CURVE key pair for a coordinator or a
 * worker (--curve-secret, --curve-allow, --curve-server). */
#include "commands.h"

#include <czmq.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

int cmd_keygen(int argc, char **argv)
{
    if (argc != 2 || argv[1][0] == '-') {
        fprintf(argc == 2 && (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) ? stdout : stderr,
                "usage: prt-coordinator keygen NAME\n"
                "Writes a CURVE key pair: NAME (the public key, to give to the other side: a\n"
                "worker's into the coordinator's --curve-allow folder, the coordinator's to\n"
                "prt-worker --curve-server) and NAME_secret (mode 0600, for --curve-secret).\n");
        return argc == 2 && (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) ? 0 : 2;
    }
    const char *name = argv[1];
    char secret[4096];
    if (snprintf(secret, sizeof secret, "%s_secret", name) >= (int)sizeof secret) {
        fprintf(stderr, "prt-coordinator keygen: %s: name too long\n", name);
        return 2;
    }
    if (zsys_file_exists(name) || zsys_file_exists(secret)) {
        fprintf(stderr, "prt-coordinator keygen: %s or %s exists already; not overwritten\n", name,
                secret);
        return 1;
    }
    zsys_handler_set(NULL);
    zcert_t *cert = zcert_new();
    int code = 1;
    if (!cert) {
        fprintf(stderr, "prt-coordinator keygen: cannot make a key pair\n");
        return 1;
    }
    mode_t old = umask(077);
    int rc = zcert_save_secret(cert, secret);
    umask(old);
    if (rc == 0) rc = zcert_save_public(cert, name);
    if (rc != 0) {
        fprintf(stderr, "prt-coordinator keygen: cannot write %s / %s\n", name, secret);
        remove(secret); /* neither existed before: leave no half of the pair */
        remove(name);
        goto done;
    }
    chmod(secret, 0600);
    printf("keygen: public=%s secret=%s\n", name, secret);
    code = 0;
done:
    zcert_destroy(&cert);
    return code;
}

