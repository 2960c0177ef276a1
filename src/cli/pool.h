/* A pool of child `vibro` processes shared by the commands that run many scenes (vibro sweep,
 * vibro transition): JOBS children at a time, each with its own directory holding its stdout
 * (summary.json: the run's JSON summary) and stderr (stderr.log); Ctrl-C stops them with one
 * SIGTERM (each saves and exits 130; SIGKILL after a grace time); under --mpi task i runs on rank
 * i mod ranks and the results are gathered over MPI. Finished tasks (state VB_TASK_DONE on entry,
 * e.g. found on disk by vb_pool_load_done) are skipped, which is how a command resumes.
 *
 * Why child processes: every task is an independent run with its own outputs, signals and exit
 * status; a crash or a runaway task cannot corrupt the others, and the parent only schedules and
 * collects. Children get their own process group (a terminal Ctrl-C reaches only the parent) and
 * die with the parent (PR_SET_PDEATHSIG). Only src/cli includes this. */
#ifndef VIBRO_POOL_H
#define VIBRO_POOL_H

#include <sys/types.h>
#include <cjson/cJSON.h>
#include "vibro/common.h"

enum { VB_TASK_PENDING = 0, VB_TASK_RUNNING = 1, VB_TASK_DONE = 2, VB_TASK_INTERRUPTED = 3 };

typedef struct vb_pool_task {
    char dir[1200];   /* the task's directory (created at launch) */
    int state;        /* VB_TASK_* */
    int status;       /* the child's exit status (128 + signal when killed by one) */
    double t0, wall;  /* start and duration, s */
    pid_t pid;
    cJSON *summary;   /* the child's JSON summary (last line of its stdout), or NULL */
} vb_pool_task;

typedef struct vb_pool vb_pool;
/* The child's arguments after the executable, NULL-terminated, every string malloc'd (the pool
 * frees them); NULL when out of memory. */
typedef char **(*vb_pool_argv_fn)(void *ctx, long i);
/* One-line description of task i for progress lines. */
typedef void (*vb_pool_describe_fn)(void *ctx, long i, char *buf, size_t len);

struct vb_pool {
    const char *name;      /* for messages, e.g. "vibro sweep" */
    char exe[4096];        /* the vibro executable */
    int jobs;              /* children at a time (per rank) */
    long ncores;           /* cores available to this process (per rank under MPI) */
    int quiet;
    int mpi, mpi_on, rank, size; /* --mpi given, MPI initialised, this rank of size */
    vb_pool_argv_fn argv_of;
    vb_pool_describe_fn describe;
    void *ctx;
};

/* Fill p (name, cores, jobs = cores, size 1, the executable). Returns VB_OK or VB_ERR_RUNTIME. */
int vb_pool_init(vb_pool *p, const char *name);
/* --mpi: MPI_Init, rank and size, cores per rank (the node's cores shared by its ranks; jobs =
 * that unless jobs_set). Without MPI support: a message and VB_ERR_INPUT. */
int vb_pool_mpi_begin(vb_pool *p, int *argc, char ***argv, int jobs_set);
void vb_pool_mpi_end(vb_pool *p);
/* Task i runs on this process (always without --mpi). */
int vb_pool_mine(const vb_pool *p, long i);
/* Run the tasks of t[0..n) that are this process's and not done, p->jobs at a time; a progress
 * line per finished task (failures are reported even when quiet), counting from *finished_so_far
 * of total_mine (progress across several calls; may be NULL). Returns 1 when interrupted (Ctrl-C,
 * SIGTERM, a task that could not start), else 0. */
int vb_pool_run(vb_pool *p, vb_pool_task *t, long n, long *finished, long total_mine);
/* Under MPI: every task one rank finished (state, status, wall, summary) reaches rank 0, or every
 * rank when to_all. Collective; 0, or -1 when out of memory. Without MPI: 0. */
int vb_pool_gather(vb_pool *p, vb_pool_task *t, long n, int to_all);
/* Collective helpers (no-ops without MPI): rank 0's value of *v to every rank; the largest v over
 * the ranks; a barrier; abort every rank. */
void vb_pool_bcast_int(const vb_pool *p, int *v);
int vb_pool_any(const vb_pool *p, int v);
void vb_pool_barrier(const vb_pool *p);
void vb_pool_abort(const vb_pool *p, int code);
/* A task finished in an earlier invocation: its summary.json holds a summary whose "status" is
 * "ok". Loads it (state DONE, status 0) and returns 1; else 0. */
int vb_pool_load_done(vb_pool_task *t);
/* Free the tasks' summaries. */
void vb_pool_tasks_free(vb_pool_task *t, long n);

/* Helpers shared by the pool's users. */
int vb_pool_mkdir(const char *dir);
/* Remove a directory tree (the files and sub-directories a child wrote). */
void vb_pool_remove_tree(const char *path);
/* A file's contents, NUL-terminated (malloc'd), or NULL. */
char *vb_pool_slurp(const char *path);
/* A numeric or boolean JSON value as a double (true 1, false 0), else NaN. */
double vb_pool_num(const cJSON *it);

#endif
