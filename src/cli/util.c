/* vibro CLI utilities: progress reporting, paths, JSON printing, signal handling. */
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"

static void fmt_secs(char *buf, size_t n, double s) {
    if (!isfinite(s) || s < 0) {
        snprintf(buf, n, "--:--");
        return;
    }
    long t = (long)(s + 0.5);
    if (t >= 3600)
        snprintf(buf, n, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
    else
        snprintf(buf, n, "%02ld:%02ld", t / 60, t % 60);
}

void vb_progress_begin(vb_progress *p, const char *what, double total, int quiet) {
    memset(p, 0, sizeof *p);
    p->what = what;
    p->total = total > 0 ? total : 1;
    p->t_start = p->t_last = vb_wall_time();
    p->tty = isatty(STDERR_FILENO);
    p->quiet = quiet;
    p->last_frac = -1;
}

void vb_progress_update(vb_progress *p, double done, const char *rate_label, double rate) {
    if (p->quiet) return;
    double now = vb_wall_time();
    double frac = done / p->total;
    if (frac > 1) frac = 1;
    /* terminal: redraw at most 5 times a second; log: one line every 10 s */
    double every = p->tty ? 0.2 : 10.0;
    if (now - p->t_last < every && frac < 1) return;
    p->t_last = now;
    double el = now - p->t_start;
    double eta = frac > 0 ? el * (1 - frac) / frac : NAN;
    char e1[32], e2[32], rs[64] = "";
    fmt_secs(e1, sizeof e1, el);
    fmt_secs(e2, sizeof e2, eta);
    if (rate_label) snprintf(rs, sizeof rs, "  %.3g %s", rate, rate_label);
    if (p->tty) {
        int width = 30, fill = (int)(frac * width + 0.5);
        char bar[64];
        for (int i = 0; i < width; i++) bar[i] = i < fill ? '#' : '.';
        bar[width] = '\0';
        fprintf(stderr, "\r%-10.10s [%s] %5.1f%%  %s elapsed, ETA %s%s   ", p->what, bar, 100 * frac, e1, e2, rs);
    } else {
        fprintf(stderr, "vibro: %s %.1f%% (%s elapsed, ETA %s%s)\n", p->what, 100 * frac, e1, e2, rs);
    }
    fflush(stderr);
    p->last_frac = frac;
}

void vb_progress_end(vb_progress *p) {
    if (p->quiet) return;
    if (p->tty && p->last_frac >= 0) fputc('\n', stderr);
}

void vb_usage_short(const char *usage, const char *cmd) {
    const char *end = strstr(usage, "\n\n");
    size_t n = end ? (size_t)(end - usage) + 1 : strlen(usage);
    fwrite(usage, 1, n, stderr);
    fprintf(stderr, "see 'vibro %s%s--help'\n", cmd ? cmd : "", cmd ? " " : "");
}

const char *vb_summary_unit(vb_engine_kind engine, const char *key) {
    /* T_ss_drift: in standard errors of the fitted slope, written "sigma" as in /results */
    static const char *const any[][2] = {{"wall_s", "s"}, {"seed", "-"}, {"absorbing", "-"},
                                         {"T_ss_err_converged", "-"}, {"T_ss_converged", "-"},
                                         {"T_ss_drift", "sigma"}, {"frames", "-"}, {"box", "sigma"}};
    static const char *const cg[][2] = {
        {"T_ss", "m sigma^2/tau-hat^2"}, {"T_ss_err", "m sigma^2/tau-hat^2"}, {"T_final", "m sigma^2/tau-hat^2"},
        {"T_ss_t_start", "tau-hat"}, {"T_tau_int", "tau-hat"}, {"t_absorbing", "tau-hat"}, {"t_end", "tau-hat"},
        {"collisions", "-"}, {"events", "-"}, {"collisions_per_s", "1/s"}, {"collision_rate", "1/tau-hat"},
        {"enskog_rate", "1/tau-hat"}, {"enskog_ratio", "-"}, {"pressure", "m/tau-hat^2"}, {"Z", "-"},
        {"henderson_Z", "-"}, {"sync_fraction", "-"}, {"bytes_per_disk", "bytes"}};
    static const char *const dem[][2] = {
        {"T_ss", "m (sigma f)^2"}, {"T_ss_err", "m (sigma f)^2"}, {"T_final", "m (sigma f)^2"},
        {"T_ss_t_start", "drive periods"}, {"T_tau_int", "drive periods"}, {"t_absorbing", "drive periods"},
        {"t_end", "drive periods"}, {"s", "-"}, {"s_floor", "-"}, {"s_shuffled", "-"}, {"c", "-"},
        {"c_period", "drive periods"}, {"floor_frac", "-"}, {"ceil_frac", "-"},
        {"coll_rate", "collisions per grain per period"}, {"grain_steps_per_s", "1/s"}, {"steps", "-"},
        {"steps_per_period", "-"}, {"dt_s", "s"}, {"threads", "-"}, {"e_gg_meas", "-"}, {"e_gw_meas", "-"}};
    static const char *const th[][2] = {{"T_ss", "m sigma^2/tau-hat^2"}, {"T_ss_err", "m sigma^2/tau-hat^2"},
                                        {"T_star", "m sigma^2/tau-hat^2"}, {"phi_star", "-"}, {"phi_c_mfp", "-"},
                                        {"phi", "-"}, {"n_phi", "-"}, {"n_rows", "-"}, {"T_inf_closed_max_rel", "-"}};
    for (size_t i = 0; i < sizeof any / sizeof any[0]; i++)
        if (!strcmp(key, any[i][0])) return any[i][1];
    const char *const(*t)[2] = engine == VB_ENGINE_CG ? cg : engine == VB_ENGINE_DEM ? dem : th;
    size_t n = engine == VB_ENGINE_CG ? sizeof cg / sizeof cg[0] : engine == VB_ENGINE_DEM ? sizeof dem / sizeof dem[0]
                                                                                          : sizeof th / sizeof th[0];
    for (size_t i = 0; i < n; i++)
        if (!strcmp(key, t[i][0])) return t[i][1];
    return NULL;
}

typedef struct key_unit {
    const char *key, *unit;
} key_unit;

static void find_unit(const char *key, int is_number, double num, const char *str, const char *unit, void *user) {
    (void)is_number;
    (void)num;
    (void)str;
    key_unit *k = user;
    if (!strcmp(key, k->key)) k->unit = unit;
}

const char *vb_scene_key_unit(const vb_scene *sc, const char *key) {
    key_unit k = {key, NULL};
    vb_scene_visit(sc, find_unit, &k);
    return k.unit;
}

void vb_join_path(char *buf, size_t len, const char *dir, const char *name) {
    if (name[0] == '/' || !dir || !dir[0] || !strcmp(dir, "."))
        snprintf(buf, len, "%s", name);
    else
        snprintf(buf, len, "%s/%s", dir, name);
}

void vb_json_print(cJSON *obj) {
    char *s = cJSON_PrintUnformatted(obj);
    if (s) {
        fputs(s, stdout);
        fputc('\n', stdout);
        fflush(stdout);
        free(s);
    }
}

static void on_signal(int sig) {
    (void)sig;
    if (vb_cancel_requested()) {
        /* second Ctrl-C: leave at once (temporary files are left behind, never final names) */
        signal(SIGINT, SIG_DFL);
        raise(SIGINT);
    }
    vb_cancel_request();
}

void vb_install_signal_handlers(void) {
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
}
