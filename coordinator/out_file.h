/* out_file.h: an output file written whole or not at all. It is written under a unique
 * temporary name beside it and renamed into place at the end, so a reader never sees half a
 * file, a failed write leaves the old file as it was, and two commands writing the same
 * output never interleave (the last to finish wins). docs/operations.md, "Outputs". */
#ifndef PRT_OUT_FILE_H
#define PRT_OUT_FILE_H

#include "prt_error.h"

#include <limits.h>

/* One output being written. */
typedef struct out_file {
    char target[PATH_MAX];    /* the file replaced at the end: the output, or what its
                                 symbolic link names */
    char temp[PATH_MAX + 16]; /* the name written: the temporary, or the output itself when it
                                 is not a regular file (/dev/null, a FIFO: written directly) */
    int mode;                 /* permissions the file gets: the old file's, else 0666 & ~umask */
    int renamed;              /* 1 when temp is a temporary to rename into target */
} out_file_t;

/* Prepares the writing of path: creates the temporary (PATH.part-XXXXXX beside the target)
 * and fills *o; write to o->temp. PRT_OK or PRT_ERR_IO naming path. */
prt_rc_t out_file_begin(out_file_t *o, const char *path, prt_err_t *err);

/* Ends the writing: with rc PRT_OK moves the temporary into place (PRT_ERR_IO if that fails),
 * otherwise removes it, keeping rc. Returns the final code. */
prt_rc_t out_file_end(out_file_t *o, prt_rc_t rc, prt_err_t *err);

#endif
