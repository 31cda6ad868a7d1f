/* fuzz_util.h: what the libFuzzer targets (tests/fuzz_NAME.c) share: a private temporary
 * folder, emptied and removed at exit, the input written there as a file, and a check that
 * stops the run on a broken contract (libFuzzer then saves the input as a crash). */
#ifndef PRT_FUZZ_UTIL_H
#define PRT_FUZZ_UTIL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* The path of file name in the private folder (created on the first call, in /dev/shm when
 * writable, else $TMPDIR or /tmp). Valid until the next call. Aborts if it cannot be made. */
const char *fuzz_path(const char *name);

/* Writes the size bytes of data to file name in the private folder and returns its path
 * (as fuzz_path). Aborts if it cannot be written. */
const char *fuzz_write(const char *name, const uint8_t *data, size_t size);

/* Removes file name from the private folder if it is there. This function can't fail. */
void fuzz_remove(const char *name);

/* Aborts, printing what, unless ok: the target's contract with the code under test. */
void fuzz_check(bool ok, const char *what);

/* Whether msg is a non-empty message that starts with prefix (a file's path, a name). */
bool fuzz_msg_names(const char *msg, const char *prefix);

#endif
