/* vibro flat API (vibro/api.h): a scene-built cg or DEM cell behind one opaque handle, plain C
 * types only, for foreign-function interfaces (the Python module). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "vibro/api.h"
#include "vibro/cg.h"
#include "vibro/dem.h"
#include "vibro/frame.h"
#include "vibro/scene.h"
#include "vibro/scene_params.h"
#include "vibro/theory.h"
#ifdef VIBRO_API_RENDER
#include "vibro/render.h"
#endif

struct vb_sim {
    vb_scene sc;
    vb_cg *cg;
    vb_dem *dem;
    vb_dem_obs *obs;   /* dem with dem.phase: the recorder that measures the vertical phases */
    vb_frame *frame;   /* filled on demand at frame_t */
    double frame_t;    /* time of the frame's content; NAN = stale */
#ifdef VIBRO_API_RENDER
    vb_renderer *rd;
    vb_render_params rp; /* the parameters rd was made with */
    vb_image *img;
#endif
};

const char *vb_api_version(void) { return VB_VERSION_STRING; }

/* All scene errors joined into one message ("; " between them). */
static int scene_errors(const vb_scene_errors *e, vb_err *err) {
    vb_err_set(err, VB_ERR_INPUT, "%s", e->n > 0 ? e->msg[0] : "invalid scene");
    for (int k = 1; k < e->n; k++) {
        size_t used = strlen(err->msg);
        if (used + 3 >= sizeof err->msg) break;
        snprintf(err->msg + used, sizeof err->msg - used, "; %s", e->msg[k]);
    }
    return VB_ERR_INPUT;
}

const char *vb_api_scene_engine(const char *scene_file, vb_err *err) {
    vb_err_clear(err);
    vb_scene *sc = malloc(sizeof *sc);
    vb_scene_errors *e = calloc(1, sizeof *e);
    const char *name = NULL;
    if (!sc || !e)
        vb_err_set(err, VB_ERR_RUNTIME, "out of memory");
    else if (vb_scene_load(sc, scene_file, e) != 0)
        scene_errors(e, err);
    else
        name = vb_engine_name(sc->engine);
    free(sc);
    free(e);
    return name;
}

vb_sim *vb_sim_create(const char *scene_file, const char *engine, const char *const *sets, int nsets, vb_err *err) {
    vb_err_clear(err);
    vb_sim *s = calloc(1, sizeof *s);
    vb_scene_errors *e = calloc(1, sizeof *e);
    if (!s || !e) {
        free(s);
        free(e);
        vb_err_set(err, VB_ERR_RUNTIME, "out of memory");
        return NULL;
    }
    if (scene_file && scene_file[0]) {
        vb_scene_load(&s->sc, scene_file, e);
    } else {
        const char *eng = engine ? engine : "cg";
        if (!strcmp(eng, "cg"))
            vb_scene_defaults(&s->sc, VB_ENGINE_CG);
        else if (!strcmp(eng, "dem"))
            vb_scene_defaults(&s->sc, VB_ENGINE_DEM);
        else
            snprintf(e->msg[e->n++], sizeof e->msg[0], "engine = \"%s\": must be \"cg\" or \"dem\"", eng);
    }
    for (int k = 0; k < nsets && e->n == 0; k++) vb_scene_set(&s->sc, sets[k], e);
    if (e->n == 0) vb_scene_validate(&s->sc, e);
    if (e->n == 0 && s->sc.npanels > 0)
        snprintf(e->msg[e->n++], sizeof e->msg[0], "%s: a scene with panels holds several runs; load one panel's scene",
                 scene_file ? scene_file : "scene");
    if (e->n == 0 && s->sc.engine == VB_ENGINE_THEORY)
        snprintf(e->msg[e->n++], sizeof e->msg[0], "engine = \"theory\": has no particles (use the theory functions)");
    if (e->n) {
        scene_errors(e, err);
        free(e);
        free(s);
        return NULL;
    }
    free(e);
    if (s->sc.engine == VB_ENGINE_CG) {
        vb_cg_params p = vb_scene_cg_params(&s->sc);
        s->cg = vb_cg_create(&p, err);
    } else {
        vb_dem_params p = vb_scene_dem_params(&s->sc);
        s->dem = vb_dem_create(&p, err);
        if (s->dem && s->sc.dem.phase) { /* phases as `vibro run` measures them (run_dem.c) */
            vb_dem_obs_params op = vb_dem_obs_params_default();
            op.sample_dt = s->sc.run.sample_dt;
            op.sync = 1;
            s->obs = vb_dem_obs_create(s->dem, &op, err);
            if (!s->obs || vb_dem_obs_advance(s->obs, s->dem, 0.0, err) != VB_OK) {
                vb_dem_obs_destroy(s->obs);
                vb_dem_destroy(s->dem);
                free(s);
                return NULL;
            }
        }
    }
    if (!s->cg && !s->dem) {
        if (!err || !err->code) vb_err_set(err, VB_ERR_RUNTIME, "cannot create the cell");
        free(s);
        return NULL;
    }
    s->frame = vb_frame_create((size_t)vb_sim_n(s));
    if (!s->frame) {
        vb_sim_destroy(s);
        vb_err_set(err, VB_ERR_RUNTIME, "out of memory");
        return NULL;
    }
    snprintf(s->frame->label, sizeof s->frame->label, "%s", s->sc.run.label);
    s->frame_t = NAN;
    return s;
}

void vb_sim_destroy(vb_sim *s) {
    if (!s) return;
    vb_cg_destroy(s->cg);
    if (s->obs) vb_dem_obs_destroy(s->obs);
    if (s->dem) vb_dem_destroy(s->dem);
    vb_frame_destroy(s->frame);
#ifdef VIBRO_API_RENDER
    vb_render_destroy(s->rd);
    vb_image_destroy(s->img);
#endif
    free(s);
}

const char *vb_sim_engine(const vb_sim *s) { return s->cg ? "cg" : "dem"; }
long vb_sim_n(const vb_sim *s) { return s->cg ? vb_cg_n(s->cg) : (long)vb_dem_n(s->dem); }
double vb_sim_box(const vb_sim *s) { return s->cg ? vb_cg_box(s->cg) : vb_dem_box(s->dem); }
double vb_sim_time(const vb_sim *s) { return s->cg ? vb_cg_time(s->cg) : vb_dem_time(s->dem); }
double vb_sim_temperature(const vb_sim *s) { return s->cg ? vb_cg_temperature(s->cg) : vb_dem_temperature(s->dem); }

int vb_sim_absorbing(const vb_sim *s) {
    if (s->cg) return vb_cg_absorbing(s->cg, NULL);
    return vb_dem_temperature(s->dem) < s->sc.dem.T_absorb;
}

int vb_sim_run_until(vb_sim *s, double t, vb_err *err) {
    vb_err_clear(err);
    if (!isfinite(t)) return vb_err_set(err, VB_ERR_INPUT, "t = %g: must be finite", t);
    s->frame_t = NAN;
    if (s->obs) return vb_dem_obs_advance(s->obs, s->dem, t, err);
    return s->cg ? vb_cg_run_until(s->cg, t, err) : vb_dem_run_until(s->dem, t, err);
}

static int fill(vb_sim *s, vb_err *err) {
    double t = vb_sim_time(s);
    if (s->frame_t == t) return VB_OK;
    int rc = s->cg ? vb_cg_fill_frame(s->cg, s->frame) : vb_dem_fill_frame(s->dem, s->frame);
    if (rc) return vb_err_set(err, VB_ERR_RUNTIME, "out of memory filling a frame");
    const double *ph = s->obs ? vb_dem_obs_phases(s->obs) : NULL;
    if (ph) {
        memcpy(s->frame->phase, ph, s->frame->n * sizeof(double));
        s->frame->has_phase = 1;
    }
    s->frame_t = t;
    return VB_OK;
}

int vb_sim_get(vb_sim *s, const char *name, double *out, vb_err *err) {
    vb_err_clear(err);
    static const char *names[] = {"x", "y", "z", "vx", "vy", "vz", "since", "phase"};
    int k = -1;
    for (int i = 0; i < 8; i++)
        if (name && !strcmp(name, names[i])) k = i;
    if (k < 0)
        return vb_err_set(err, VB_ERR_INPUT, "array '%s': must be one of x, y, z, vx, vy, vz, since, phase", name ? name : "");
    if (k == 7 && !s->obs)
        return vb_err_set(err, VB_ERR_INPUT, "array 'phase': a DEM cell made with dem.phase = true has vertical phases");
    if (fill(s, err)) return err->code;
    const vb_frame *f = s->frame;
    const double *src[8] = {f->x, f->y, f->z, f->vx, f->vy, f->vz, f->since, f->phase};
    memcpy(out, src[k], f->n * sizeof *out);
    return VB_OK;
}

int vb_sim_set_render(vb_sim *s, const char *const *sets, int nsets, vb_err *err) {
    vb_err_clear(err);
    vb_scene_errors *e = calloc(1, sizeof *e);
    vb_scene *sc = malloc(sizeof *sc);
    if (!e || !sc) {
        free(e);
        free(sc);
        return vb_err_set(err, VB_ERR_RUNTIME, "out of memory");
    }
    *sc = s->sc;
    for (int k = 0; k < nsets && e->n == 0; k++) {
        if (strncmp(sets[k], "render.", 7) != 0)
            snprintf(e->msg[e->n++], sizeof e->msg[0], "%s: only render.* keys can change after the cell is made",
                     sets[k]);
        else
            vb_scene_set(sc, sets[k], e);
    }
    if (e->n == 0) vb_scene_validate(sc, e);
    int rc = e->n ? scene_errors(e, err) : VB_OK;
    if (rc == VB_OK) s->sc.render = sc->render;
    free(e);
    free(sc);
    return rc;
}

void vb_sim_render_size(const vb_sim *s, int *width, int *height) {
    *width = s->sc.render.width;
    *height = s->sc.render.height;
}

#ifdef VIBRO_API_RENDER
/* The scene's render section as renderer parameters (as `vibro run` sets them for one panel). */
static vb_render_params render_params(const vb_scene *sc) {
    const vb_scene_render *rd = &sc->render;
    vb_render_params rp = vb_render_params_default();
    rp.width = rd->width;
    rp.height = rd->height;
    rp.view = !strcmp(rd->view, "side") ? VB_VIEW_SIDE : !strcmp(rd->view, "oblique") ? VB_VIEW_OBLIQUE : VB_VIEW_TOP;
    rp.colour = !strcmp(rd->colour, "phase")   ? VB_COLOUR_PHASE
                : !strcmp(rd->colour, "sync")  ? VB_COLOUR_SYNC
                : !strcmp(rd->colour, "plain") ? VB_COLOUR_PLAIN
                                               : VB_COLOUR_ENERGY;
    rp.scale = !strcmp(rd->scale, "linear") ? VB_SCALE_LINEAR : VB_SCALE_LOG;
    rp.theme = !strcmp(rd->theme, "light") ? VB_THEME_LIGHT : VB_THEME_DARK;
    rp.cmin = rd->cmin;
    rp.cmax = rd->cmax;
    rp.overlay = rd->overlay;
    if (sc->engine == VB_ENGINE_DEM) { /* the plates' whole excursion, as a movie keeps it */
        rp.zmin = -sc->dem.A - 0.25;
        rp.zmax = sc->dem.A + sc->dem.h + 0.25;
    }
    return rp;
}
#endif

int vb_sim_render(vb_sim *s, unsigned char *rgb, vb_err *err) {
    vb_err_clear(err);
#ifdef VIBRO_API_RENDER
    vb_render_params rp = render_params(&s->sc);
    if (s->rd && memcmp(&rp, &s->rp, sizeof rp) != 0) {
        vb_render_destroy(s->rd);
        vb_image_destroy(s->img);
        s->rd = NULL;
        s->img = NULL;
    }
    if (!s->rd) {
        s->rd = vb_render_create(&rp, err);
        if (!s->rd) return err->code ? err->code : VB_ERR_RUNTIME;
        s->rp = rp;
        s->img = vb_image_create(rp.width, rp.height);
        if (!s->img) return vb_err_set(err, VB_ERR_RUNTIME, "out of memory for a %d x %d image", rp.width, rp.height);
    }
    if (fill(s, err)) return err->code;
    if (vb_render_frame(s->rd, s->frame, s->img, err)) return err->code;
    memcpy(rgb, s->img->rgb, (size_t)rp.width * rp.height * 3);
    return VB_OK;
#else
    (void)s;
    (void)rgb;
    return vb_err_set(err, VB_ERR_RUNTIME, "this libvibro was built without the renderer (VIBRO_RENDER=OFF)");
#endif
}

/* ---- kinetic theory ---------------------------------------------------------------------- */

static vb_theory *theory_make(double alpha, double delta, double gamma, double tau_s, double phi, vb_err *err) {
    vb_theory_params p = vb_theory_params_default();
    p.alpha = alpha;
    p.delta = delta;
    p.gamma = gamma;
    p.tau_s = tau_s;
    if (isfinite(phi) && phi > 0.0 && phi < VB_THEORY_PHI_CP) {
        p.phi_min = phi;
        p.phi_max = phi;
    } else if (!isnan(phi)) {
        vb_err_set(err, VB_ERR_INPUT, "phi = %g: must be in (0, %.4f) (close packing)", phi, VB_THEORY_PHI_CP);
        return NULL;
    }
    return vb_theory_create(&p, err);
}

double vb_api_theory_T_inf(double alpha, double delta, double gamma, double phi, vb_err *err) {
    vb_err_clear(err);
    vb_theory *th = theory_make(alpha, delta, gamma, INFINITY, phi, err);
    if (!th) return NAN;
    double T = vb_theory_T_inf(vb_theory_get_params(th), phi);
    vb_theory_destroy(th);
    return T;
}

int vb_api_theory_roots(double alpha, double delta, double gamma, double tau_s, double phi, double *T, int *stable,
                        int cap, vb_err *err) {
    vb_err_clear(err);
    vb_theory *th = theory_make(alpha, delta, gamma, tau_s, phi, err);
    if (!th) return -1;
    vb_theory_point pt;
    int rc = vb_theory_roots(th, phi, &pt, err);
    vb_theory_destroy(th);
    if (rc) return -1;
    int n = pt.n < cap ? pt.n : cap;
    for (int k = 0; k < n; k++) {
        T[k] = pt.roots[k].T;
        stable[k] = pt.roots[k].stability == VB_THEORY_STABLE ? 1 : pt.roots[k].stability == VB_THEORY_UNSTABLE ? 0 : -1;
    }
    return n;
}

int vb_api_theory_thresholds(double alpha, double delta, double gamma, double tau_s, double *phi_star, double *T_star,
                             double *phi_c, vb_err *err) {
    vb_err_clear(err);
    vb_theory *th = theory_make(alpha, delta, gamma, tau_s, NAN, err);
    if (!th) return err->code;
    int rc = vb_theory_phi_star(th, phi_star, T_star, err);
    if (!rc) rc = vb_theory_phi_c(th, phi_c, err);
    vb_theory_destroy(th);
    return rc;
}
