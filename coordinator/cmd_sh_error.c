/* cmd_sh_error.c: the sh-error study command (placeholder until the SH core lands). */
#include "commands.h"

#include <stdio.h>

int cmd_sh_error(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    fprintf(stderr, "sh-error: not built yet\n");
    return 1;
}
