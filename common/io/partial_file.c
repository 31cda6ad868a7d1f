/* partial_file.c: see partial_file.h. */
#include "partial_file.h"

#include <stdio.h>
#include <sys/stat.h>

void prt_remove_partial(const char *path)
{
    struct stat st;
    if (path && lstat(path, &st) == 0 && S_ISREG(st.st_mode))
        remove(path);
}
