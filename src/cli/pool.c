/* The pool of child vibro processes of vibro sweep and vibro transition (see pool.h). */
#include <errno.h>
#include <fcntl.h>
#include <dirent.h>
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "pool.h"
#ifdef VIBRO_HAVE_MPI
#include <mpi.h>
#endif

/* After SIGTERM, children get this long to save before SIGKILL, s. */
#define KILL_GRACE_S 30.0
/* Scheduler poll interval, s. */
#define POLL_S 0.02

int vb_pool_init(vb_pool *p, const char *name) {
    memset(p, 0, sizeof *p);
    p->name = name;
    p->ncores = sysconf(_SC_NPROCESSORS_ONLN);
    if (p->ncores < 1) p->ncores = 1;
    p->jobs = (int)p->ncores;
    p->size = 1;
    ssize_t n = readlink("/proc/self/exe", p->exe, sizeof p->exe - 1);
    if (n <= 0) {
        fprintf(stderr, "%s: cannot find the vibro executable (/proc/self/exe): %s\n", name, strerror(errno));
        return VB_ERR_RUNTIME;
    }
    p->exe[n] = '\0';
    return VB_OK;
}

int vb_pool_mpi_begin(vb_pool *p, int *argc, char ***argv, int jobs_set) {
#ifdef VIBRO_HAVE_MPI
    if (MPI_Init(argc, argv) != MPI_SUCCESS) {
        fprintf(stderr, "%s: --mpi: MPI_Init failed (run under mpirun)\n", p->name);
        return VB_ERR_RUNTIME;
    }
    p->mpi = p->mpi_on = 1;
    MPI_Comm_rank(MPI_COMM_WORLD, &p->rank);
    MPI_Comm_size(MPI_COMM_WORLD, &p->size);
    /* the node's cores are shared by the ranks on it */
    MPI_Comm node;
    int local = 1;
    if (MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &node) == MPI_SUCCESS) {
        MPI_Comm_size(node, &local);
        MPI_Comm_free(&node);
    }
    p->ncores = p->ncores / local > 0 ? p->ncores / local : 1;
    if (!jobs_set) p->jobs = (int)p->ncores;
    return VB_OK;
#else
    (void)argc;
    (void)argv;
    (void)jobs_set;
    fprintf(stderr, "%s: --mpi: this vibro was built without MPI (configure with -DVIBRO_MPI=ON; Debian "
                    "packages libopenmpi-dev openmpi-bin); nothing was run or written\n", p->name);
    return VB_ERR_INPUT;
#endif
}

void vb_pool_mpi_end(vb_pool *p) {
#ifdef VIBRO_HAVE_MPI
    if (p->mpi_on) MPI_Finalize();
#endif
    p->mpi_on = 0;
}

void vb_pool_bcast_int(const vb_pool *p, int *v) {
#ifdef VIBRO_HAVE_MPI
    if (p->mpi_on) MPI_Bcast(v, 1, MPI_INT, 0, MPI_COMM_WORLD);
#else
    (void)p;
    (void)v;
#endif
}

int vb_pool_any(const vb_pool *p, int v) {
    int any = v;
#ifdef VIBRO_HAVE_MPI
    if (p->mpi_on) MPI_Allreduce(&v, &any, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
#else
    (void)p;
#endif
    return any;
}

void vb_pool_barrier(const vb_pool *p) {
#ifdef VIBRO_HAVE_MPI
    if (p->mpi_on) MPI_Barrier(MPI_COMM_WORLD);
#else
    (void)p;
#endif
}

void vb_pool_abort(const vb_pool *p, int code) {
#ifdef VIBRO_HAVE_MPI
    if (p->mpi_on) MPI_Abort(MPI_COMM_WORLD, code);
#else
    (void)p;
    (void)code;
#endif
}

int vb_pool_mine(const vb_pool *p, long i) { return !p->mpi || i % p->size == p->rank; }

int vb_pool_mkdir(const char *d) { return mkdir(d, 0777) == 0 || errno == EEXIST ? 0 : -1; }

static void free_argv(char **a) {
    for (int i = 0; a && a[i]; i++) free(a[i]);
    free(a);
}

static pid_t launch(vb_pool *p, vb_pool_task *t, long i) {
    char fo[1300], fe[1300];
    if (vb_pool_mkdir(t->dir) != 0) {
        fprintf(stderr, "%s: cannot create %s: %s\n", p->name, t->dir, strerror(errno));
        return -1;
    }
    snprintf(fo, sizeof fo, "%s/summary.json", t->dir);
    snprintf(fe, sizeof fe, "%s/stderr.log", t->dir);
    char **args = p->argv_of(p->ctx, i);
    if (!args) return -1;
    int n = 0;
    while (args[n]) n++;
    char **argv = calloc((size_t)n + 2, sizeof *argv);
    if (!argv) {
        free_argv(args);
        return -1;
    }
    argv[0] = (char *)"vibro";
    for (int k = 0; k < n; k++) argv[k + 1] = args[k];
    argv[n + 1] = NULL;
    fflush(stdout);
    fflush(stderr);
    /* SIGINT / SIGTERM stay blocked across the fork: a child that inherited this process's
     * handler would take a stop signal sent before its execv into that handler's copy of the
     * cancel flag, which execv discards, and run its point to the end. The child restores the
     * default action first, so such a signal ends it as an interrupted point. */
    sigset_t stop, old;
    sigemptyset(&stop);
    sigaddset(&stop, SIGINT);
    sigaddset(&stop, SIGTERM);
    sigprocmask(SIG_BLOCK, &stop, &old);
    pid_t pid = fork();
    if (pid == 0) {
        signal(SIGINT, SIG_DFL);
        signal(SIGTERM, SIG_DFL);
        signal(SIGTSTP, SIG_DFL);
        sigprocmask(SIG_SETMASK, &old, NULL);
        setpgid(0, 0);
        prctl(PR_SET_PDEATHSIG, SIGTERM);
        int o = open(fo, O_WRONLY | O_CREAT | O_TRUNC, 0644), e = open(fe, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (o < 0 || e < 0) _exit(127);
        dup2(o, STDOUT_FILENO);
        dup2(e, STDERR_FILENO);
        close(o);
        close(e);
        /* a point is one process, not an MPI rank: vibro refuses to run as one of several
         * ranks outside sweep --mpi (main.c), which these variables of the launch would say */
        unsetenv("OMPI_COMM_WORLD_SIZE");
        unsetenv("PMI_SIZE");
        execv(p->exe, argv);
        _exit(127);
    }
    sigprocmask(SIG_SETMASK, &old, NULL);
    free(argv);
    free_argv(args);
    if (pid > 0) {
        t->pid = pid;
        t->state = VB_TASK_RUNNING;
        t->t0 = vb_wall_time();
    }
    return pid;
}

char *vb_pool_slurp(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = malloc((size_t)(n > 0 ? n : 0) + 1);
    if (b) {
        size_t r = fread(b, 1, (size_t)(n > 0 ? n : 0), f);
        b[r] = '\0';
    }
    fclose(f);
    return b;
}

/* The child's JSON summary: the last non-empty line of its stdout. */
static cJSON *read_summary(const vb_pool_task *t) {
    char path[1300];
    snprintf(path, sizeof path, "%s/summary.json", t->dir);
    char *b = vb_pool_slurp(path);
    if (!b) return NULL;
    char *end = b + strlen(b);
    while (end > b && (end[-1] == '\n' || end[-1] == ' ')) *--end = '\0';
    char *line = strrchr(b, '\n');
    cJSON *j = cJSON_Parse(line ? line + 1 : b);
    free(b);
    return j;
}

int vb_pool_load_done(vb_pool_task *t) {
    cJSON *j = read_summary(t);
    const cJSON *st = j ? cJSON_GetObjectItemCaseSensitive(j, "status") : NULL;
    if (!cJSON_IsString(st) || strcmp(st->valuestring, "ok")) {
        cJSON_Delete(j);
        return 0;
    }
    cJSON_Delete(t->summary);
    t->summary = j;
    t->state = VB_TASK_DONE;
    t->status = 0;
    const cJSON *w = cJSON_GetObjectItemCaseSensitive(j, "wall_s");
    t->wall = cJSON_IsNumber(w) ? w->valuedouble : 0.0;
    return 1;
}

void vb_pool_tasks_free(vb_pool_task *t, long n) {
    for (long i = 0; i < n && t; i++) {
        cJSON_Delete(t[i].summary);
        t[i].summary = NULL;
    }
}

static void show_stderr_tail(const vb_pool *p, const vb_pool_task *t, long i) {
    char path[1300];
    snprintf(path, sizeof path, "%s/stderr.log", t->dir);
    char *b = vb_pool_slurp(path);
    if (!b) return;
    size_t n = strlen(b);
    const char *s = n > 600 ? b + n - 600 : b;
    if (*s) fprintf(stderr, "%s: point %ld said:\n%s%s", p->name, i, s, s[strlen(s) - 1] == '\n' ? "" : "\n");
    free(b);
}

static void remove_tree_depth(const char *path, int depth) {
    struct stat st;
    if (lstat(path, &st) != 0) return;
    if (S_ISDIR(st.st_mode) && depth < 16) {
        DIR *d = opendir(path);
        if (d) {
            struct dirent *e;
            while ((e = readdir(d))) {
                if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
                char sub[4096];
                snprintf(sub, sizeof sub, "%s/%s", path, e->d_name);
                remove_tree_depth(sub, depth + 1);
            }
            closedir(d);
        }
        rmdir(path);
    } else {
        unlink(path);
    }
}

void vb_pool_remove_tree(const char *path) { remove_tree_depth(path, 0); }

double vb_pool_num(const cJSON *it) {
    if (cJSON_IsBool(it)) return cJSON_IsTrue(it) ? 1.0 : 0.0;
    if (cJSON_IsNumber(it)) return it->valuedouble;
    return NAN;
}

static void fmt_eta(char *buf, size_t n, double s) {
    if (!isfinite(s) || s < 0)
        snprintf(buf, n, "--:--");
    else if (s >= 3600)
        snprintf(buf, n, "%ld:%02ld:%02ld", (long)s / 3600, ((long)s / 60) % 60, (long)s % 60);
    else
        snprintf(buf, n, "%02ld:%02ld", (long)s / 60, (long)s % 60);
}

/* Job control. Each point runs in a process group of its own, so a terminal's Ctrl-C or
 * Ctrl-Z reaches only this process, which stops its points in order. While points run, the pool
 * therefore catches SIGTSTP (Ctrl-Z, `kill -TSTP`): it stops every running point's group, stops
 * itself (SIGSTOP), and once continued (`fg`, `kill -CONT`) continues them. The handler only
 * sets a flag; the scheduler loop, which polls every POLL_S, does the rest. */
static volatile sig_atomic_t tstp_pending;

static void on_tstp(int sig) {
    (void)sig;
    tstp_pending = 1;
}

static void suspend_points(const vb_pool *p, const vb_pool_task *t, long n) {
    tstp_pending = 0;
    long k = 0;
    for (long i = 0; i < n; i++)
        if (t[i].state == VB_TASK_RUNNING && kill(-t[i].pid, SIGSTOP) == 0) k++;
    if (!p->quiet) fprintf(stderr, "%s: suspended (%ld running point%s stopped); continue with fg or kill -CONT %ld\n", p->name, k,
                           k == 1 ? "" : "s", (long)getpid());
    raise(SIGSTOP); /* returns on SIGCONT */
    for (long i = 0; i < n; i++)
        if (t[i].state == VB_TASK_RUNNING) kill(-t[i].pid, SIGCONT);
    if (!p->quiet) fprintf(stderr, "%s: continued\n", p->name);
}

/* The usual name of the signals a crashed child dies of. */
static const char *signal_name(int sig) {
    switch (sig) {
    case SIGSEGV: return "SIGSEGV";
    case SIGBUS: return "SIGBUS";
    case SIGABRT: return "SIGABRT";
    case SIGFPE: return "SIGFPE";
    case SIGILL: return "SIGILL";
    case SIGKILL: return "SIGKILL";
    case SIGTERM: return "SIGTERM";
    case SIGINT: return "SIGINT";
    case SIGXFSZ: return "SIGXFSZ";
    case SIGXCPU: return "SIGXCPU";
    default: return "a signal";
    }
}

int vb_pool_run(vb_pool *p, vb_pool_task *t, long n, long *finished_io, long total_mine) {
    long next = 0, running = 0, fin0 = finished_io ? *finished_io : 0, finished = fin0;
    int killed = 0, launch_failed = 0;
    double t_start = vb_wall_time(), t_kill = 0;
    struct sigaction tstp, tstp_old;
    memset(&tstp, 0, sizeof tstp);
    tstp.sa_handler = on_tstp;
    sigemptyset(&tstp.sa_mask);
    tstp_pending = 0;
    sigaction(SIGTSTP, &tstp, &tstp_old);
    if (total_mine <= 0)
        for (long i = 0; i < n; i++) total_mine += vb_pool_mine(p, i) && t[i].state != VB_TASK_DONE;
    while (1) {
        if (tstp_pending) suspend_points(p, t, n);
        if (vb_cancel_requested() && !killed) {
            killed = 1;
            t_kill = vb_wall_time();
            if (running && !p->quiet) fprintf(stderr, "%s: interrupted; stopping %ld running point%s\n", p->name, running, running > 1 ? "s" : "");
            for (long i = 0; i < n; i++)
                if (t[i].state == VB_TASK_RUNNING) kill(t[i].pid, SIGTERM);
        }
        while (!killed && !launch_failed && running < p->jobs && next < n) {
            if (!vb_pool_mine(p, next) || t[next].state == VB_TASK_DONE) {
                next++;
                continue;
            }
            if (launch(p, &t[next], next) < 0) {
                fprintf(stderr, "%s: cannot start point %ld: %s\n", p->name, next, strerror(errno));
                launch_failed = 1;
                break;
            }
            next++;
            running++;
        }
        if (running == 0) break;
        int st;
        pid_t pid = waitpid(-1, &st, WNOHANG);
        if (pid < 0 && errno == ECHILD) break;
        if (pid <= 0) {
            if (killed && vb_wall_time() - t_kill > KILL_GRACE_S)
                for (long i = 0; i < n; i++)
                    if (t[i].state == VB_TASK_RUNNING) kill(t[i].pid, SIGKILL);
            struct timespec ts = {0, (long)(POLL_S * 1e9)};
            nanosleep(&ts, NULL);
            continue;
        }
        long i = 0;
        while (i < n && !(t[i].state == VB_TASK_RUNNING && t[i].pid == pid)) i++;
        if (i == n) continue;
        vb_pool_task *q = &t[i];
        running--;
        q->wall = vb_wall_time() - q->t0;
        q->status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
        /* interrupted: the child saved what it had (130), or died of the SIGTERM / SIGKILL this
         * pool sent it; any other death by a signal (SIGSEGV, SIGABRT, ...) is a crash, a failure */
        int sig = WIFSIGNALED(st) ? WTERMSIG(st) : 0;
        if (q->status == VB_ERR_CANCEL || (killed && (sig == SIGTERM || sig == SIGKILL))) {
            q->state = VB_TASK_INTERRUPTED; /* not part of the results */
            continue;
        }
        q->state = VB_TASK_DONE;
        cJSON_Delete(q->summary);
        q->summary = read_summary(q);
        finished++;
        if (!p->quiet || q->status != 0) { /* failures are reported even with --quiet */
            char d[512] = "", eta[32], res[160] = "";
            if (p->describe) p->describe(p->ctx, i, d, sizeof d);
            double el = vb_wall_time() - t_start;
            long mine = total_mine > finished ? total_mine : finished;
            fmt_eta(eta, sizeof eta, el / (double)(finished - fin0) * (double)(mine - finished));
            const cJSON *T = q->summary ? cJSON_GetObjectItemCaseSensitive(q->summary, "T_ss") : NULL;
            const cJSON *E = q->summary ? cJSON_GetObjectItemCaseSensitive(q->summary, "T_ss_err") : NULL;
            const cJSON *A = q->summary ? cJSON_GetObjectItemCaseSensitive(q->summary, "absorbing") : NULL;
            if (cJSON_IsNumber(T))
                snprintf(res, sizeof res, ": T_ss = %.4g +- %.2g%s", T->valuedouble, cJSON_IsNumber(E) ? E->valuedouble : NAN,
                         cJSON_IsTrue(A) ? " (absorbing)" : "");
            char who[32] = "";
            if (p->mpi) snprintf(who, sizeof who, " (rank %d)", p->rank);
            fprintf(stderr, "%s%s: %ld/%ld %s%s%s [%.1f s; %ld running, ETA %s]\n", p->name, who, finished, mine, d, res,
                    q->status == 0 ? "" : " FAILED", q->wall, running, eta);
            if (sig) fprintf(stderr, "%s%s: point %ld crashed: killed by signal %d (%s)\n", p->name, who, i, sig, signal_name(sig));
            if (q->status != 0) show_stderr_tail(p, q, i);
        }
    }
    sigaction(SIGTSTP, &tstp_old, NULL);
    if (tstp_pending) { /* a Ctrl-Z as the last point ended: no point left to stop */
        tstp_pending = 0;
        raise(SIGSTOP);
    }
    if (finished_io) *finished_io = finished;
    return killed || launch_failed ? 1 : 0;
}

#ifdef VIBRO_HAVE_MPI
/* Append n bytes to a growing buffer; -1 when out of memory. */
static int buf_put(char **buf, size_t *len, size_t *cap, const void *src, size_t n) {
    if (*len + n > *cap) {
        size_t c = *cap ? *cap : 4096;
        while (c < *len + n) c *= 2;
        char *b = realloc(*buf, c);
        if (!b) return -1;
        *buf = b;
        *cap = c;
    }
    memcpy(*buf + *len, src, n);
    *len += n;
    return 0;
}
#endif

/* The tasks a rank finished (index, state, exit status, wall time and JSON summary of each)
 * travel as one byte buffer per rank. */
int vb_pool_gather(vb_pool *p, vb_pool_task *t, long n, int to_all) {
#ifdef VIBRO_HAVE_MPI
    if (!p->mpi_on) return 0;
    char *buf = NULL;
    size_t len = 0, cap = 0;
    int bad = 0, recv = to_all || p->rank == 0;
    for (long i = 0; i < n && !bad && (to_all || p->rank != 0); i++) {
        const vb_pool_task *q = &t[i];
        if (!vb_pool_mine(p, i) || (q->state != VB_TASK_DONE && q->state != VB_TASK_INTERRUPTED)) continue;
        char *js = q->summary ? cJSON_PrintUnformatted(q->summary) : NULL;
        long jl = js ? (long)strlen(js) : 0;
        bad |= buf_put(&buf, &len, &cap, &i, sizeof i) | buf_put(&buf, &len, &cap, &q->state, sizeof q->state) |
               buf_put(&buf, &len, &cap, &q->status, sizeof q->status) | buf_put(&buf, &len, &cap, &q->wall, sizeof q->wall) |
               buf_put(&buf, &len, &cap, &jl, sizeof jl) | (jl ? buf_put(&buf, &len, &cap, js, (size_t)jl) : 0);
        free(js);
    }
    if (len > (size_t)INT32_MAX) bad = 1;
    int mylen = bad ? -1 : (int)len;
    int *lens = NULL, *displs = NULL;
    char *all = NULL;
    if (recv) {
        lens = calloc((size_t)p->size, sizeof *lens);
        displs = calloc((size_t)p->size, sizeof *displs);
        if (!lens || !displs) bad = 1; /* (the collective below still needs its buffers) */
    }
    int dummy[1];
    if (to_all)
        MPI_Allgather(&mylen, 1, MPI_INT, lens ? lens : dummy, 1, MPI_INT, MPI_COMM_WORLD);
    else
        MPI_Gather(&mylen, 1, MPI_INT, lens, 1, MPI_INT, 0, MPI_COMM_WORLD);
    long total = 0;
    if (recv && lens && displs) {
        for (int r = 0; r < p->size; r++) {
            if (lens[r] < 0) bad = 1;
            displs[r] = (int)total;
            total += lens[r] > 0 ? lens[r] : 0;
        }
        if (total > INT32_MAX) bad = 1;
        all = malloc(total > 0 ? (size_t)total : 1);
        if (!all) bad = 1;
    }
    if (to_all) { /* every rank must agree on what travels */
        int anybad = bad;
        MPI_Allreduce(&bad, &anybad, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
        bad = anybad;
    }
    if (recv && bad && lens && displs) /* nothing usable arrives: receive zero bytes from everyone */
        for (int r = 0; r < p->size; r++) lens[r] = displs[r] = 0;
    int sendn = bad ? 0 : (mylen > 0 ? mylen : 0);
    if (to_all)
        MPI_Allgatherv(buf, sendn, MPI_BYTE, all, lens, displs, MPI_BYTE, MPI_COMM_WORLD);
    else
        MPI_Gatherv(buf, sendn, MPI_BYTE, all, lens, displs, MPI_BYTE, 0, MPI_COMM_WORLD);
    if (recv && !bad) {
        size_t q = 0;
        while (q < (size_t)total) {
            long i, jl;
            int state, status;
            double wall;
            memcpy(&i, all + q, sizeof i), q += sizeof i;
            memcpy(&state, all + q, sizeof state), q += sizeof state;
            memcpy(&status, all + q, sizeof status), q += sizeof status;
            memcpy(&wall, all + q, sizeof wall), q += sizeof wall;
            memcpy(&jl, all + q, sizeof jl), q += sizeof jl;
            if (i < 0 || i >= n) break;
            if (!vb_pool_mine(p, i)) {
                vb_pool_task *d = &t[i];
                d->state = state;
                d->status = status;
                d->wall = wall;
                cJSON_Delete(d->summary);
                d->summary = jl > 0 ? cJSON_ParseWithLength(all + q, (size_t)jl) : NULL;
            }
            q += (size_t)jl;
        }
    }
    free(buf);
    free(all);
    free(lens);
    free(displs);
    return bad ? -1 : 0;
#else
    (void)p;
    (void)t;
    (void)n;
    (void)to_all;
    return 0;
#endif
}
