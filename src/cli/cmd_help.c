/* vibro help: scene keys, JSON summary keys, output layout, units, exit codes. */
#include <stdio.h>
#include <string.h>

#include "cli.h"

static const char *topics = "help topics: scene, json, output, units, exit\n";

static const char *json_help =
    "JSON summary (--json): one object on one line of stdout. Units as in 'vibro help units'\n"
    "(cg: tau-hat, m sigma^2/tau-hat^2; dem: drive periods, m (sigma f)^2). Non-finite numbers\n"
    "(NaN, inf) are printed as null.\n"
    "\n"
    "vibro run, every engine:\n"
    "  engine          \"cg\", \"dem\" or \"theory\"\n"
    "  label           run label (scene run.label or file stem)\n"
    "  seed            effective random seed\n"
    "  status          \"ok\", \"interrupted\" or \"failed\"\n"
    "  error           the error message (status \"failed\" only)\n"
    "  wall_s          wall-clock time of the run, s\n"
    "  hdf5            path of the HDF5 results file (absent when output.hdf5 = \"none\")\n"
    "  resumed_from    the checkpoint file a resumed run started from (vibro run --resume only)\n"
    "  T_ss, T_ss_err  steady-state horizontal temperature and its one-sigma error\n"
    "  absorbing       true when the run ended in the absorbing state\n"
    "cg and dem:\n"
    "  T_ss_t_start    start of the averaging window (end of the detected or given transient)\n"
    "  T_ss_err_converged  false when the run after its transient spans fewer than 50 correlation\n"
    "                  times: T_ss_err is then a lower bound (run longer or use seeds)\n"
    "  T_ss_drift      slope of a line through the steady-state window in units of its error\n"
    "                  (cg, dem; |T_ss_drift| > 3: still drifting; /results/T_ss_converged = 1 when\n"
    "                  absorbing, or converged and |T_ss_drift| < 3)\n"
    "  T_final         T at the end of the run\n"
    "  t_absorbing     time of the last collision (cg) / of T falling below dem.T_absorb (dem);\n"
    "                  null when active\n"
    "  box             periodic box side L, sigma\n"
    "  frames          frames written (trajectory, images)\n"
    "  stopped_absorbing  true when run.stop_absorbed ended the run before run.duration (dem,\n"
    "                  with run.stop_absorbed only; t_end is where it stopped)\n"
    "cg: T_tau_int (integrated autocorrelation time of T(t), tau-hat), t_end, collisions, events\n"
    "    (every kind), collisions_per_s (per CPU second), collision_rate and enskog_rate (per disk,\n"
    "    1/tau-hat) and their ratio enskog_ratio, pressure (virial, m/tau-hat^2), Z and henderson_Z\n"
    "    (measured and hard-disk compressibility), sync_fraction, neighbour (\"cells\" or\n"
    "    \"nlist\"), bytes_per_disk\n"
    "dem: s, s_floor, s_shuffled (synchronization degree, random floor, shuffled control), c and\n"
    "    c_period (synchronized fraction and its orbit period, drive periods; null without\n"
    "    dem.phase), floor_frac, ceil_frac (grains touching each plate per period), coll_rate\n"
    "    (grain-grain contacts per grain per period), t_end (drive periods), grain_steps_per_s,\n"
    "    steps, steps_per_period,\n"
    "    dt_s (time step, s), threads, e_gg_meas, e_gw_meas (restitution of the calibration impacts)\n"
    "theory (also vibro theory --json): phi_c_mfp, phi_star, T_star (null when undefined), n_phi,\n"
    "    n_rows, rows (one object per root: phi, T, stability, dGdT, branch, omega, dbar),\n"
    "    T_inf_closed_max_rel (tau_s = inf: largest relative gap between bracketed roots and eq. 8);\n"
    "    with a single phi also phi, T_ss (largest stable root), T_ss_err = 0 and absorbing\n"
    "panels (scenes with side-by-side panels): \"panels\": one object per panel with its engine's keys\n"
    "\n";
static const char *json_help_commands =
    "vibro render: frames (rendered), mp4, png (the outputs, \"\" when not written), wall_s, status\n"
    "    (as vibro run's, with error when \"failed\")\n"
    "vibro sweep: command (\"sweep\"), scene, status, n_points, n_done, n_failed, wall_s, hdf5,\n"
    "    points: one object per point: point (its index), the varied keys and their values, seed,\n"
    "    status, summary (the run's own object)\n"
    "vibro transition: command (\"transition\"), scene, key (the varied scene key), status, order\n"
    "    (\"continuous\", \"discontinuous (hysteresis)\", \"discontinuous (jump)\", \"undecided\" or\n"
    "    \"none\"), phi_c and phi_c_err (the hot starts' bracket midpoint and half width, in the key's\n"
    "    unit), phi_c_cold and phi_c_cold_err (the same from cold starts; null when the cold outcome\n"
    "    never changes), x_absorbing and x_active (the hot bracket's absorbing and active ends),\n"
    "    T_below, T_above, T_above_err (T_ss over seeds at those ends), fisher_p (smallest p of the\n"
    "    hot/cold bistability test; 1 when none was tested) and x_bistable (its value), n_bistable\n"
    "    (values with p < 0.05), x0 and x0_err (onset of the directed-percolation fit; null when not\n"
    "    fitted), evidence (the reasons for the order, in words), n_runs (runs in the scan),\n"
    "    n_runs_now (launched by this process; fewer on a resumed scan), n_unconverged (runs whose\n"
    "    T_ss did not converge after the extensions), rounds, wall_s, hdf5\n"
    "vibro syncmap: engine (\"syncmap\"), status, seed, wall_s, points_per_s, n_points, n_done, grains,\n"
    "    periods, hdf5 (null without one), rows: one object per (A, h) point: A, h, s, s_err,\n"
    "    s_floor, s_shuffled, c, c_period (as in vibro run), jitter (the largest group's median\n"
    "    repeat error, sigma; null without a group), periodic (fraction of periodic grains),\n"
    "    floor_rate, ceil_rate (plate contacts per grain per period)\n";

static const char *output_help =
    "HDF5 output layout (one file per run, h5dump / h5py readable):\n"
    "\n"
    "  /                     attrs vibro_version, engine, layout\n"
    "  /scene                attrs: every resolved key (e.g. \"cg.phi\"), \"<key>.unit\" strings,\n"
    "                        seed, vibro_version, source; dataset text = resolved scene (libconfig)\n"
    "  /timeseries/<name>    1D datasets sampled every run.sample_dt (t first), attr unit\n"
    "  /results              attrs: every number, boolean (0/1) and string of the JSON summary\n"
    "                        ('vibro help json'; null as NaN), \"<key>.unit\" strings\n"
    "  /state/<x|y|z|vx|...> every grain at the end (cg: x y vx vy since; dem: x y z vx vy vz wx\n"
    "                        wy wz), attr t and at: \"end of run\", \"interruption\", or for a DEM\n"
    "                        step that failed, \"last good checkpoint before the failure\"\n"
    "  /checkpoint           engine, record: the run's whole state (groups of named 1D datasets,\n"
    "                        little-endian, read by any build: docs/checkpoint.md), attrs t, at,\n"
    "                        format_version (2), crc32; written when a run is\n"
    "                        interrupted, or at the end with output.checkpoint = true; read by\n"
    "                        vibro run --resume\n"
    "  /tables/<name>/<col>  tables (sweeps, theory branches): 1D columns of equal length\n"
    "  /h5md, /particles/all H5MD 1.1 trajectory (output.trajectory): position, image, velocity,\n"
    "                        box/edges (time-dependent, D x D), id, species, radius, mass and the\n"
    "                        per-grain scalars; step = integrator steps (dem) or events (cg);\n"
    "                        units: see output.h5md_units (reduced: no unit attribute, vibro_unit\n"
    "                        names the unit; si (dem): m, s, m s-1, J and /h5md/modules/units;\n"
    "                        md (dem): nm, ps, nm ps-1, kJ mol-1, u, which MDAnalysis converts).\n"
    "                        MDAnalysis: mda.Universe.empty(N, trajectory=True).load_new(FILE,\n"
    "                        format=\"H5MD\", convert_units=False); cg needs output.h5md_3d = true\n"
    "  /observables          H5MD observables (temperature, plate height) at frame times\n"
    "\n"
    "Files are written under a temporary name (<file>.tmp-PID, <movie>.part) and moved into\n"
    "place when complete; an existing file is never overwritten without --force, also one that\n"
    "appeared during the run. When that final step fails (such a file, a directory, a full\n"
    "disk) the run exits 1 and keeps the temporary file, naming it. After an error or Ctrl-C\n"
    "the file holds what was produced, with /results status = \"failed\" or \"interrupted\".\n"
    "With run.checkpoint_every, <file>.checkpoint.h5 (/scene and /checkpoint) is written that\n"
    "often during the run.\n";

static const char *units_help =
    "Units\n"
    "  cg:     sigma = m = 1; time unit tau-hat (the paper's). T in m sigma^2 / tau-hat^2.\n"
    "  dem:    lengths in grain diameters sigma, times in drive periods 1/f, masses in m;\n"
    "          energy unit m (sigma f)^2 (1.15e-6 J for sigma = 2.5 mm, f = 53 Hz, m = 6.54e-5 kg).\n"
    "          Material keys are SI (dem.E in Pa, dem.sigma in m, dem.m in kg, dem.f in Hz).\n"
    "  T is the mean horizontal kinetic energy per grain, (m/2)<vx^2 + vy^2>.\n"
    "  phi is the 2D packing fraction pi N sigma^2 / (4 L^2) of the square periodic base L x L.\n";

static const char *exit_help =
    "Exit status\n"
    "  0    success\n"
    "  1    runtime failure (the outputs hold what was produced, status \"failed\")\n"
    "  2    bad usage or bad input: every problem is reported, nothing is run or written\n"
    "  130  interrupted by Ctrl-C / SIGTERM (outputs saved, status \"interrupted\")\n";

/* `vibro help keys`: every scene key, one a line, from the scene table (for shell completion). */
static void key_once(const char *key, int is_number, double num, const char *str, const char *unit, void *user) {
    (void)is_number;
    (void)num;
    (void)str;
    (void)unit;
    char *seen = user; /* newline-separated keys already printed */
    size_t n = strlen(key), used = strlen(seen);
    for (const char *p = seen; (p = strstr(p, key)); p++)
        if ((p == seen || p[-1] == '\n') && p[n] == '\n') return;
    if (used + n + 2 > 16384) return;
    memcpy(seen + used, key, n);
    seen[used + n] = '\n';
    seen[used + n + 1] = '\0';
}

static int print_keys(void) {
    static char seen[16384];
    seen[0] = '\0';
    vb_scene sc;
    const vb_engine_kind engines[3] = {VB_ENGINE_CG, VB_ENGINE_DEM, VB_ENGINE_THEORY};
    for (int k = 0; k < 3; k++) {
        vb_scene_defaults(&sc, engines[k]);
        vb_scene_visit(&sc, key_once, seen);
    }
    fputs("engine\n", stdout);
    fputs(seen, stdout);
    return 0;
}

int vb_cmd_help(int argc, char **argv) {
    if (argc < 2) {
        fputs("vibro " VB_VERSION_STRING ": simulator and headless renderer of vibrated quasi-2D granular layers.\n\n", stdout);
        fputs("Run 'vibro --help' for the commands, 'vibro <command> --help' for their options.\n", stdout);
        fputs(topics, stdout);
        return 0;
    }
    const char *t = argv[1];
    if (!strcmp(t, "scene")) vb_scene_help(stdout);
    else if (!strcmp(t, "json")) fputs(json_help, stdout), fputs(json_help_commands, stdout);
    else if (!strcmp(t, "output")) fputs(output_help, stdout);
    else if (!strcmp(t, "units")) fputs(units_help, stdout);
    else if (!strcmp(t, "exit")) fputs(exit_help, stdout);
    else if (!strcmp(t, "keys")) return print_keys(); /* not listed: for completion scripts */
    else if (!strcmp(t, "--help") || !strcmp(t, "-h")) {
        fputs("usage: vibro help [TOPIC]\n\n", stdout);
        fputs(topics, stdout);
    }
    else {
        fprintf(stderr, "vibro help: unknown topic '%s'; %s", t, topics);
        return VB_ERR_INPUT;
    }
    return 0;
}
