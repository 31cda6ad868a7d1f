/* partial_file.h: removing what a writer left of a file it failed to finish. Only a regular
 * file is removed: an output such as /dev/null, a device or a FIFO is left alone. */
#ifndef PRT_PARTIAL_FILE_H
#define PRT_PARTIAL_FILE_H

#ifdef __cplusplus
extern "C" {
#endif

/* Removes path when it names a regular file (not through a symbolic link); does nothing
 * otherwise or for NULL. This function can't fail (a failed removal is ignored). */
void prt_remove_partial(const char *path);

#ifdef __cplusplus
}
#endif

#endif
