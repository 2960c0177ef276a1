/* vibro: simulator and headless renderer of vertically vibrated quasi-2D granular layers. */
#include <malloc.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

static const char *usage =
    "usage: vibro <command> [options]\n"
    "\n"
    "Commands:\n"
    "  run SCENE       run one scene file (engines: cg, dem, theory)\n"
    "  theory          kinetic theory of the coarse-grained model: T_ss(phi), branches, phi_c\n"
    "  sweep SCENE     run a scene over a grid of key values in parallel, collect one HDF5 table\n"
    "  transition SCENE  locate the absorbing transition along one key and classify its order\n"
    "  syncmap         synchronization map s(A, h) of isolated grains between the vibrating plates\n"
    "  render TRAJ.h5  re-render a saved H5MD trajectory to PNG / MP4\n"
    "  export RUN.h5   write configurations as extended XYZ, LAMMPS dump or LAMMPS data\n"
    "  demo            run the built-in demonstration scenes and summarise them\n"
    "  help [TOPIC]    topics: scene, json, output, units, exit (vibro help CMD = vibro CMD --help)\n"
    "\n"
    "Every command takes --help. vibro --version prints the version.\n";

/* Run subcommand argv[0]; -1 when there is no such command. */
static int dispatch(int argc, char **argv) {
    const char *cmd = argv[0];
    if (!strcmp(cmd, "run")) return vb_cmd_run(argc, argv);
    if (!strcmp(cmd, "help")) return vb_cmd_help(argc, argv);
    if (!strcmp(cmd, "demo")) return vb_cmd_demo(argc, argv);
#ifdef VIBRO_HAVE_CMD_THEORY
    if (!strcmp(cmd, "theory")) return vb_cmd_theory(argc, argv);
#endif
#ifdef VIBRO_HAVE_CMD_SWEEP
    if (!strcmp(cmd, "sweep")) return vb_cmd_sweep(argc, argv);
#endif
#ifdef VIBRO_HAVE_CMD_TRANSITION
    if (!strcmp(cmd, "transition")) return vb_cmd_transition(argc, argv);
#endif
#ifdef VIBRO_HAVE_CMD_SYNCMAP
    if (!strcmp(cmd, "syncmap")) return vb_cmd_syncmap(argc, argv);
#endif
#ifdef VIBRO_HAVE_CMD_RENDER
    if (!strcmp(cmd, "render")) return vb_cmd_render(argc, argv);
#endif
#ifdef VIBRO_HAVE_CMD_EXPORT
    if (!strcmp(cmd, "export")) return vb_cmd_export(argc, argv);
#endif
    return -1;
}

/* Started by mpirun (Open MPI: OMPI_COMM_WORLD_SIZE; MPICH, Intel MPI, Slurm: PMI_SIZE) with more
 * than one rank, yet not as `vibro sweep ... --mpi` or `vibro transition ... --mpi` (the commands
 * that deal their runs out to the ranks): every rank would do the same work into the same files.
 * Returns the rank count (0 when not under such a launch). */
static long mpi_ranks_without_mpi(int argc, char **argv) {
    const char *vars[2] = {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"};
    long n = 0;
    for (int k = 0; k < 2 && n <= 1; k++) {
        const char *v = getenv(vars[k]);
        if (v) n = strtol(v, NULL, 10);
    }
    if (n <= 1) return 0;
    if (argc >= 2 && (!strcmp(argv[1], "sweep") || !strcmp(argv[1], "transition")))
        for (int i = 2; i < argc; i++)
            if (!strcmp(argv[i], "--mpi")) return 0;
    return n;
}

int main(int argc, char **argv) {
    /* The renderer (llvmpipe) frees and reallocates large buffers every frame; keep them in the
     * process instead of returning them to the kernel (page faults are slow on small VMs). */
    mallopt(M_TRIM_THRESHOLD, 512 * 1024 * 1024);
    mallopt(M_TOP_PAD, 64 * 1024 * 1024);
    if (argc < 2) {
        vb_usage_short(usage, NULL);
        return VB_ERR_INPUT;
    }
    const char *cmd = argv[1];
    if (!strcmp(cmd, "--version") || !strcmp(cmd, "version")) {
        printf("vibro %s\n", VB_VERSION_STRING);
#ifdef VIBRO_BUILD_NATIVE
        printf("built for the build machine's processor (-march=native, VIBRO_NATIVE=ON); numbers are\n"
               "bit-identical to a portable build, but the binary may not run on other processors\n");
#else
        printf("portable build (VIBRO_NATIVE=OFF)\n");
#endif
        return 0;
    }
    if (!strcmp(cmd, "--help") || !strcmp(cmd, "-h")) {
        fputs(usage, stdout);
        return 0;
    }
    long ranks = mpi_ranks_without_mpi(argc, argv);
    if (ranks) {
        fprintf(stderr,
                "vibro: started as one of %ld MPI ranks, but only 'vibro sweep|transition ... --mpi' shares work\n"
                "between ranks: each rank would run the same %s and write the same files. Run it without\n"
                "mpirun, or spread a sweep over the ranks: mpirun -np %ld vibro sweep SCENE --vary KEY=... --mpi\n",
                ranks, cmd, ranks);
        return VB_ERR_INPUT;
    }
    /* vibro help CMD: the command's own --help */
    if (!strcmp(cmd, "help") && argc >= 3 && strcmp(argv[2], "help") != 0) {
        char help[] = "--help";
        char *a[3] = {argv[2], help, NULL};
        int rc = dispatch(2, a);
        if (rc != -1) return rc;
    }
    int rc = dispatch(argc - 1, argv + 1);
    if (rc != -1) return rc;
    fprintf(stderr, "vibro: '%s' is not a vibro command\n", cmd);
    vb_usage_short(usage, NULL);
    return VB_ERR_INPUT;
}
