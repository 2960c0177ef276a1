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
