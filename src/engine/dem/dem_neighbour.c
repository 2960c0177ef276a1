/* DEM engine: the neighbour list. A 2D cell grid in x-y builds a Verlet list of pairs within 1 + skin; it is rebuilt
 * when a grain has moved skin/2 in x-y. Contact state is per pair and carried across rebuilds.
 * Every DEM_SORT_EVERY builds also re-sort the grains into cell order (as LAMMPS' atom sorting
 * does; dem.sort): the grains of a thread's index range then fill a strip of the box, the
 * threads share the grains of the strip edges only, and neighbours sit close in memory. The
 * caller's grain indices are kept through the id / slot maps; when and how the grains are
 * sorted depends on positions and the build count only, never on the thread count.
 * The build is shared by the threads of a step (dem_rebuild_team): thread 0 saves the contacts,
 * bins and renumbers, the threads permute the fields and search their grain ranges, thread 0
 * joins the ranges' pairs in grain order, so the list is the same for any thread count. */
#include "dem_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ---------------------------------------------------------------- memory */

int dem_pairs_reserve(dem_pairs *P, size_t cap) {
    if (cap <= P->cap) return 0;
    cap = cap < 64 ? 64 : cap + cap / 2;
    int **ip[] = {&P->i, &P->j};
    for (int k = 0; k < 2; k++) {
        int *q = realloc(*ip[k], cap * sizeof **ip[k]);
        if (!q) return -1;
        *ip[k] = q;
    }
    double **dp[] = {&P->sx, &P->sy, &P->hx, &P->hy, &P->hz, &P->fx, &P->fy, &P->fz, &P->tx, &P->ty, &P->tz};
    for (size_t k = 0; k < sizeof dp / sizeof dp[0]; k++) {
        double *q = realloc(*dp[k], cap * sizeof(double));
        if (!q) return -1;
        *dp[k] = q;
    }
    unsigned char *c = realloc(P->c, cap);
    if (!c) return -1;
    P->c = c;
    c = realloc(P->overlap, cap);
    if (!c) return -1;
    P->overlap = c;
    P->cap = cap;
    return 0;
}

void dem_pairs_free(dem_pairs *P) {
    free(P->i); free(P->j); free(P->sx); free(P->sy); free(P->hx); free(P->hy); free(P->hz);
    free(P->fx); free(P->fy); free(P->fz); free(P->tx); free(P->ty); free(P->tz); free(P->c);
    free(P->overlap);
    free(P->goff);
    memset(P, 0, sizeof *P);
}

/* Deep copy of the pair list (dst grows as needed). */
int dem_pairs_copy(dem_pairs *dst, const dem_pairs *src) {
    if (dem_pairs_reserve(dst, src->n) != 0) return -1;
    size_t n = src->n;
    dst->n = n;
    if (n == 0) return 0;
    memcpy(dst->i, src->i, n * sizeof(int));
    memcpy(dst->j, src->j, n * sizeof(int));
    const double *s[] = {src->sx, src->sy, src->hx, src->hy, src->hz, src->fx, src->fy, src->fz, src->tx, src->ty, src->tz};
    double *d[] = {dst->sx, dst->sy, dst->hx, dst->hy, dst->hz, dst->fx, dst->fy, dst->fz, dst->tx, dst->ty, dst->tz};
    for (size_t k = 0; k < sizeof s / sizeof s[0]; k++) memcpy(d[k], s[k], n * sizeof(double));
    memcpy(dst->c, src->c, n);
    dst->n = n;
    return 0;
}

/* ---------------------------------------------------------------- neighbour list */

/* A thread's candidate pairs of a build, in grain order. Returns -1 when out of memory. */
static int slot_pair_push(dem_slot *ts, int i, int j, double sx, double sy) {
    if (ts->pn == ts->pcap) {
        size_t cap = ts->pcap < 256 ? 256 : ts->pcap + ts->pcap / 2;
        int *pi = realloc(ts->pi, cap * sizeof *pi);
        if (!pi) return -1;
        ts->pi = pi;
        int *pj = realloc(ts->pj, cap * sizeof *pj);
        if (!pj) return -1;
        ts->pj = pj;
        double *px = realloc(ts->psx, cap * sizeof *px);
        if (!px) return -1;
        ts->psx = px;
        double *py = realloc(ts->psy, cap * sizeof *py);
        if (!py) return -1;
        ts->psy = py;
        ts->pcap = cap;
    }
    ts->pi[ts->pn] = i;
    ts->pj[ts->pn] = j;
    ts->psx[ts->pn] = sx;
    ts->psy[ts->pn] = sy;
    ts->pn++;
    return 0;
}

/* Pairs (i, j), j > i, of grain i (at xi, yi) with the grains of cell-order positions [q0, q1)
 * within rc2 in x-y, minimum image (positions in [0, L), L >= 3 rc), pushed in position order;
 * sorted: position q holds grain q, so the range starts past i. */
static inline void search_range(const vb_dem *w, dem_slot *ts, size_t i, double xi, double yi, int q0, int q1,
                                int sorted, double rc2) {
    const double L = w->L, hL = 0.5 * L;
    if (sorted && q0 <= (int)i) q0 = (int)i + 1;
    for (int q = q0; q < q1; q++) {
        int j = sorted ? q : w->cell_list[q];
        if ((size_t)j <= i) continue;
        /* nearest image: positions are in [0, L), so dx0 is in (-L, L); at |dx0| = L / 2 exactly
         * the pair is far beyond the cut-off either way */
        double dx0 = xi - w->x[j], dy0 = yi - w->y[j];
        double sx = dx0 > hL ? -L : (dx0 < -hL ? L : 0.0);
        double sy = dy0 > hL ? -L : (dy0 < -hL ? L : 0.0);
        double dx = dx0 + sx, dy = dy0 + sy;
        if (dx * dx + dy * dy >= rc2) continue;
        if (slot_pair_push(ts, (int)i, j, sx, sy) != 0) ts->rb_fail = 1;
    }
}

/* Build the pair list from scratch (positions wrapped into [0, L)), carrying the contact state
 * (history, contact flag) of pairs that are in contact now. Run by every thread of a team
 * (tid of nt, its barrier bar) or by one (0, 1, NULL). Stages: the threads wrap the positions
 * (a share each); thread 0 saves the contacts, bins the grains (counting sort) and renumbers
 * them; the threads permute the grain fields (a share of the fields each) and search the pairs
 * of their grain ranges; thread 0
 * joins the ranges' pairs in grain order (the list is the same for any thread count) and
 * restores the contacts. Returns -1 when out of memory (on thread 0; the other threads see it
 * through J->rebuild_fail after the caller's barrier). */
int dem_rebuild_team(vb_dem *w, int tid, int nt, dem_barrier *bar, long step) {
    const size_t n = w->n;
    const double L = w->L;
    dem_pairs *P = &w->pairs;
    dem_rebuild *R = &w->rb;
    const int nc = w->nc;
    const double inv_cs = nc / L;

    /* Wrap into the box (a share of the grains per thread): the positions of the build, and the
     * flights start again from them. */
    {
        size_t g0 = n * (size_t)tid / (size_t)nt, g1 = n * (size_t)(tid + 1) / (size_t)nt;
        for (size_t i = g0; i < g1; i++) {
            w->x[i] -= L * floor(w->x[i] / L);
            w->y[i] -= L * floor(w->y[i] / L);
            if (w->x[i] >= L) w->x[i] = 0; /* floor() round-off at the upper edge */
            if (w->y[i] >= L) w->y[i] = 0;
            w->x0[i] = w->x[i];
            w->y0[i] = w->y[i];
            dem_rebase(w, i, step);
        }
    }
    team_barrier(bar);

    if (tid == 0) {
        R->fail = 0;
        /* re-sort at the first build and then every DEM_SORT_EVERY builds: between two builds a
         * grain moves at most skin / 2, so the order decays slowly and a sort at every build
         * (a gather of every field) would cost more than the locality it restores */
        R->sort = w->p.sort && (w->rebuilds == 0 || w->rebuilds - R->last_sort >= DEM_SORT_EVERY);
        if (R->sort) R->last_sort = w->rebuilds;
        /* Save the contacts of the old list (i < j, grouped by i). */
        size_t nold = 0;
        for (size_t k = 0; k < P->n; k++) nold += P->c[k] != 0;
        if (nold > R->cap) {
            int *oi = realloc(R->oi, 2 * nold * sizeof *oi);
            double *oh = oi ? realloc(R->oh, 3 * nold * sizeof *oh) : NULL;
            if (oi) R->oi = oi;
            if (oh) R->oh = oh;
            if (!oi || !oh) R->fail = 1;
            else R->cap = nold;
        }
        R->nold = R->fail ? 0 : nold;
        int *oi = R->oi;
        double *oh = R->oh;
        size_t q = 0;
        for (size_t k = 0; k < P->n && !R->fail; k++) {
            if (!P->c[k]) continue;
            oi[2 * q] = P->i[k];
            oi[2 * q + 1] = P->j[k];
            oh[3 * q] = P->hx[k];
            oh[3 * q + 1] = P->hy[k];
            oh[3 * q + 2] = P->hz[k];
            q++;
        }

        /* Bin into cells (counting sort, cell order = grain order within). */
        int ncell = nc * nc;
        int *fill = w->cell_fill;
        memset(w->cell_start, 0, (size_t)(ncell + 1) * sizeof(int));
        for (size_t i = 0; i < n; i++) {
            int cx = (int)(w->x[i] * inv_cs), cy = (int)(w->y[i] * inv_cs);
            if (cx >= nc) cx = nc - 1;
            if (cy >= nc) cy = nc - 1;
            w->cell_start[cy * nc + cx + 1]++;
        }
        for (int c = 0; c < ncell; c++) w->cell_start[c + 1] += w->cell_start[c];
        memcpy(fill, w->cell_start, (size_t)ncell * sizeof *fill);
        for (size_t i = 0; i < n; i++) {
            int cx = (int)(w->x[i] * inv_cs), cy = (int)(w->y[i] * inv_cs);
            if (cx >= nc) cx = nc - 1;
            if (cy >= nc) cy = nc - 1;
            w->cell_list[fill[cy * nc + cx]++] = (int)i;
        }

        /* The new numbering (new index q holds old grain cell_list[q]): id / slot maps, and the
         * saved contacts in it, i < j (the history is that of i relative to j: it changes sign
         * when the two swap). The fields follow below. */
        if (R->sort) {
            const int *perm = w->cell_list;
            int *inv = w->sort_i, *nid = w->sort_i + n;
            for (size_t k = 0; k < n; k++) {
                inv[perm[k]] = (int)k;
                nid[k] = w->id[perm[k]];
            }
            memcpy(w->id, nid, n * sizeof(int));
            for (size_t k = 0; k < n; k++) w->slot[w->id[k]] = (int)k;
            for (size_t k = 0; k < R->nold; k++) {
                int a = inv[oi[2 * k]], b = inv[oi[2 * k + 1]];
                if (a > b) {
                    int t = a;
                    a = b;
                    b = t;
                    oh[3 * k] = -oh[3 * k];
                    oh[3 * k + 1] = -oh[3 * k + 1];
                    oh[3 * k + 2] = -oh[3 * k + 2];
                }
                oi[2 * k] = a;
                oi[2 * k + 1] = b;
            }
        }
    }
    team_barrier_serial(bar);
    if (R->fail) return tid == 0 ? -1 : 0;

    /* Re-sort the grain fields (and the byte arrays wall, touch, busy) into cell order: a
     * share of the fields per thread, each with its own scratch. */
    if (R->sort) {
        const int *perm = w->cell_list;
        double *sd = w->sort_d + (size_t)tid * n;
        for (int f = tid; f < G_NFIELDS + 3; f += nt) {
            if (f < G_NFIELDS) {
                double *base = w->g_block + (size_t)f * w->fs;
                for (size_t q = 0; q < n; q++) sd[q] = base[perm[q]];
                memcpy(base, sd, n * sizeof(double));
            } else {
                unsigned char *bytes = f == G_NFIELDS ? w->wall : f == G_NFIELDS + 1 ? w->touch : w->busy;
                unsigned char *bs = (unsigned char *)sd;
                for (size_t q = 0; q < n; q++) bs[q] = bytes[perm[q]];
                memcpy(bytes, bs, n);
            }
        }
        team_barrier(bar);
    }

    /* Pairs i < j within rc in x-y (minimum image: L >= 3 rc) of this thread's grains. */
    {
        dem_slot *ts = &w->slots[tid];
        ts->pn = 0;
        ts->rb_fail = 0;
        const double rc = 1.0 + w->p.skin, rc2 = rc * rc;
        const int sorted = R->sort; /* grain q is the q-th in cell order: j = q, j > i from i + 1 */
        size_t g0 = n * (size_t)tid / (size_t)nt, g1 = n * (size_t)(tid + 1) / (size_t)nt;
        for (size_t i = g0; i < g1 && !ts->rb_fail; i++) {
            double xi = w->x[i], yi = w->y[i];
            int cx = (int)(xi * inv_cs), cy = (int)(yi * inv_cs);
            if (cx >= nc) cx = nc - 1;
            if (cy >= nc) cy = nc - 1;
            for (int oy = -1; oy <= 1; oy++) {
                int ccy = cy + oy;
                ccy = ccy < 0 ? ccy + nc : (ccy >= nc ? ccy - nc : ccy);
                const int *cs = w->cell_start + (size_t)ccy * (size_t)nc;
                if (cx >= 1 && cx <= nc - 2) {
                    /* the three cells of the row are consecutive in cell order: one range */
                    search_range(w, ts, i, xi, yi, cs[cx - 1], cs[cx + 2], sorted, rc2);
                } else {
                    for (int ox = -1; ox <= 1; ox++) {
                        int ccx = cx + ox;
                        ccx = ccx < 0 ? ccx + nc : (ccx >= nc ? ccx - nc : ccx);
                        search_range(w, ts, i, xi, yi, cs[ccx], cs[ccx + 1], sorted, rc2);
                    }
                }
            }
        }
    }
    team_barrier(bar);
    if (tid != 0) return 0;

    /* Join the ranges' pairs in thread (= grain) order. */
    size_t np = 0;
    for (int t = 0; t < nt; t++) {
        if (w->slots[t].rb_fail) return -1;
        np += w->slots[t].pn;
    }
    if (dem_pairs_reserve(P, np) != 0) return -1;
    size_t k0 = 0;
    for (int t = 0; t < nt; t++) {
        const dem_slot *ts = &w->slots[t];
        if (ts->pn == 0) continue; /* (its arrays may not exist yet) */
        memcpy(P->i + k0, ts->pi, ts->pn * sizeof(int));
        memcpy(P->j + k0, ts->pj, ts->pn * sizeof(int));
        memcpy(P->sx + k0, ts->psx, ts->pn * sizeof(double));
        memcpy(P->sy + k0, ts->psy, ts->pn * sizeof(double));
        k0 += ts->pn;
    }
    if (np > 0) {
        double *zero[] = {P->hx, P->hy, P->hz, P->fx, P->fy, P->fz, P->tx, P->ty, P->tz};
        for (size_t f = 0; f < sizeof zero / sizeof zero[0]; f++) memset(zero[f], 0, np * sizeof(double));
        memset(P->c, 0, np);
    }
    P->n = np;

    /* Per-grain start of its i-segment, to find the old contacts. */
    if (!P->goff && !(P->goff = malloc((n + 1) * sizeof *P->goff))) return -1;
    memset(P->goff, 0, (n + 1) * sizeof(int));
    for (size_t k = 0; k < np; k++) P->goff[P->i[k] + 1]++;
    for (size_t i = 0; i < n; i++) P->goff[i + 1] += P->goff[i];
    for (size_t q = 0; q < R->nold; q++) {
        int i = R->oi[2 * q], j = R->oi[2 * q + 1];
        for (int k = P->goff[i]; k < P->goff[i + 1]; k++) {
            if (P->j[k] != j) continue;
            P->c[k] = 1;
            P->hx[k] = R->oh[3 * q];
            P->hy[k] = R->oh[3 * q + 1];
            P->hz[k] = R->oh[3 * q + 2];
            break;
        }
    }
    w->rebuilds++;
    return 0;
}

/* The build outside the team (creation, set_grain). */
int dem_rebuild_alone(vb_dem *w) { return dem_rebuild_team(w, 0, 1, NULL, w->step); }

