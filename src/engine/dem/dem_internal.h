/* DEM engine internals shared by the files of src/engine/dem (not installed). */
#ifndef VIBRO_DEM_INTERNAL_H
#define VIBRO_DEM_INTERNAL_H

#include "vibro/dem.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <gsl/gsl_rng.h>

/* Constants of the model and of the engine. */
static const double TWO_PI = 6.283185307179586;
static const double GRAIN_R = 0.5;          /* sphere radius, sigma */
static const double INV_INERTIA = 10.0;     /* I = (2/5) m (sigma/2)^2 = 0.1 in reduced units */
static const double DT_PER_TC_MIN = 10.0;   /* fewer steps per contact: restitution error above 1 %
                                               and fast impacts near the leapfrog bound dt < 2/omega */
/* Fewest steps a Hertz contact may last: t_c(v) = t_c(v_tc) (v_tc / v)^(1/5), so impacts faster
 * than v_tc (n / DEM_MIN_CONTACT_STEPS)^5 (n = t_c(v_tc) / dt) stop the run. Head-on impacts at
 * e = 0.9 over five positions of the first contact step (tests/stress/stress_robust_dem.c):
 * 4 to 5 steps keep e within 6 % (the documented degradation), 2.9 to 3.2 steps within 8 %,
 * 2.5 steps and fewer give e > 1 (energy created). 3.5 leaves a factor 2.6 in speed before that. */
static const double DEM_MIN_CONTACT_STEPS = 3.5;
static const double PHI_MAX = 0.8;          /* initial states are built up to this packing */
static const long CHUNK_STEPS = 2000;       /* steps between cancellation polls */
static const long DEM_SORT_EVERY = 16;      /* neighbour-list builds between spatial re-sorts */
#ifdef _OPENMP
static const long AUTO_GRAINS_PER_THREAD = 3000;
#endif


/* Per-grain double fields, one array each (structure of arrays), all in one block so that a
 * checkpoint is a single memcpy. Velocities and spins are stored at half steps (leapfrog form
 * of velocity Verlet). Between steps aw* / tw* hold the plate accelerations and angular
 * accelerations of the current full step (zero for grains off the plates; gravity is not
 * included); pair terms live in the pair arrays. During a step they also collect the pair terms.
 * pv* / pw* hold half the contact kick of the last step, (a_c dt) / 2: the predicted full-step
 * velocity the damping terms use is v(t) ~ v(t - dt/2) + pv (- g dt / 2 along z), zero for
 * grains that had no contact force. */
enum {
    G_X, G_Y, G_Z, G_VX, G_VY, G_VZ, G_WX, G_WY, G_WZ,
    G_AWX, G_AWY, G_AWZ, G_TWX, G_TWY, G_TWZ,
    G_X0, G_Y0,              /* x, y at the last neighbour-list build */
    G_SFX, G_SFY, G_SCX, G_SCY, /* tangential spring of the floor / ceiling contact */
    G_PVX, G_PVY, G_PVZ, G_PWX, G_PWY, G_PWZ, /* half contact kick of the last step */
    G_XB, G_YB, G_ZB, G_VZB, G_SB, /* flight base: x, y, z at step sb, v_z at sb + 1/2 (see dem_flight) */
    G_NFIELDS
};

/* Bits of the per-grain wall state. */
enum { W_FLOOR = 1, W_CEIL = 2 };

/* Neighbour pair list (pairs i < j within 1 + skin in x-y at the build) with its contact state. */
typedef struct dem_pairs {
    size_t n, cap;
    int *i, *j;
    double *sx, *sy;          /* periodic shift added to x_i - x_j, y_i - y_j */
    double *hx, *hy, *hz;     /* tangential spring (history), sigma */
    double *fx, *fy, *fz;     /* acceleration of i (= force, m = 1); j gets minus */
    double *tx, *ty, *tz;     /* angular acceleration of i and of j (equal for equal spheres) */
    unsigned char *c;         /* 1 while in contact */
    unsigned char *overlap;   /* scratch of the pair phase: the pair overlaps now */
    int *goff;                /* n_grains + 1: start of each grain's i-segment (rebuild scratch) */
} dem_pairs;

/* One thread's counters and error reports, on cache lines of its own (the array is allocated
 * 64-byte aligned). */
typedef struct dem_slot {
    _Alignas(64) long ncoll, nimp_floor, nimp_ceil;
    int flag;                 /* DEM_FLAG_* of the grain phase */
    int pflag;                /* an error found in the pair phase */
    long bad;                 /* lowest grain / pair index with an error */
    int bad_kind;
    double bad_val;
    size_t k0, k1;            /* pair range: the pairs whose i is in the thread's grain range */
    int *act;                 /* contacts (pair indices) found by this thread in its pair range */
    size_t nact, act_cap;
    int *xact;                /* those of them whose j lies beyond the grain range (capacity act_cap) */
    size_t nxact;
    int *bl;                  /* busy grains of this thread's range: nonzero contact acceleration */
    size_t nbl;
    int *pl;                  /* grains of this thread's range with nonzero pv / pw (last kick's busy list) */
    size_t npl;
    int spin_all;             /* the next grain phase checks every spin of the range, not only the kicked ones */
    int *pi, *pj;             /* pairs found by this thread in a neighbour-list build */
    double *psx, *psy;
    size_t pn, pcap;
    int rb_fail;
    long ff_nm;               /* the lowest rebuild check (mstep) of the range's free grains (dem_freeflight.c) */
} dem_slot;

enum { DEM_FLAG_MOVED = 1, DEM_FLAG_ERR = 2 };

/* Barrier of the threads of a step (dem_threads.c). */
typedef struct dem_barrier {
    _Alignas(64) _Atomic int count; /* written at every barrier: a cache line of its own */
    _Atomic unsigned gen;
    _Alignas(64) _Atomic int sleepers;
    _Atomic long long spin;   /* current polling budget, time-stamp-counter ticks (heuristic) */
    int n;
} dem_barrier;
/* Kinds of step failure: overlap beyond max_overlap (floor, ceiling, pair), escaped or
 * non-finite position, runaway or non-finite velocity, impact too fast for the step (pair,
 * floor, ceiling: fewer than DEM_MIN_CONTACT_STEPS steps per Hertz contact). */
enum { BAD_NONE, BAD_FLOOR, BAD_CEIL, BAD_NAN, BAD_PAIR, BAD_VEL, BAD_FAST_PAIR, BAD_FAST_FLOOR, BAD_FAST_CEIL };

/* Inputs and outputs of one chunk of steps run by the team (dem_step.c dem_team_body). */
typedef struct dem_job {
    long nsteps;
    double zlim;
    long done;                /* steps completed without error */
    int fail, fail_kind, rebuild_fail;
    int redo;                 /* free-flight skipping: the halves met; redo from the checkpoint, whole */
    long fail_step, fail_idx;
    double fail_val;
} dem_job;

/* Scratch of a neighbour-list build shared by the team (dem_neighbour.c dem_rebuild_team). */
typedef struct dem_rebuild {
    int *oi;                  /* saved contacts: i, j */
    double *oh;               /* their histories */
    size_t nold, cap;
    int fail;
    int sort;                 /* this build re-sorts the grains */
    long last_sort;           /* build count at the last re-sort */
} dem_rebuild;

/* Worker threads of a cell (thread ids 1 .. nworkers; the caller is thread 0). */
typedef struct dem_pool {
    pthread_t *th;
    void *args;
    int nworkers;
    _Atomic unsigned job;     /* bumped to start a chunk */
    _Atomic int quit;
    dem_barrier bar;
} dem_pool;

/* A wake-up heap: keys (steps) and grains, ordered by (key, grain). */
typedef struct ff_heap {
    long *hk;
    int *hg;
    size_t hn, hcap;
} ff_heap;

/* Free-flight scheduler (dem_freeflight.c). A grain is active (stepped every step) or free: then
 * its flight base (dem_flight) gives its state at any step and it is stepped again from step
 * wake on. The arrays act, wake, pwake, mstep are the scheduler's state
 * (snapshots and the rollback checkpoint keep them); everything else here is derived from them
 * and from the pair list (rebuilt when dirty). */
typedef struct dem_ff {
    int on;
    unsigned char *act;       /* n: stepped every step */
    long *wake;               /* n: free: first step it is stepped again; active: first step it may be freed */
    long *pwake;              /* n: free: the plates' part of wake (its own flight's) */
    long *mstep;              /* n: free: first step at which it has moved skin/2 from x0, y0 (LONG_MAX: never) */
    int *al;                  /* active grains (na) */
    size_t na;
    int *cand;                /* scratch: grains to free, in index order */
    ff_heap heap[2];          /* wake-up heaps of the two halves (grains [0, n/2) and [n/2, n)) */
    int *adj_off, *adj;       /* n + 1, 2 npairs: the pairs of each grain (CSR) */
    size_t adj_cap;
    long *pstamp;             /* npairs: step at which a pair was last looked at */
    size_t pcap;
    long next_move;           /* lowest mstep of the free grains (or later: then checked) */
    int dirty;                /* derived structures to rebuild before the next step */
    long *pt;                 /* npairs: scratch of a list build, the pair wake of two free grains */
    size_t ptcap;
    int cmd;                  /* to the helper threads: 1 = join a list build at step cmd_step, 2 = run half 1
                                 from step cmd_step to split_end, 0 = chunk done */
    long cmd_step;
    _Atomic long split_end;   /* the current split interval's end (brought forward by a half that meets a border wake) */
    void *cmd_ctx;            /* half 1's context (dem_freeflight.c) */
    unsigned char *bord;      /* n: the grain has a pair with a grain of the other half (derived from the list) */
    int *blist;               /* the border grains (nb) */
    size_t nb;
    int *hal[2], *hcand[2];   /* n each: the halves' active lists and candidates during a split interval */
    int *xj[2];               /* a half's deferred wake-time updates of the other half's grains (grain, step) */
    long *xt[2];
    size_t xcap[2];
    int hstat[2];             /* a half's result: 0 done, 1 it met something the halves cannot do apart */
    long serial_until;        /* no split intervals before this step (a chunk redone after such a meeting) */
    long splits, split_steps, redos; /* counters since creation (not part of the state) */
    int rb_fail;              /* a list build ran out of memory (seen by the whole team) */
    int hfail[2];             /* building half h's heap ran out of memory */
    long grain_steps, flights; /* counters since creation */
} dem_ff;

typedef struct dem_checkpoint {
    double *g;
    int *id;
    unsigned char *wall, *touch;
    dem_pairs pairs;
    long step;
    long ncoll, nimp_floor, nimp_ceil;
    unsigned char *ff_act;    /* the scheduler's arrays (dem.skip) */
    long *ff_wake, *ff_pwake, *ff_mstep;
    long ff_grain_steps, ff_flights;
    long rebuilds, last_sort;
    int valid;
} dem_checkpoint;

struct vb_dem {
    vb_dem_params p;
    size_t n;
    double L;                 /* box side, sigma */
    double h, A, g;           /* gap and amplitude (sigma), gravity (sigma f^2) */
    long spp;                 /* steps per period */
    double dt;                /* periods */
    double K_gg, K_gw;        /* Hertz K, reduced: F = K d^1.5 */
    double G_gg, G_gw;        /* damping prefactor c sqrt(m* K) */
    double T_gg, T_gw;        /* Mindlin prefactor 8 G* sqrt(R*): k_t = T sqrt(d) */
    double mu_gg, mu_gw;
    double inv_I;             /* 1 / I, I = m sigma^2 / 10 = 0.1 */
    double max_ov;
    double vmax_gg, vmax_gw;  /* impact speeds whose Hertz contact lasts DEM_MIN_CONTACT_STEPS steps, sigma f */
    double v_ref, nref_gg, nref_gw; /* Hertz contact time in steps at speed v_ref (sigma f) */
    double vlim;              /* runaway speed: a radius per step, sigma f */
    int rot, tan_gg, tan_gw;  /* rotation integrated; tangential forces on */
    int lmp;                  /* VB_DEM_CONTACT_LAMMPS: LAMMPS' terms (dem_contact.h, dem.c) */
    int nthreads;
    int nslots;               /* per-thread slots: nthreads, at least 2 (the halves of free-flight skipping) */
    vb_dem_info info;

    double *g_block;          /* G_NFIELDS fields of fs doubles each (n used) */
    size_t fs;                /* field stride, doubles */
    double *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz;
    double *awx, *awy, *awz, *twx, *twy, *twz, *x0, *y0, *sfx, *sfy, *scx, *scy;
    double *pvx, *pvy, *pvz, *pwx, *pwy, *pwz;
    double *xb, *yb, *zb, *vzb, *sb;
    double hgdt;              /* g dt / 2: gravity's share of the velocity prediction (0 while the
                                 stored velocities are full-step ones) */
    int onset;                /* first contact steps use vb_dem_onset_mean (0 for prepared states) */
    unsigned char *wall, *touch;
    unsigned char *busy;      /* grain is on its thread's busy list */
    unsigned char *near;      /* grain needs the plate forces this step (scratch of the grain phase) */
    /* Grains are kept in cell order (re-sorted at every neighbour-list build, so that a thread's
     * range of grains is a strip of the box and the threads share only the grains at the strip
     * edges): id[k] is the caller's index of the grain stored at k, slot[i] where grain i is. */
    int *id, *slot;
    double *sort_d;           /* nthreads x n: scratch of the re-sort */
    int *cell_fill;           /* nc^2: scratch of the binning */
    dem_rebuild rb;
    int *sort_i;              /* 2 n: scratch of the re-sort */

    dem_pairs pairs;
    /* cell grid scratch */
    int nc;                   /* cells per side */
    int *cell_start, *cell_list;

    long step;
    long ncoll, nimp_floor, nimp_ceil, rebuilds;
    dem_slot *slots;
    /* the team's shared words, apart from the read-mostly fields above (vb_dem is allocated
     * 64-byte aligned) */
    _Alignas(64) dem_job job;
    _Alignas(64) dem_pool pool;
    _Alignas(64) dem_checkpoint ck;
    dem_ff ff;
};

/* dem_init.c: initial positions and velocities (grains sorted by cell for locality). */
/* Above this phi the initial positions come from the lattice alone (dem_init.c). */
#define DEM_RSA_PHI_MAX 0.45

int dem_init_state(vb_dem *w, gsl_rng *rng, vb_err *err);
/* dem_contact.c */
double dem_hertz_tau(void);

/* dem_params.c: the whole parameter struct against its ranges (VB_OK or VB_ERR_INPUT). */
int dem_validate(const vb_dem_params *p, vb_err *err);

/* dem_neighbour.c: the pair list's storage, and the neighbour-list build (by the threads of a
 * team, or by one: dem_rebuild). -1 when out of memory. */
int dem_pairs_reserve(dem_pairs *P, size_t cap);
void dem_pairs_free(dem_pairs *P);
int dem_pairs_copy(dem_pairs *dst, const dem_pairs *src);
int dem_rebuild_team(vb_dem *w, int tid, int nt, dem_barrier *bar, long step);
int dem_rebuild_alone(vb_dem *w);

/* dem_step.c */
/* Full-step accelerations (gravity, plates, pairs in pair order) into a (6 n). */
void dem_total_accel(const vb_dem *w, double *a);
/* Per-thread buffers sized for the pair list and the grains; -1 when out of memory. */
int dem_slots_reserve(vb_dem *w);
/* Forces at the current state without moving (creation, set_grain, set_step). */
void dem_forces_in_place(vb_dem *w);
/* Stored half-step velocities to full-step ones (sign +1) or back (-1); -1 when out of memory. */
int dem_shift_velocities(vb_dem *w, double sign);
/* Runaway or non-finite half-step velocity or spin of grain i: its largest component, else 0. */
double dem_runaway_speed(const vb_dem *w, size_t i);
/* Thread tid's lists at the start of a chunk (its pair range and contacts, busy and kicked grains),
 * for a team of nt threads. */
void dem_chunk_lists(vb_dem *w, int tid, int nt);
/* The step loop of one chunk, run by thread tid of the team. */
void dem_team_body(vb_dem *w, int tid);

/* dem_freeflight.c (dem.skip) */
int dem_ff_alloc(vb_dem *w);
void dem_ff_free(vb_dem *w);
/* One chunk of w->job.nsteps steps on the calling thread, filling w->job as dem_team_body; the
 * pool's workers (started for the chunk) run dem_ff_helper and join its neighbour-list builds. */
void dem_ff_body(vb_dem *w);
void dem_ff_helper(vb_dem *w, int tid);
/* Grain i's position at the current step and half-step velocity (analytic for a free grain). */
void dem_ff_state(const vb_dem *w, size_t i, double s[6]);
/* Bring every free grain to the current step and make it active (before the state is changed
 * from outside: set_grain, set_step). */
void dem_ff_flush(vb_dem *w);
/* dem_threads.c */
void dem_barrier_init(dem_barrier *b, int n);
void dem_barrier_wait(dem_barrier *b);
void dem_barrier_wait_serial(dem_barrier *b);
void dem_barrier_wait_idle(dem_barrier *b);
void dem_pool_start(vb_dem *w);
void dem_pool_stop(vb_dem *w);
void dem_pool_wake(vb_dem *w);

/* The team's barrier; none for a team of one. */
static inline void team_barrier(dem_barrier *b) {
    if (b) dem_barrier_wait(b);
}

/* The same after a serial stage. */
static inline void team_barrier_serial(dem_barrier *b) {
    if (b) dem_barrier_wait_serial(b);
}

/* The flight of a grain between contact kicks, in closed form. The leapfrog under gravity alone
 * is a parabola on the step grid: from the base (x, y, z at step sb, after the last kick, with
 * the velocities v of sb + 1/2), k = s - sb steps later
 *   v_z = v_z,b - k g dt,  z = z_b + k dt v_z,b - g dt^2 k (k + 1) / 2,  x = x_b + k dt v_x.
 * The step evaluates it for every grain (a kicked grain's base is reset at the kick, so k = 1
 * there), and free-flight skipping evaluates the same expression at any step, so that the two
 * give the same numbers, bit for bit (dem_freeflight.c). One expression, used by both. */
static inline void dem_flight(double xb, double yb, double zb, double vzb, double vx, double vy, double k,
                              double dt, double gdt, double *x, double *y, double *z, double *vz) {
    *x = xb + k * (vx * dt);
    *y = yb + k * (vy * dt);
    *z = zb + (k * (vzb * dt) - (gdt * dt) * (0.5 * k * (k + 1.0)));
    *vz = vzb - k * gdt;
}

/* Grain i's flight base := its current state at step s. */
static inline void dem_rebase(vb_dem *w, size_t i, long s) {
    w->xb[i] = w->x[i];
    w->yb[i] = w->y[i];
    w->zb[i] = w->z[i];
    w->vzb[i] = w->vz[i];
    w->sb[i] = (double)s;
}

/* Plate height and velocity at a step. */
static inline void plate_at(const vb_dem *w, long step, double *zb, double *vw) {
    /* exact phase: the argument is reduced with integers, so it stays exact over long runs */
    double ph = TWO_PI * (double)(step % w->spp) / (double)w->spp;
    *zb = w->A * sin(ph);
    *vw = TWO_PI * w->A * cos(ph);
}


#endif
