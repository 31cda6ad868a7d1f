/* prt-coordinator: the one program a user runs. One table of commands gives the dispatch and
 * the --help text. */
#include "commands.h"

#include <stdio.h>
#include <string.h>

/* A subcommand: its name, its entry point and a one-line summary (two lines at most, the
 * second starting with a newline). */
typedef struct command {
    const char *name;                 /* what the user types */
    int (*run)(int argc, char **argv); /* its entry point (argv[0] is the name) */
    const char *summary;              /* what it does, for --help */
} command_t;

static const command_t COMMANDS[] = {
    {"bake", cmd_bake, "occlusion bits of a mesh and their SH coefficients (from which the\n"
                       "transfer matrices follow), through workers, into the cache"},
    {"render", cmd_render, "an image of a mesh lit by an environment map with self-shadowing:\n"
                           "bake, trace through workers, shade, EXR layers and PNG"},
    {"view", cmd_view, "a browser page that relights a mesh live (WebGL2), served on loopback\n"
                       "after baking what the cache lacks"},
    {"cache", cmd_cache, "ls | verify | digest: what the cache holds"},
    {"keygen", cmd_keygen, "a CURVE key pair for --curve-secret / --curve-allow / --curve-server"},
    {"status", cmd_status, "stage, progress and workers of a running bake (bake --status)"},
    {"reference", cmd_reference, "the ground truth of a render: the light integrated at every\n"
                                 "shaded point without spherical harmonics, through workers"},
    {"study", cmd_study, "the SH images against the reference degree by degree: a table and\n"
                         "a plot of the relative errors"},
    {"figures", cmd_figures, "the method's figures as PNG: the SH basis, a vertex's occlusion and\n"
                             "a map by degree, with sh-error's numbers"},
    {"compare", cmd_compare, "relative error, PSNR and a heatmap of one render's layer against\n"
                             "a reference's"},
    {"export", cmd_export, "the mesh with every vertex's diffuse transfer vector (and c_v) as\n"
                           "glTF 2.0 or PLY, for engines and shaders"},
    {"export-matrices", cmd_export_matrices, "the transfer matrices of a vertex range, from the\n"
                                             "cache, as a NumPy .npy file"},
    {"sh-error", cmd_sh_error, "study how well sampling patterns and projection methods\n"
                               "reproduce a function on the sphere in spherical harmonics"},
};

static void usage(FILE *out)
{
    fprintf(out, "usage: prt-coordinator COMMAND [options]\n\ncommands:\n");
    for (size_t i = 0; i < sizeof COMMANDS / sizeof COMMANDS[0]; i++) {
        const char *s = COMMANDS[i].summary, *nl = strchr(s, '\n');
        fprintf(out, "  %-16s %.*s\n", COMMANDS[i].name, nl ? (int)(nl - s) : (int)strlen(s), s);
        if (nl) fprintf(out, "  %-16s %s\n", "", nl + 1);
    }
    fprintf(out, "  %-16s %s\n\nprt-coordinator COMMAND --help shows a command's options.\n",
            "version", "print the version");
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
    for (size_t i = 0; i < sizeof COMMANDS / sizeof COMMANDS[0]; i++)
        if (!strcmp(cmd, COMMANDS[i].name)) return COMMANDS[i].run(argc - 1, argv + 1);
    fprintf(stderr, "prt-coordinator: unknown command '%s' (try --help)\n", cmd);
    return 2;
}
