/* Isolated grain between the two vibrating plates (see vibro/syncmap.h).
 *
 * Contact law: the DEM engine's grain-plate normal force, Hertz with Tsuji damping (in the
 * LAMMPS mode, dem.contact = "lammps", the engine's LAMMPS terms: v_n the half-step velocity,
 * no onset mean, no clamp F >= 0; K and c from the engine's cell in either mode),
 *   F = K d^(3/2) - G d^(1/4) v_n,  F >= 0   (Tsuji, Tanaka & Ishida 1992; m = 1),
 * where, as in the engine, v_n is the predicted full-step velocity v* = vh + a_c dt / 2 - g dt / 2
 * (vh the half-step velocity after this step's kicks, a_c the contact acceleration of that kick)
 * and on the first step of a contact d^(1/4) is replaced by its mean over the kick interval from
 * the interpolated onset (vb_dem_onset_mean),
 * with K, the calibrated damping c (G = c sqrt(K)) and the time step read from a one-grain DEM
 * cell built from the same parameters, so the constants are the engine's by construction. The
 * plates are flat and there is no horizontal motion, so the Mindlin tangential force and the
 * spin stay exactly zero (the contact-point slip velocity vx - s R wy is zero) and only z moves.
 *
 * Time grid: the engine's, t = step / spp, plate phase reduced with integers (exact over long
 * runs). During a contact the grain takes the engine's leapfrog steps, operation for operation
 * (contact kick, gravity kick, drift, force at the new position from the predicted velocity),
 * so a contact here is the engine's contact. Between contacts the engine's leapfrog under
 * gravity alone is exact at the grid points, z(t0 + k dt) = z0 + v0 k dt - g (k dt)^2 / 2 with
 * v0 = vh - g dt / 2, so the flight is evaluated in closed form and only the first grid step
 * with an overlap is searched for.
 *
 * Safe search: the gap to the floor, G(t) = z(t) - A sin(2 pi t) - 1/2 (ceiling:
 * A sin(2 pi t) + h - 1/2 - z(t)), has |G''| <= M = g + 4 pi^2 A, so from a point with gap G > 0
 * and slope G' the gap stays positive for every tau below the positive root of
 * G + G' tau - M tau^2 / 2 = 0. The search jumps over the grid steps inside that interval
 * (with a margin GAP_MARGIN on G against round-off) and tests single steps where the interval
 * is shorter than a step, so no grid step with an overlap can be skipped, whatever the speeds. */
#include "vibro/syncmap.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const double TWO_PI = 6.283185307179586; /* the engine's literal: same plate phase bits */
static const double GRAIN_R = 0.5;              /* sphere radius, sigma */
static const double GAP_MARGIN = 1e-12;         /* sigma: >> round-off of z ~ 1e-16, << any overlap that matters */

struct vb_iso {
    vb_iso_info info;
    double g, gdt, hgdt, dt, K, G, A, h, M, max_ov;
    double hk; /* share of the contact kick in the damping velocity: 1/2, 0 in the LAMMPS mode */
    int lmp;   /* dem.contact = "lammps": half-step velocity, no onset mean, no clamp (dem.c) */
    long spp;
    double *zb, *vw; /* plate height and velocity at step k of a period, k in [0, spp) */
};

vb_iso *vb_iso_create(const vb_dem_params *p, vb_err *err) {
    /* a one-grain cell: the engine validates p, derives K and dt, calibrates the damping */
    vb_dem_params q = *p;
    q.N = 1;
    q.phi = 0.05; /* box side 3.96 sigma: the smallest the engine's cell grid accepts is 3.3 */
    q.threads = 1;
    q.phase = 0;
    vb_dem *w = vb_dem_create(&q, err);
    if (!w) return NULL;
    vb_dem_info di;
    vb_dem_get_info(w, &di);
    vb_dem_destroy(w);

    vb_iso *m = calloc(1, sizeof *m);
    if (!m) {
        vb_err_set(err, VB_ERR_RUNTIME, "syncmap: out of memory");
        return NULL;
    }
    m->spp = di.steps_per_period;
    m->dt = 1.0 / (double)m->spp;
    m->g = p->g / (p->sigma * p->f * p->f); /* the engine's reduced gravity */
    m->gdt = m->g * m->dt;
    m->lmp = p->contact == VB_DEM_CONTACT_LAMMPS;
    m->hgdt = m->lmp ? 0.0 : 0.5 * m->g * m->dt; /* the engine's gravity share of the velocity prediction */
    m->hk = m->lmp ? 0.0 : 0.5;
    m->K = di.K_gw;
    m->G = di.damp_gw * sqrt(1.0 * di.K_gw); /* c sqrt(m* K), m* = 1 for a wall */
    m->A = p->A;
    m->h = p->h;
    m->M = m->g + 2.0 * TWO_PI * M_PI * p->A;
    m->max_ov = p->max_overlap;
    m->zb = malloc((size_t)m->spp * sizeof(double));
    m->vw = malloc((size_t)m->spp * sizeof(double));
    if (!m->zb || !m->vw) {
        vb_iso_destroy(m);
        vb_err_set(err, VB_ERR_RUNTIME, "syncmap: out of memory for %ld plate phases", (long)di.steps_per_period);
        return NULL;
    }
    for (long k = 0; k < m->spp; k++) {
        double ph = TWO_PI * (double)k / (double)m->spp; /* as the engine's plate_at */
        m->zb[k] = p->A * sin(ph);
        m->vw[k] = TWO_PI * p->A * cos(ph);
    }
    vb_iso_info *in = &m->info;
    in->A = p->A;
    in->h = p->h;
    in->g = m->g;
    in->K = m->K;
    in->damp = di.damp_gw;
    in->G = m->G;
    in->dt = m->dt;
    in->steps_per_period = m->spp;
    in->tc = di.tc_gw * p->f;
    in->v_tc = di.v_tc;
    in->e_gw_meas = di.e_gw_meas;
    in->max_overlap = p->max_overlap;
    return m;
}

void vb_iso_destroy(vb_iso *m) {
    if (!m) return;
    free(m->zb);
    free(m->vw);
    free(m);
}

void vb_iso_get_info(const vb_iso *m, vb_iso_info *info) { *info = m->info; }

double vb_iso_floor(const vb_iso *m, long step) { return m->zb[step % m->spp]; }

long vb_iso_step_at(const vb_iso *m, double t) { return (long)ceil(t * (double)m->spp - 1e-9); }

double vb_iso_velocity(const vb_iso *m, const vb_iso_state *s) { return s->vh + 0.5 * m->dt * (s->a - m->g); }

/* Plate forces at the current position with normal velocity v (the engine's plate_grain and
 * plate_contact, normal part): sets s->a and s->wall, counts new contacts when `count`. With
 * `onset` a plate not touched at the previous step is a fresh impact: its damping factor is the
 * engine's onset mean. Returns the largest overlap. */
static inline double plate_force(const vb_iso *m, vb_iso_state *s, double v, int count, int onset) {
    long k = s->step % m->spp;
    double zb = m->zb[k], vw = m->vw[k];
    double df = GRAIN_R - (s->z - zb);
    double dc = GRAIN_R - (zb + m->h - s->z);
    double a = 0.0, dmax = 0.0;
    int ws = 0;
    if (df > 0) {
        double sd = sqrt(df), vn = v - vw;
        double qd = onset && !m->lmp && !(s->wall & 1) ? vb_dem_onset_mean(df, -vn, m->dt) : sqrt(sd);
        double Fn = m->K * df * sd - m->G * qd * vn;
        if (Fn < 0 && !m->lmp) Fn = 0;
        a += Fn;
        ws |= 1;
        if (count && !(s->wall & 1)) s->impacts_floor++;
        dmax = df;
    }
    if (dc > 0) {
        double sd = sqrt(dc), vn = -(v - vw);
        double qd = onset && !m->lmp && !(s->wall & 2) ? vb_dem_onset_mean(dc, -vn, m->dt) : sqrt(sd);
        double Fn = m->K * dc * sd - m->G * qd * vn;
        if (Fn < 0 && !m->lmp) Fn = 0;
        a += -Fn;
        ws |= 2;
        if (count && !(s->wall & 2)) s->impacts_ceil++;
        if (dc > dmax) dmax = dc;
    }
    s->a = a;
    s->wall = ws;
    return dmax;
}

int vb_iso_init(const vb_iso *m, vb_iso_state *s, long step, double z, double vz, vb_err *err) {
    memset(s, 0, sizeof *s);
    if (!isfinite(z) || !isfinite(vz) || step < 0)
        return vb_err_set(err, VB_ERR_INPUT, "syncmap: initial state z = %g sigma, vz = %g sigma f at step %ld: must be finite, step >= 0",
                          z, vz, step);
    s->step = step;
    s->z = z;
    /* a prepared state: full-step velocity, no fresh impact (the engine's forces_in_place) */
    double d = plate_force(m, s, vz, 0, 0);
    if (d > m->max_ov)
        return vb_err_set(err, VB_ERR_INPUT, "syncmap: initial height z = %g sigma overlaps a plate by %g sigma: must be <= max_overlap = %g sigma",
                          z, d, m->max_ov);
    /* back half a step, as the engine's shift_velocities(-1) */
    s->vh = vz + (-0.5 * m->dt) * (s->a - m->g);
    return VB_OK;
}

/* Time from a point with gap G and slope Gp to the earliest possible zero of the gap, given
 * |G''| <= M: the positive root of G + Gp tau - M tau^2 / 2 (stable forms). */
static inline double safe_time(double G, double Gp, double M) {
    if (!(G > 0)) return 0.0;
    double disc = sqrt(Gp * Gp + 2.0 * M * G);
    if (Gp < 0) return 2.0 * G / (disc - Gp);
    return M > 0 ? (Gp + disc) / M : INFINITY;
}

/* Flight from the current state (no contact at s->step) to the first step with an overlap or
 * to `target`, whichever comes first; the state is set at that step. Returns 1 if a contact
 * begins there. */
static int fly(const vb_iso *m, vb_iso_state *s, long target) {
    const long n0 = s->step, K = target - n0;
    const double z0 = s->z, vh0 = s->vh, dt = m->dt, g = m->g, v0 = vh0 - 0.5 * g * dt;
    const long spp = m->spp;
    long k = 0, ph = n0 % spp;
    long evals = 0;
    int contact = 0;
    while (k < K) {
        double tau = (double)k * dt;
        double z = z0 + v0 * tau - 0.5 * g * tau * tau, v = v0 - g * tau;
        double zb = m->zb[ph], vw = m->vw[ph];
        double Gf = z - zb - GRAIN_R - GAP_MARGIN, Gc = zb + m->h - GRAIN_R - z - GAP_MARGIN;
        double ts = safe_time(Gf, v - vw, m->M), tc = safe_time(Gc, vw - v, m->M);
        if (tc < ts) ts = tc;
        evals++;
        double jump = floor(ts * (double)spp);
        if (jump >= 1) {
            long j = jump < (double)(K - k) ? (long)jump : K - k;
            k += j;
            ph = (ph + j) % spp;
            continue;
        }
        /* the safe interval is shorter than a step: test the next step with the engine's overlap */
        k++;
        ph = ph + 1 == spp ? 0 : ph + 1;
        tau = (double)k * dt;
        z = z0 + v0 * tau - 0.5 * g * tau * tau;
        zb = m->zb[ph];
        evals++;
        if (GRAIN_R - (z - zb) > 0 || GRAIN_R - (zb + m->h - z) > 0) {
            contact = 1;
            break;
        }
    }
    double tau = (double)k * dt;
    s->step = n0 + k;
    s->z = z0 + v0 * tau - 0.5 * g * tau * tau;
    s->vh = vh0 - (double)k * m->gdt;
    s->a = 0.0;
    s->wall = 0;
    s->searches += evals;
    return contact;
}

/* Contact steps from the current state (in contact) until the contact ends or `target`. The
 * state lives in locals (the plate tables could alias *s) and the plate phase is counted, not
 * divided. Returns the largest overlap met (> max_ov: stopped there). */
static double contact(const vb_iso *m, vb_iso_state *s, long target) {
    const double dt = m->dt, gdt = m->gdt, hgdt = m->hgdt, K = m->K, G = m->G, h = m->h, max_ov = m->max_ov;
    const double hk = m->hk;
    const int lmp = m->lmp;
    const double *restrict ztab = m->zb, *restrict vtab = m->vw;
    const long spp = m->spp;
    double z = s->z, vh = s->vh, a = s->a, dmax = 0;
    long step = s->step, ph = step % spp, nf = 0, nc = 0, cs = 0;
    int wall = s->wall;
    while (step < target && wall) {
        /* one engine step: contact kick, gravity kick, drift, plate force at the new position
         * from the predicted full-step velocity (the engine's operation order and rounding) */
        double kick = a * dt;
        vh += kick;
        vh -= gdt;
        z += vh * dt;
        step++;
        ph = ph + 1 == spp ? 0 : ph + 1;
        double zb = ztab[ph], vw = vtab[ph];
        double vp = (vh + hk * kick) - hgdt;
        double df = GRAIN_R - (z - zb);
        double dc = GRAIN_R - (zb + h - z);
        int ws = 0;
        a = 0.0;
        if (df > 0) {
            double sd = sqrt(df), vn = vp - vw;
            double qd = (wall & 1) || lmp ? sqrt(sd) : vb_dem_onset_mean(df, -vn, dt);
            double Fn = K * df * sd - G * qd * vn;
            if (Fn < 0 && !lmp) Fn = 0;
            a += Fn;
            ws |= 1;
            nf += !(wall & 1);
            if (df > dmax) dmax = df;
        }
        if (dc > 0) {
            double sd = sqrt(dc), vn = -(vp - vw);
            double qd = (wall & 2) || lmp ? sqrt(sd) : vb_dem_onset_mean(dc, -vn, dt);
            double Fn = K * dc * sd - G * qd * vn;
            if (Fn < 0 && !lmp) Fn = 0;
            a += -Fn;
            ws |= 2;
            nc += !(wall & 2);
            if (dc > dmax) dmax = dc;
        }
        wall = ws;
        cs += ws != 0;
        if (dmax > max_ov) break;
    }
    s->z = z;
    s->vh = vh;
    s->a = a;
    s->wall = wall;
    s->step = step;
    s->impacts_floor += nf;
    s->impacts_ceil += nc;
    s->contact_steps += cs;
    return dmax;
}

int vb_iso_advance(const vb_iso *m, vb_iso_state *s, long target, vb_err *err) {
    const double dt = m->dt;
    while (s->step < target) {
        if (!s->wall) {
            if (!fly(m, s, target)) return VB_OK;
            /* contact begins at s->step: no contact kick at this step, so the predicted velocity
             * is vh - g dt / 2; a fresh impact */
            double d = plate_force(m, s, s->vh - m->hgdt, 1, 1);
            s->contact_steps++;
            if (d > m->max_ov) goto overlap;
            continue;
        }
        if (contact(m, s, target) > m->max_ov) goto overlap;
    }
    return VB_OK;
overlap:
    return vb_err_set(err, VB_ERR_RUNTIME,
                      "syncmap: step %ld (t = %.6f periods): overlap with the %s plate %g sigma > max_overlap = %g sigma "
                      "(A = %g, h = %g sigma; impact too fast for dem.E?)",
                      s->step, (double)s->step * dt, (s->wall & 1) ? "bottom" : "top",
                      (s->wall & 1) ? GRAIN_R - (s->z - vb_iso_floor(m, s->step)) : GRAIN_R - (vb_iso_floor(m, s->step) + m->h - s->z),
                      m->max_ov, m->A, m->h);
}
