/* Scene sections -> engine parameter structs (vibro/scene_params.h). */
#include <string.h>
#include <unistd.h>

#include "vibro/scene_params.h"

vb_cg_params vb_scene_cg_params(const vb_scene *sc) {
    const vb_scene_cg *c = &sc->cg;
    vb_cg_params p = vb_cg_params_default();
    p.N = c->N;
    p.phi = c->phi;
    p.alpha = c->alpha;
    p.delta = c->delta;
    p.gamma = c->gamma;
    p.tau_s = c->tau_s;
    p.T0 = c->T0;
    p.seed = (unsigned long)vb_scene_seed(sc);
    p.last_coll = c->last_coll;
    p.tc = c->tc;
    if (!strcmp(c->neighbour, "cells"))
        p.neighbour = VB_CG_NEIGHBOUR_CELLS;
    else if (!strcmp(c->neighbour, "nlist"))
        p.neighbour = VB_CG_NEIGHBOUR_NLIST;
    else
        p.neighbour = VB_CG_NEIGHBOUR_AUTO;
    return p;
}

vb_dem_params vb_scene_dem_params(const vb_scene *sc) {
    const vb_scene_dem *d = &sc->dem;
    vb_dem_params p = vb_dem_params_default();
    p.N = d->N;
    p.phi = d->phi;
    p.h = d->h;
    p.A = d->A;
    p.f = d->f;
    p.sigma = d->sigma;
    p.m = d->m;
    p.E = d->E;
    p.nu = d->nu;
    p.e_gg = d->e_gg;
    p.e_gw = d->e_gw;
    p.mu_gg = d->mu_gg;
    p.mu_gw = d->mu_gw;
    p.g = d->g;
    p.dt_per_tc = d->dt_per_tc;
    p.v0 = d->v0;
    p.skin = d->skin;
    p.max_overlap = d->max_overlap;
    p.T_absorb = d->T_absorb;
    p.seed = vb_scene_seed(sc);
    p.threads = sc->run.threads;
    /* never more threads than cores (vb_run_precheck says so): the results do not depend on it */
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    if (cores > 0 && p.threads > cores) p.threads = (int)cores;
    p.phase = d->phase;
    p.sort = d->sort;
    p.skip = d->skip;
    p.contact = !strcmp(d->contact, "lammps") ? VB_DEM_CONTACT_LAMMPS : VB_DEM_CONTACT_VIBRO;
    return p;
}

vb_theory_params vb_scene_theory_params(const vb_scene_theory *t) {
    vb_theory_params p = vb_theory_params_default();
    p.alpha = t->alpha;
    p.delta = t->delta;
    p.gamma = t->gamma;
    p.tau_s = t->tau_s;
    p.m = t->m;
    p.sigma = t->sigma;
    p.phi_min = t->phi_min;
    p.phi_max = t->phi_max;
    p.phi_step = t->phi_step;
    return p;
}
