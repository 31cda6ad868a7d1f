/* prt-coordinator: the one program a user runs. Dispatches to a subcommand. */
#include "commands.h"

#include <stdio.h>
#include <string.h>

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator COMMAND [options]\n"
            "\n"
            "commands:\n"
            "  bake       occlusion bits of a mesh and their SH coefficients (from which the\n"
            "             transfer matrices follow), through workers, into the cache\n"
            "  render     an image of a mesh lit by an environment map with self-shadowing:\n"
            "             bake, trace through workers, shade, EXR layers and PNG\n"
            "  cache      ls | verify | digest: what the cache holds\n"
            "  keygen     a CURVE key pair for --curve-secret / --curve-allow / --curve-server\n"
            "  status     stage, progress and workers of a running bake (bake --status)\n"
            "  reference  the ground truth of a render: the light integrated at every shaded\n"
            "             point without spherical harmonics, through workers\n"
            "  study      the SH images against the reference degree by degree: a table and\n"
            "             a plot of the relative errors\n"
            "  compare    relative error, PSNR and a heatmap of one render's layer against a\n"
            "             reference's\n"
            "  export-matrices  the transfer matrices of a vertex range, from the cache, as .npy\n"
            "  sh-error   study how well sampling patterns and projection methods reproduce a\n"
            "             function on the sphere in spherical harmonics\n"
            "  version    print the version\n"
            "\n"
            "prt-coordinator COMMAND --help shows a command's options.\n");
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    const char *cmd = argv[1];
    if (!strcmp(cmd, "--help") || !strcmp(cmd, "-h") || !strcmp(cmd, "help")) {
        usage(stdout);
        return 0;
    }
    if (!strcmp(cmd, "--version") || !strcmp(cmd, "version")) {
        printf("prt-coordinator %s\n", PRT_VERSION);
        return 0;
    }
    if (!strcmp(cmd, "bake"))
        return cmd_bake(argc - 1, argv + 1);
    if (!strcmp(cmd, "render"))
        return cmd_render(argc - 1, argv + 1);
    if (!strcmp(cmd, "cache"))
        return cmd_cache(argc - 1, argv + 1);
    if (!strcmp(cmd, "keygen"))
        return cmd_keygen(argc - 1, argv + 1);
    if (!strcmp(cmd, "status"))
        return cmd_status(argc - 1, argv + 1);
    if (!strcmp(cmd, "reference"))
        return cmd_reference(argc - 1, argv + 1);
    if (!strcmp(cmd, "study"))
        return cmd_study(argc - 1, argv + 1);
    if (!strcmp(cmd, "compare"))
        return cmd_compare(argc - 1, argv + 1);
    if (!strcmp(cmd, "export-matrices"))
        return cmd_export_matrices(argc - 1, argv + 1);
    if (!strcmp(cmd, "sh-error"))
        return cmd_sh_error(argc - 1, argv + 1);
    fprintf(stderr, "prt-coordinator: unknown command '%s' (try --help)\n", cmd);
    return 2;
}
