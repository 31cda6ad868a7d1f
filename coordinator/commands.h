/* commands.h: the subcommands of prt-coordinator. Each takes its own argv (argv[0] is the
 * command name) and returns the process exit code: 0 on success, 1 on a failure of the
 * work, 2 on a bad command line. */
#ifndef PRT_COMMANDS_H
#define PRT_COMMANDS_H

int cmd_sh_error(int argc, char **argv);
int cmd_bake(int argc, char **argv);  /* cmd_bake.c */
int cmd_cache(int argc, char **argv); /* cmd_cache.c */
int cmd_render(int argc, char **argv); /* cmd_render.c */
int cmd_keygen(int argc, char **argv); /* cmd_keygen.c */
int cmd_status(int argc, char **argv); /* cmd_status.c */
int cmd_compare(int argc, char **argv); /* cmd_compare.c */
int cmd_reference(int argc, char **argv); /* cmd_reference.c */
int cmd_study(int argc, char **argv);     /* cmd_study.c */
int cmd_export_matrices(int argc, char **argv); /* cmd_matrices.c */
int cmd_export(int argc, char **argv);          /* cmd_export.c */
int cmd_view(int argc, char **argv);            /* cmd_view.c */
int cmd_figures(int argc, char **argv);         /* cmd_figures.c */

#endif
