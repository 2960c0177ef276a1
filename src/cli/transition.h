/* The protocol of vibro transition, independent of engines and processes: where to run next,
 * and what the outcomes say (phi_c with its error, hysteresis, the order of the transition).
 * The command (cmd_transition.c) runs the points it asks for; the unit test feeds it a synthetic
 * outcome function. Only src/cli and its tests include this.
 *
 * Protocol (README "vibro transition"):
 *  1. Coarse pass: n_coarse equally spaced values over [a, b], each from a hot and a cold start,
 *     `seeds` seeds each. A (value, start) is active when at least half of its seeds are (ties
 *     active).
 *  2. For each start, the bracket is the last absorbing value (counted from the absorbing end of
 *     the range, found from the hot outcomes at a and b) and its active neighbour; new values
 *     are placed inside each bracket (m per bracket and round, evenly spaced, m from the free
 *     slots) until the bracket is at most 2 tol wide. phi_c = the hot bracket's midpoint +- half
 *     its width; phi_c_cold likewise from the cold starts.
 *  3. Near phi_c: both starts at the hot bracket's active end and at the values between it and
 *     the cold bracket (every 2 tol, at most 6); hot starts at 3 values beyond it (every 2 tol)
 *     for the onset fit.
 *  4. Bistability at a value: Fisher's exact test, one-sided, of "hot seeds survive more often
 *     than cold seeds"; p < 0.05 is hysteresis (needs seeds >= 4: 4 of 4 against 0 of 4 gives
 *     p = 1/70).
 *  5. Order: hysteresis at some value -> "discontinuous (hysteresis)". Else the onset fit: the
 *     active hot values nearest phi_c (the bracket's active end and the 3 beyond) are fitted
 *     with T_ss = c (x - x0)^beta, beta = 0.583 (2D directed percolation), as a straight line
 *     in T_ss^(1/beta) weighted by the errors. A continuous onset puts x0 at phi_c or beyond it
 *     (a mean-field onset, beta = 1, curves the line so that x0 lies past phi_c); a jump puts x0
 *     inside the absorbing side. x0 below the bracket's absorbing end by more than
 *     max(2 sigma_x0, 2 tol) -> "discontinuous (jump)", else "continuous". Fewer than 3 active
 *     values for the fit -> "undecided". No change of the hot outcome over [a, b] -> "none". */
#ifndef VIBRO_TRANSITION_H
#define VIBRO_TRANSITION_H

#define VB_TR_MAX_SEEDS 64
#define VB_TR_DP_BETA 0.583

enum { VB_TR_HOT = 0, VB_TR_COLD = 1 };

typedef struct vb_tr_point {
    double x;
    int start;                       /* VB_TR_HOT or VB_TR_COLD */
    int round;                       /* the round that asked for it */
    int n_done;                      /* seeds recorded */
    int active[VB_TR_MAX_SEEDS];     /* per seed: 1 active, 0 absorbing */
    double T[VB_TR_MAX_SEEDS], T_err[VB_TR_MAX_SEEDS];
} vb_tr_point;

typedef struct vb_tr {
    double a, b, tol;
    int seeds, n_coarse;
    int round;
    int dir;                         /* +1: absorbing at a, active at b; -1 the reverse; 0 unknown */
    vb_tr_point *pts;
    int npts, cap;
    int phase;                       /* 0 coarse asked, 1 refining, 2 near phi_c asked, 3 done */
} vb_tr;

typedef struct vb_tr_verdict {
    char order[40];                  /* continuous, discontinuous (hysteresis), discontinuous (jump), undecided, none */
    double phi_c, phi_c_err;         /* from hot starts */
    double phi_c_cold, phi_c_cold_err; /* from cold starts (NaN if the cold outcome never changes) */
    double x_lo, x_hi;               /* the hot bracket: absorbing end, active end */
    double T_below, T_below_err;     /* T_ss (mean over seeds, hot) at x_lo and x_hi */
    double T_above, T_above_err;
    double fisher_p;                 /* smallest p of the bistability test (1 if none tested) */
    double x_bistable;               /* its value (NaN if none) */
    int n_bistable;                  /* values with p < 0.05 */
    double x0, x0_err;               /* intercept of the DP onset fit (NaN if not fitted) */
    int n_fit;
    char evidence[600];
} vb_tr_verdict;

/* Start a search over [a, b] (a < b) to tolerance tol with `seeds` seeds per (value, start). */
int vb_tr_init(vb_tr *s, double a, double b, double tol, int seeds, int n_coarse);
void vb_tr_free(vb_tr *s);
/* Ask for the next round: appends points (every one needs s->seeds runs) and returns how many
 * were added; 0 when the search is done. slots: runs that can go at once (sets how many values
 * a bracket gets per round). Every point asked before must have all its seeds recorded. */
int vb_tr_next(vb_tr *s, int slots);
/* Record seed j of point i. */
void vb_tr_record(vb_tr *s, int i, int j, int active, double T, double T_err);
/* Whether (value, start) point i is active (at least half its seeds). */
int vb_tr_active(const vb_tr_point *p);
/* Fisher's exact one-sided p of k1 of n1 against k2 of n2 (P(K1 >= k1) given the margins). */
double vb_tr_fisher(int k1, int n1, int k2, int n2);
/* What the outcomes say. */
void vb_tr_classify(const vb_tr *s, vb_tr_verdict *v);

#endif
