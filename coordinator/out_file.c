/* out_file.c: see out_file.h. */
#include "out_file.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

prt_rc_t out_file_begin(out_file_t *o, const char *path, prt_err_t *err)
{
    struct stat st;
    memset(o, 0, sizeof *o);
    mode_t mask = umask(0);
    umask(mask);
    o->mode = (int)(0666 & ~mask);
    snprintf(o->target, sizeof o->target, "%s", path);
    if (stat(path, &st) == 0) {
        if (!S_ISREG(st.st_mode)) { /* a device or a FIFO: written as it is */
            snprintf(o->temp, sizeof o->temp, "%s", path);
            return PRT_OK;
        }
        o->mode = (int)(st.st_mode & 07777);
        if (!realpath(path, o->target))
            return prt_err_set(err, PRT_ERR_IO, "%s: %s", path, strerror(errno));
    }
    if (snprintf(o->temp, sizeof o->temp, "%s.part-XXXXXX", o->target) >= (int)sizeof o->temp)
        return prt_err_set(err, PRT_ERR_IO, "%s: the name is too long", path);
    int fd = mkstemp(o->temp);
    if (fd < 0)
        return prt_err_set(err, PRT_ERR_IO, "%s: cannot write beside it: %s", path,
                           strerror(errno));
    int bad = fchmod(fd, (mode_t)o->mode);
    close(fd);
    o->renamed = 1;
    if (bad) {
        prt_rc_t rc = prt_err_set(err, PRT_ERR_IO, "%s: %s", path, strerror(errno));
        return out_file_end(o, rc, err);
    }
    return PRT_OK;
}

prt_rc_t out_file_end(out_file_t *o, prt_rc_t rc, prt_err_t *err)
{
    if (!o->renamed) return rc;
    o->renamed = 0;
    if (rc == PRT_OK && rename(o->temp, o->target) != 0)
        rc = prt_err_set(err, PRT_ERR_IO, "%s: cannot move %s into place: %s", o->target,
                         o->temp, strerror(errno));
    if (rc != PRT_OK) remove(o->temp);
    return rc;
}
