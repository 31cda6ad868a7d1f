/* testutil.h: helpers shared by the cmocka tests (paths to data and programs, temp files). */
#ifndef PRT_TESTUTIL_H
#define PRT_TESTUTIL_H

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

/* Path of a file in data/ (PRT_DATA_DIR) in a static buffer, or NULL when PRT_DATA_DIR is
 * unset. Does not check that the file exists. */
const char *tu_data_path(const char *name);

/* Path of a built program (PRT_BIN_DIR/name) in a static buffer, or NULL when unset. */
const char *tu_bin_path(const char *name);

/* A fresh private temporary directory (mkdtemp) in a static buffer; fails the test on error. */
const char *tu_tmpdir(void);

/* Removes the directory tree dir (made by tu_tmpdir); returns 0 on success. */
int tu_rmtree(const char *dir);

/* dir/name in one of 8 rotating static buffers (so a few may be used in one call). */
const char *tu_path(const char *dir, const char *name);

/* Runs a shell command, captures up to cap-1 bytes of its stdout+stderr into out (NUL
 * terminated) and returns its exit status (or -1 if it could not run). */
int tu_run(const char *cmd, char *out, size_t cap);

/* Writes len bytes to path; fails the test on error. */
void tu_write_file(const char *path, const void *data, size_t len);

#endif
