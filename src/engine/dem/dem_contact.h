/* DEM engine: the contact kernels of a step (grain-plate and grain-grain forces), inline so that
 * the step loop (dem_step.c) keeps them in its hot paths. Internal to src/engine/dem.
 * Model (DESIGN.md 3): monodisperse spheres (diameter 1, mass 1 in reduced units) between two
 * flat plates z_floor = A sin(2 pi t), z_ceil = z_floor + h; gravity -g z; periodic in x, y.
 * Contacts (grain-grain and grain-plate; plates are walls of the grains' material):
 *   normal     F_n = K d^(3/2) + c sqrt(m* K) d^(1/4) d'   (Hertz + Tsuji et al. 1992), F_n >= 0
 *   tangential F_t = -k_t xi - eta_t v_t, k_t = 8 G* sqrt(R* d) (Mindlin 1949, no-slip stiffness),
 *              eta_t = eta_n, |F_t| <= mu F_n (Coulomb; at the limit xi is set so that the
 *              spring alone gives the sliding force, as in Cundall & Strack 1979).
 *   xi is the tangential displacement accumulated over the contact, kept in the tangent plane
 *   (projected and rescaled each step) and dropped when the contact ends.
 * E* = E / (2 (1 - nu^2)), G* = G / (2 (2 - nu)), G = E / (2 (1 + nu)); R* = 1/4 (grain-grain),
 * 1/2 (grain-plate); m* = 1/2, 1.
 * The damping terms take the predicted full-step velocity and a fresh contact's first step uses
 * the onset mean (dem_step.c explains the integration). */
#ifndef VIBRO_DEM_CONTACT_H
#define VIBRO_DEM_CONTACT_H

#include "dem_internal.h"

#include <limits.h>
#include <math.h>

/* Time since the interpolated start of a contact found with overlap d at approach speed v_a:
 * the tangential spring of a fresh contact has only grown for that long (at most dt). */
static inline double contact_age(double d, double v_a, double dt) {
    return v_a > 0 && d < v_a * dt ? d / v_a : dt;
}

/* Plate contact of grain i (s = +1 floor, normal +z; s = -1 ceiling, normal -z) with overlap d,
 * plate velocity vw; adds to the acceleration a and angular acceleration al and updates the
 * spring (hx, hy). Returns the approach speed (predicted full-step), sigma f. */
static inline double plate_contact(const vb_dem *w, size_t i, double s, double d, double vw, int onset,
                                 double *hx, double *hy, double a[3], double al[3]) {
    double sd = sqrt(d);
    /* separation speed along the normal from the predicted full-step velocity */
    double vn = s * (((w->vz[i] + w->pvz[i]) - w->hgdt) - vw);
    int fresh = onset && w->onset && !w->lmp;
    double qd = fresh ? vb_dem_onset_mean(d, -vn, w->dt) : sqrt(sd);
    double Fn = w->K_gw * d * sd - w->G_gw * qd * vn;
    if (Fn < 0 && !w->lmp) Fn = 0; /* LAMMPS (no limit_damping): the damping may pull */
    a[2] += s * Fn;
    if (w->tan_gw) {
        /* contact point at -s R z: its velocity is v + omega x (-s R z); the spring grows with
         * the half-step slip (midpoint rule), the damping sees the predicted full-step slip */
        double vtx = w->vx[i] - s * GRAIN_R * w->wy[i];
        double vty = w->vy[i] + s * GRAIN_R * w->wx[i];
        double ptx = (w->vx[i] + w->pvx[i]) - s * GRAIN_R * (w->wy[i] + w->pwy[i]);
        double pty = (w->vy[i] + w->pvy[i]) + s * GRAIN_R * (w->wx[i] + w->pwx[i]);
        double dt = fresh ? contact_age(d, -vn, w->dt) : w->dt;
        double ex = *hx + vtx * dt, ey = *hy + vty * dt;
        double kt = w->T_gw * sd, et = w->G_gw * qd;
        double Fx = -kt * ex - et * ptx, Fy = -kt * ey - et * pty;
        double F2 = Fx * Fx + Fy * Fy, lim = w->mu_gw * fabs(Fn);
        if (F2 > lim * lim) {
            double sc = lim / sqrt(F2);
            Fx *= sc;
            Fy *= sc;
            ex = -(Fx + et * ptx) / kt;
            ey = -(Fy + et * pty) / kt;
        }
        *hx = ex;
        *hy = ey;
        a[0] += Fx;
        a[1] += Fy;
        /* torque (-s R z) x F */
        al[0] += s * GRAIN_R * Fy * INV_INERTIA;
        al[1] -= s * GRAIN_R * Fx * INV_INERTIA;
    }
    return -vn;
}

static inline void mark_busy(vb_dem *w, size_t i, dem_slot *ts) {
    if (!w->busy[i]) {
        w->busy[i] = 1;
        ts->bl[ts->nbl++] = (int)i;
    }
}

/* Add pair k's terms to grain g (the stepped grain phase and the free-flight step loop), its i (side = 1: + the force) or its j (side = -1: - the force;
 * the torque is the same for both, equal spheres). */
static inline void dem_pair_term(vb_dem *w, const dem_pairs *P, int k, size_t g, int side, dem_slot *ts) {
    if (side > 0) {
        w->awx[g] += P->fx[k];
        w->awy[g] += P->fy[k];
        w->awz[g] += P->fz[k];
    } else {
        w->awx[g] -= P->fx[k];
        w->awy[g] -= P->fy[k];
        w->awz[g] -= P->fz[k];
    }
    w->twx[g] += P->tx[k];
    w->twy[g] += P->ty[k];
    w->twz[g] += P->tz[k];
    mark_busy(w, g, ts);
}

/* Plate forces on grain i at the current position (plate at zb moving at vw): the wall
 * acceleration goes to aw / tw (zero beforehand) and the grain joins the thread's busy list.
 * Records an overlap beyond max_overlap in ts. */
static inline void plate_grain(vb_dem *w, size_t i, double zb, double vw, dem_slot *ts) {
    double z = w->z[i];
    double a[3] = {0, 0, 0}, al[3] = {0, 0, 0};
    double df = GRAIN_R - (z - zb);
    double dc = GRAIN_R - (zb + w->h - z);
    unsigned char ws = w->wall[i];
    int bad = BAD_NONE;
    double bval = 0;
    if (df > 0) {
        if (df > w->max_ov) {
            bad = BAD_FLOOR;
            bval = df;
        }
        int onset = !(ws & W_FLOOR);
        ts->nimp_floor += onset;
        ws |= W_FLOOR;
        double va = plate_contact(w, i, 1.0, df, vw, onset, &w->sfx[i], &w->sfy[i], a, al);
        /* checked at the onset only: the speed of a contact only drops while it lasts */
        if (onset && w->onset && va > w->vmax_gw && bad == BAD_NONE) {
            bad = BAD_FAST_FLOOR;
            bval = va;
        }
    } else if (ws & W_FLOOR) {
        ws &= (unsigned char)~W_FLOOR;
        w->sfx[i] = w->sfy[i] = 0;
    }
    if (dc > 0) {
        if (dc > w->max_ov) {
            bad = BAD_CEIL;
            bval = dc;
        }
        int onset = !(ws & W_CEIL);
        ts->nimp_ceil += onset;
        ws |= W_CEIL;
        double va = plate_contact(w, i, -1.0, dc, vw, onset, &w->scx[i], &w->scy[i], a, al);
        if (onset && w->onset && va > w->vmax_gw && bad == BAD_NONE) {
            bad = BAD_FAST_CEIL;
            bval = va;
        }
    } else if (ws & W_CEIL) {
        ws &= (unsigned char)~W_CEIL;
        w->scx[i] = w->scy[i] = 0;
    }
    w->wall[i] = ws;
    if (ws) {
        w->touch[i] |= ws;
        w->awx[i] = a[0];
        w->awy[i] = a[1];
        w->awz[i] = a[2];
        if (w->rot) {
            w->twx[i] = al[0];
            w->twy[i] = al[1];
        }
        mark_busy(w, i, ts);
    }
    if (bad != BAD_NONE && (long)i < ts->bad) {
        ts->bad = (long)i;
        ts->bad_kind = bad;
        ts->bad_val = bval;
    }
}

/* Pair k at the current positions, half-step velocities and predicted full-step velocities:
 * contact force into the pair buffers; returns 1 when in contact. */
static inline int pair_force(vb_dem *w, size_t k, dem_slot *ts) {
    dem_pairs *P = &w->pairs;
    int i = P->i[k], j = P->j[k];
    double dx = w->x[i] - w->x[j] + P->sx[k];
    double dy = w->y[i] - w->y[j] + P->sy[k];
    double dz = w->z[i] - w->z[j];
    double r2 = dx * dx + dy * dy + dz * dz;
    if (r2 >= 1.0) {
        if (P->c[k]) {
            P->c[k] = 0;
            P->hx[k] = P->hy[k] = P->hz[k] = 0;
        }
        return 0;
    }
    double r = sqrt(r2);
    double d = 1.0 - r;
    if (!(d <= w->max_ov)) {
        /* the step fails: no force, so that r = 0 (coincident centres) is never divided by */
        if ((long)k < ts->bad) {
            ts->bad = (long)k;
            ts->bad_kind = BAD_PAIR;
            ts->bad_val = d;
        }
        return 0;
    }
    double inv = 1.0 / r; /* r >= 1 - max_overlap >= 0.8 */
    double nx = dx * inv, ny = dy * inv, nz = dz * inv; /* from j to i */
    int onset = !P->c[k];
    if (onset) {
        P->c[k] = 1;
        ts->ncoll++;
    }
    double vrx = w->vx[i] - w->vx[j], vry = w->vy[i] - w->vy[j], vrz = w->vz[i] - w->vz[j];
    /* predicted full-step relative velocity (gravity's share cancels between the grains) */
    double prx = (w->vx[i] + w->pvx[i]) - (w->vx[j] + w->pvx[j]);
    double pry = (w->vy[i] + w->pvy[i]) - (w->vy[j] + w->pvy[j]);
    double prz = (w->vz[i] + w->pvz[i]) - (w->vz[j] + w->pvz[j]);
    double vn = prx * nx + pry * ny + prz * nz;
    double sd = sqrt(d);
    int first = onset && w->onset, fresh = first && !w->lmp;
    if (first && -vn > w->vmax_gg && (long)k < ts->bad) {
        /* checked at the onset only: the speed of a contact only drops while it lasts */
        ts->bad = (long)k;
        ts->bad_kind = BAD_FAST_PAIR;
        ts->bad_val = -vn;
    }
    double qd = fresh ? vb_dem_onset_mean(d, -vn, w->dt) : sqrt(sd);
    double Fn = w->K_gg * d * sd - w->G_gg * qd * vn;
    if (Fn < 0 && !w->lmp) Fn = 0; /* LAMMPS (no limit_damping): the damping may pull */
    double fx = Fn * nx, fy = Fn * ny, fz = Fn * nz;
    double tx = 0, ty = 0, tz = 0;
    if (w->tan_gg) {
        /* contact-point relative velocity: v_i - v_j - R (w_i + w_j) x n, at the half step (the
         * spring increment, midpoint rule) and predicted at the full step (the damping) */
        double sx = w->wx[i] + w->wx[j], sy = w->wy[i] + w->wy[j], sz = w->wz[i] + w->wz[j];
        double cx = sy * nz - sz * ny, cy = sz * nx - sx * nz, cz = sx * ny - sy * nx;
        double ux = vrx - GRAIN_R * cx, uy = vry - GRAIN_R * cy, uz = vrz - GRAIN_R * cz;
        double un = ux * nx + uy * ny + uz * nz;
        double vtx = ux - un * nx, vty = uy - un * ny, vtz = uz - un * nz;
        double qx = (w->wx[i] + w->pwx[i]) + (w->wx[j] + w->pwx[j]);
        double qy = (w->wy[i] + w->pwy[i]) + (w->wy[j] + w->pwy[j]);
        double qz = (w->wz[i] + w->pwz[i]) + (w->wz[j] + w->pwz[j]);
        double qcx = qy * nz - qz * ny, qcy = qz * nx - qx * nz, qcz = qx * ny - qy * nx;
        double px = prx - GRAIN_R * qcx, py = pry - GRAIN_R * qcy, pz = prz - GRAIN_R * qcz;
        double pn = px * nx + py * ny + pz * nz;
        double ptx = px - pn * nx, pty = py - pn * ny, ptz = pz - pn * nz;
        /* spring: rotate into the current tangent plane keeping its length, then accumulate
         * (LAMMPS: only when the normal part's force exceeds 1e-10 of the Coulomb limit) */
        double kt = w->T_gg * sd, et = w->G_gg * qd;
        double ex = P->hx[k], ey = P->hy[k], ez = P->hz[k];
        double e2 = ex * ex + ey * ey + ez * ez;
        double en = e2 > 0 ? ex * nx + ey * ny + ez * nz : 0;
        if (e2 > 0 && (!w->lmp || fabs(en) * kt > 1e-10 * w->mu_gg * fabs(Fn))) {
            ex -= en * nx;
            ey -= en * ny;
            ez -= en * nz;
            double p2 = ex * ex + ey * ey + ez * ez;
            if (p2 > 0) {
                double sc = sqrt(e2 / p2);
                ex *= sc;
                ey *= sc;
                ez *= sc;
            }
        }
        double dt = fresh ? contact_age(d, -vn, w->dt) : w->dt;
        ex += vtx * dt;
        ey += vty * dt;
        ez += vtz * dt;
        double Fx = -kt * ex - et * ptx, Fy = -kt * ey - et * pty, Fz = -kt * ez - et * ptz;
        double F2 = Fx * Fx + Fy * Fy + Fz * Fz, lim = w->mu_gg * fabs(Fn);
        if (F2 > lim * lim) {
            double sc = F2 > 0 ? lim / sqrt(F2) : 0;
            Fx *= sc;
            Fy *= sc;
            Fz *= sc;
            ex = -(Fx + et * ptx) / kt;
            ey = -(Fy + et * pty) / kt;
            ez = -(Fz + et * ptz) / kt;
        }
        P->hx[k] = ex;
        P->hy[k] = ey;
        P->hz[k] = ez;
        fx += Fx;
        fy += Fy;
        fz += Fz;
        /* torque on i: (-R n) x F_t; on j: (R n) x (-F_t), the same (LAMMPS: the lever is the
         * distance to the middle of the overlap, R - d/2) */
        double lev = w->lmp ? GRAIN_R - 0.5 * d : GRAIN_R;
        tx = -lev * (ny * Fz - nz * Fy) * INV_INERTIA;
        ty = -lev * (nz * Fx - nx * Fz) * INV_INERTIA;
        tz = -lev * (nx * Fy - ny * Fx) * INV_INERTIA;
    }
    P->fx[k] = fx;
    P->fy[k] = fy;
    P->fz[k] = fz;
    P->tx[k] = tx;
    P->ty[k] = ty;
    P->tz[k] = tz;
    return 1;
}

#endif
