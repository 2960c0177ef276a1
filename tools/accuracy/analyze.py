#!/usr/bin/python3
"""Tables and plots of the accuracy study (tools/accuracy/run.sh) from the raw outputs in a
study directory: CSV tables under tests/bench/results/accuracy_*.csv, PNG figures under
media/accuracy_*.png, and the markdown tables (printed, and written to STUDY/tables.md).

  /usr/bin/python3 tools/accuracy/analyze.py STUDY [--results DIR] [--media DIR]
  /usr/bin/python3 tools/accuracy/analyze.py --pareto-only [--results DIR] [--media DIR]

--pareto-only redraws media/accuracy_dem_pareto.png from the committed tables alone
(accuracy_dem.csv and accuracy_dem_skip.csv under --results): the errors do not change with
free-flight skipping (bit for bit), only the run times.

Needs Debian's python3-numpy and python3-matplotlib (/usr/bin/python3)."""
import argparse
import csv
import glob
import json
import math
import os
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

# The reference of the DEM observables: the stiffest material at the smallest time step run.
REF_E = 2e11


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def write_csv(path, rows, keys):
    with open(path + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)
    os.replace(path + ".tmp", path)


def fmt(x, spec=".3g"):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return format(x, spec)


def md_table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        out.append("| " + " | ".join(str(c) for c in r) + " |")
    return "\n".join(out)


def e_label(E):
    for v, s in ((1e9, "GPa"), (1e6, "MPa")):
        if E >= v:
            return "%g %s" % (E / v, s)
    return "%g Pa" % E


# ---------------------------------------------------------------- theory
def theory(study, res, md):
    path = os.path.join(study, "theory_tol.csv")
    if not os.path.exists(path):
        return
    rows = read_csv(path)
    write_csv(os.path.join(res, "accuracy_theory.csv"), rows, list(rows[0].keys()))
    t = []
    for r in rows:
        t.append([r["tau_s"], r["root_rel_tol"], r["cell_rel_width"], fmt(float(r["wall_ms"]), ".2f"),
                  r["n_cells"], fmt(float(r["max_rel_err_T"]), ".1e"), fmt(float(r["err_phi_star"]), ".1e"),
                  fmt(float(r["max_rel_err_closed"]), ".1e")])
    md.append("### Theory: root-finding tolerance against time (table of 157 packing fractions)\n")
    md.append(md_table(["tau_s", "root_rel_tol", "cell_rel_width", "ms per table", "scan cells",
                        "max rel. err. T (vs tightest)", "err. phi*", "max rel. err. vs eq. 8"], t))
    md.append("")


# ---------------------------------------------------------------- cg
def cg(study, res, media, md):
    drift = sorted(glob.glob(os.path.join(study, "cg_drift_*.csv")))
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.3))
    if drift:
        rows = []
        for p in drift:
            tag = os.path.basename(p)[len("cg_drift_"):-4]
            d = read_csv(p)
            for r in d:
                r["case"] = tag
                rows.append(r)
            c = np.array([float(r["collisions"]) for r in d])
            e = np.array([abs(float(r["e_drift"])) for r in d])
            ax[0].loglog(c, e, "o-", label="|E/E0 - 1|, " + tag.replace("_", " "))
            ax[0].loglog(c, 1.1e-16 * np.sqrt(c), "k:", label="1 ulp random walk")
            ax[0].loglog(c, 2.2e-16 * c, "k--", lw=0.8, label="1 ulp per collision")
            last = d[-1]
            per = float(last["e_drift"]) / float(last["collisions"])
            md.append("### cg: round-off drift of the energy, elastic disks (%s)\n" % tag.replace("_", ", "))
            md.append(md_table(["collisions", "wall s", "CPU s", "E/E0 - 1", "|P| / (sqrt(N) v_rms)",
                                "max overlap (sigma)"],
                               [[fmt(float(r["collisions"]), ".3g"), fmt(float(r["wall_s"]), ".1f"),
                                 fmt(float(r["cpu_s"]), ".1f"), fmt(float(r["e_drift"]), ".2e"),
                                 fmt(float(r["p_abs"]), ".1e"), fmt(float(r["max_overlap"]), ".1e")] for r in d]))
            md.append("\nDrift per collision at the last point: %.3g (relative); extrapolated to 1e9 "
                      "collisions: %.2g; to 1e12: %.2g.\n" % (per, per * 1e9, per * 1e12))
        write_csv(os.path.join(res, "accuracy_cg_drift.csv"), rows,
                  ["case", "collisions", "t", "wall_s", "cpu_s", "e_drift", "S_drift", "p_abs", "max_overlap"])
        ax[0].set_xlabel("collisions")
        ax[0].set_ylabel("relative energy drift")
        ax[0].set_title("elastic round-off drift")
        ax[0].legend(fontsize=7)
    tss = sorted(glob.glob(os.path.join(study, "cg_tss_*.csv")))
    if tss:
        rows, summ = [], []
        for p in tss:
            d = read_csv(p)
            if not d:
                continue
            rows += d
            N, phi, tau = d[0]["N"], float(d[0]["phi"]), d[0]["tau_s"]
            D = np.array([float(r["D"]) for r in d])
            es = np.array([float(r["rel_err_scatter"]) for r in d])
            eb = np.array([float(r["rel_err_block"]) for r in d])
            # D for 1 %: the shortest window length whose scatter is below 1 %; else extrapolated
            # as D^-1/2 from the longest windows (the regime of windows longer than the relaxation)
            k = len(d) - 1
            below = [i for i in range(len(d)) if es[i] <= 0.01]
            D1 = D[below[0]] if below else D[k] * (es[k] / 0.01) ** 2
            t_tr = float("nan")
            logp = p + ".log"
            if os.path.exists(logp):
                m = re.search(r"transient ([0-9.eE+-]+)", open(logp).read())
                if m:
                    t_tr = float(m.group(1))
            cpu_per_tau = float(d[0]["wall_per_tau"])
            lab = "N %s, phi %g, tau_s %s" % (N, phi, tau)
            ax[1].loglog(D, es, "o-", label=lab)
            ax[1].loglog(D, eb, "x:", color=ax[1].lines[-1].get_color())
            summ.append([N, phi, tau, fmt(float(d[0]["T_ss"]), ".5g"), fmt(float(d[0]["T_theory"]), ".5g"),
                         fmt(t_tr, ".0f"), "%.2f / %.2f" % (es[0] * 100, eb[0] * 100), fmt(D[k], ".0f"), d[k]["n_windows"],
                         "%.2f / %.2f" % (es[k] * 100, eb[k] * 100), fmt(D1, ".3g"),
                         fmt((D1 + (t_tr if t_tr == t_tr else 0)) * cpu_per_tau, ".3g"),
                         fmt(float(d[0]["coll_per_tau"]), ".4g")])
        write_csv(os.path.join(res, "accuracy_cg_tss.csv"), rows, list(rows[0].keys()))
        ax[1].axhline(0.01, color="k", lw=0.6)
        ax[1].set_xlabel("run length D after the transient (tau-hat)")
        ax[1].set_ylabel("relative error of T_ss (one run)")
        ax[1].set_title("T_ss error: o scatter of windows, x block-averaging estimate")
        ax[1].legend(fontsize=7)
        md.append("### cg: statistical error of T_ss against run length and N (Fig. 3 parameters)\n")
        md.append("Windows of length D cut from one long run after its MSER-5 transient: the scatter of "
                  "the window means is the true one-run error at length D (scatter), next to the mean "
                  "block-averaging estimate a single window of length D reports (block). D for 1 %: the "
                  "shortest window with scatter <= 1 %, else extrapolated as D^-1/2 from the longest; "
                  "wall s for 1 %: (transient + D) x the measured wall time per tau-hat.\n")
        md.append(md_table(["N", "phi", "tau_s", "T_ss", "theory", "transient", "err % at D = 25 (scatter / block)",
                            "longest D", "windows", "err % at longest D (scatter / block)", "D for 1 %",
                            "wall s for 1 %", "collisions per tau"], summ))
        md.append("")
    th = sorted(glob.glob(os.path.join(study, "cg_theory_*.csv")))
    if th:
        t = []
        out = []
        for p in th:
            d = read_csv(p)
            if not d:
                continue
            r = d[-1]
            T, Tt = float(r["T_ss"]), float(r["T_theory"])
            # statistical error of the whole post-transient run, from the longest windows' scatter
            n_w = float(r["n_windows"])
            err = float(r["rel_err_scatter"]) / math.sqrt(n_w) if n_w > 1 else float("nan")
            out.append({"phi": r["phi"], "tau_s": r["tau_s"], "T_sim": T, "rel_err_sim": err, "T_theory": Tt,
                        "sim_over_theory": T / Tt if Tt > 0 else float("nan")})
        out.sort(key=lambda o: (o["tau_s"], float(o["phi"])))
        write_csv(os.path.join(res, "accuracy_cg_theory.csv"), out,
                  ["phi", "tau_s", "T_sim", "rel_err_sim", "T_theory", "sim_over_theory"])
        for o in out:
            t.append([o["tau_s"], o["phi"], fmt(o["T_sim"], ".5g"), fmt(o["rel_err_sim"] * 100, ".2f"),
                      fmt(o["T_theory"], ".5g"), fmt(o["sim_over_theory"], ".3f")])
        md.append("### cg: simulated T_ss against the kinetic theory (N = 20000, Fig. 3 parameters)\n")
        md.append(md_table(["tau_s", "phi", "T_ss sim", "stat. err %", "T_ss theory (stable branch)",
                            "sim / theory"], t))
        md.append("")
    ph = sorted(glob.glob(os.path.join(study, "cg_phic_*.csv")))
    if ph:
        agg = {}
        for p in ph:
            d = read_csv(p)
            if not d:
                continue
            r = d[0]
            key = (int(r["N"]), float(r["phi"]))
            agg.setdefault(key, []).append(r)
        out = []
        for (N, phi), rs in sorted(agg.items()):
            ab = [int(r["absorbing"]) for r in rs]
            Tl = [float(r["T_late"]) for r in rs]
            tab = [float(r["t_absorbing"]) for r in rs if int(r["absorbing"])]
            out.append({"N": N, "phi": phi, "seeds": len(rs), "absorbing_frac": sum(ab) / len(ab),
                        "T_late_mean": float(np.mean(Tl)), "t_absorbing_mean": float(np.mean(tab)) if tab else float("nan"),
                        "duration": rs[0]["duration"], "wall_s_mean": float(np.mean([float(r["wall_s"]) for r in rs]))})
        write_csv(os.path.join(res, "accuracy_cg_phic.csv"), out,
                  ["N", "phi", "seeds", "absorbing_frac", "T_late_mean", "t_absorbing_mean", "duration", "wall_s_mean"])
        Ns = sorted({o["N"] for o in out})
        for N in Ns:
            o = [x for x in out if x["N"] == N]
            ax[2].semilogy([x["phi"] for x in o], [max(x["T_late_mean"], 1e-12) for x in o], "o-", label="N %d" % N)
        ax[2].axvline(0.0949, color="k", ls="--", lw=0.8, label="mean-free-path phi_c")
        ax[2].set_xlabel("phi")
        ax[2].set_ylabel("mean T over the second half of the run")
        ax[2].set_title("finite size near phi_c (tau_s = inf)")
        ax[2].legend(fontsize=7)
        phis = sorted({o["phi"] for o in out})
        t = []
        for phi in phis:
            row = [fmt(phi, ".3f")]
            for N in Ns:
                x = [o for o in out if o["N"] == N and o["phi"] == phi]
                row.append("%.0f%% / %s" % (100 * x[0]["absorbing_frac"], fmt(x[0]["T_late_mean"], ".2e")) if x else "-")
            t.append(row)
        md.append("### cg: finite-size effect on phi_c (tau_s = inf, duration %s tau-hat)\n" % out[0]["duration"])
        md.append("Each cell: fraction of seeds absorbing at the end / mean T over the second half.\n")
        md.append(md_table(["phi"] + ["N = %d" % N for N in Ns], t))
        md.append("")
    fig.tight_layout()
    fig.savefig(os.path.join(media, "accuracy_cg.png"), dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------- DEM
def dem_points(study):
    pts = []
    for p in sorted(glob.glob(os.path.join(study, "dem_obs_*.json"))):
        m = re.match(r"dem_obs_([a-z]+)_([a-z]+)\.json", os.path.basename(p))
        try:
            d = json.load(open(p))
        except (json.JSONDecodeError, OSError):
            continue
        for q in d["points"]:
            s = q.get("summary") or {}
            if q.get("status") != 0 or not s:
                continue
            pts.append({"obs": m.group(1), "E": float(q["dem.E"]), "n": float(q["dem.dt_per_tc"]),
                        "seed": q["seed"], **s})
    return pts


def dem(study, res, media, md):
    imp_p = os.path.join(study, "dem_impact.csv")
    imp = read_csv(imp_p) if os.path.exists(imp_p) else []
    trs = read_csv(os.path.join(study, "dem_traj_sync.csv")) if os.path.exists(os.path.join(study, "dem_traj_sync.csv")) else []
    tra = read_csv(os.path.join(study, "dem_traj_async.csv")) if os.path.exists(os.path.join(study, "dem_traj_async.csv")) else []
    if imp:
        write_csv(os.path.join(res, "accuracy_dem_impact.csv"), imp, list(imp[0].keys()))
    if trs or tra:
        write_csv(os.path.join(res, "accuracy_dem_traj.csv"), trs + tra, list((trs or tra)[0].keys()))
    pts = dem_points(study)
    settings = sorted({(p["E"], p["n"]) for p in pts}, key=lambda s: (-s[0], s[1]))
    if not settings:
        return
    n_ref = max(n for E, n in settings if E == REF_E)

    def sel(obs, E, n):
        return [p for p in pts if p["obs"] == obs and p["E"] == E and p["n"] == n]

    ref_T = sel("tss", REF_E, n_ref)
    ref_sync = sel("ssync", REF_E, n_ref)
    ref_async = sel("sasync", REF_E, n_ref)
    ref_phic = sel("phic", REF_E, n_ref)
    rows = []
    for E, n in settings:
        r = {"E_Pa": E, "n": n}
        t = sel("tss", E, n)
        if t:
            r["steps_per_period"] = t[0]["steps_per_period"]
            # run time: wall seconds per drive period for 1000 grains at the measured rate
            r["s_per_period_1000"] = 1000.0 * t[0]["steps_per_period"] / t[0]["grain_steps_per_s"]
            r["grain_steps_per_s"] = t[0]["grain_steps_per_s"]
            r["T_ss"] = t[0]["T_ss"]
            r["T_ss_err"] = t[0]["T_ss_err"]
            if ref_T:
                T0, e0 = ref_T[0]["T_ss"], ref_T[0]["T_ss_err"]
                r["T_rel_err"] = abs(t[0]["T_ss"] / T0 - 1)
                r["T_rel_sigma"] = math.hypot(t[0]["T_ss_err"], e0) / T0
        s = sel("ssync", E, n)
        if s and ref_sync and s[0].get("s") is not None:
            r["s_sync"] = s[0]["s"]
            r["c_sync"] = s[0]["c"]
            r["s_sync_err"] = abs(s[0]["s"] - ref_sync[0]["s"])
            r["c_sync_err"] = abs(s[0]["c"] - ref_sync[0]["c"])
        a = sel("sasync", E, n)
        if a and ref_async and a[0].get("s") is not None:
            r["s_async"] = a[0]["s"]
            r["c_async"] = a[0]["c"]
            r["s_async_err"] = abs(a[0]["s"] - ref_async[0]["s"])
            r["c_async_err"] = abs(a[0]["c"] - ref_async[0]["c"])
        c = sel("phic", E, n)
        if c:
            r["phic_absorbing_frac"] = float(np.mean([1.0 if x["absorbing"] else 0.0 for x in c]))
            r["phic_seeds"] = len(c)
            if ref_phic:
                r["phic_outcome_diff"] = abs(r["phic_absorbing_frac"] -
                                             float(np.mean([1.0 if x["absorbing"] else 0.0 for x in ref_phic])))
        if imp:
            ii = [x for x in imp if float(x["E"]) == E and float(x["n"]) == n]
            if ii:
                r["impact_e_err"] = max(abs(float(x["rel_err_e"])) for x in ii)
                r["impact_tc_err"] = max(abs(float(x["rel_err_tc"])) for x in ii)
        for name, tr in (("traj_sync", trs), ("traj_async", tra)):
            ii = [x for x in tr if float(x["E"]) == E and float(x["n"]) == n]
            if ii:
                r[name + "_dz_dt"] = float(ii[0]["max_dz_dt"])
                r[name + "_dz_E"] = float(ii[0]["max_dz_E"])
        rows.append(r)
    keys = ["E_Pa", "n", "steps_per_period", "s_per_period_1000", "grain_steps_per_s", "impact_e_err", "impact_tc_err",
            "traj_sync_dz_dt", "traj_sync_dz_E", "traj_async_dz_dt", "traj_async_dz_E", "T_ss", "T_ss_err", "T_rel_err",
            "T_rel_sigma", "s_sync", "c_sync", "s_sync_err", "c_sync_err", "s_async", "c_async", "s_async_err",
            "c_async_err", "phic_absorbing_frac", "phic_seeds", "phic_outcome_diff"]
    cost_model(rows)
    keys.insert(4, "s_per_period_model")
    skip_p = os.path.join(study, "dem_skip.csv")
    if os.path.exists(skip_p):
        sk = read_csv(skip_p)
        write_csv(os.path.join(res, "accuracy_dem_skip.csv"), sk, list(sk[0].keys()))
        skip_times(rows, sk)
        keys.insert(5, "s_per_period_skip")
    write_csv(os.path.join(res, "accuracy_dem.csv"), rows, keys)
    t = []
    for r in rows:
        t.append([e_label(r["E_Pa"]), "%g" % r["n"], r.get("steps_per_period", "-"), fmt(r.get("s_per_period_model"), ".2f"),
                  fmt(r.get("s_per_period_skip"), ".3f"),
                  fmt(r.get("impact_e_err"), ".1e"), fmt(r.get("impact_tc_err"), ".1e"),
                  fmt(r.get("traj_async_dz_dt"), ".1e"), fmt(r.get("traj_async_dz_E"), ".1e"),
                  fmt(r.get("traj_sync_dz_E"), ".1e"),
                  "%s +- %s" % (fmt(100 * r.get("T_rel_err", float("nan")), ".2f"), fmt(100 * r.get("T_rel_sigma", float("nan")), ".2f")),
                  "%s / %s" % (fmt(r.get("s_sync"), ".3f"), fmt(r.get("c_sync"), ".3f")),
                  "%s / %s" % (fmt(r.get("s_async"), ".3f"), fmt(r.get("c_async"), ".3f")),
                  fmt(r.get("phic_absorbing_frac"), ".2f")])
    md.append("### DEM: run time against error (reference: %s, dt = t_c/%g)\n" % (e_label(REF_E), n_ref))
    md.append(md_table(["E", "n (dt = t_c/n)", "steps/period", "s/period (1000 grains, 1 thread, cost model)",
                        "s/period with skipping (dem.skip)",
                        "impact e err (max)", "impact t_c err (max)", "traj dz, same E (sigma)",
                        "traj dz vs 200 GPa (sigma)", "sync attractor dz vs 200 GPa",
                        "T_ss diff % +- 1 sigma", "s / c sync point", "s / c async point",
                        "absorbing fraction near phi_c"], t))
    pareto_plot(rows, media, n_ref)
    md.append("Run time in the figure: steps per period x 1000 / the median grain-step rate at that E "
              "(grain-steps/s at E = " + ", ".join("%s: %.3g" % (e_label(E), v) for E, v in sorted(
                  {r["E_Pa"]: 1000.0 * r["steps_per_period"] / r["s_per_period_model"] for r in rows
                   if "s_per_period_model" in r}.items(), reverse=True)) + ").\n")


def cost_model(rows):
    """Run time of each setting: steps per period x 1000 grains / the median grain-step rate of
    the runs at that E (one thread), which removes the load noise of single runs on the shared
    machine and keeps the E dependence of the cost per step."""
    rate = {}
    for E in {r["E_Pa"] for r in rows}:
        v = [r["grain_steps_per_s"] for r in rows if r["E_Pa"] == E and "grain_steps_per_s" in r]
        if v:
            rate[E] = float(np.median(v))
    for r in rows:
        if "steps_per_period" in r and r["E_Pa"] in rate:
            r["s_per_period_model"] = 1000.0 * r["steps_per_period"] / rate[r["E_Pa"]]


def skip_times(rows, sk):
    """Run time with free-flight skipping (dem.skip, the scenes' default): the cost model's time
    times the skipping / stepped CPU-time ratio measured interleaved on the T_ss point
    (bench_accuracy_dem skip); the errors are the stepped engine's (bit for bit)."""
    # (where skipping is not used, both runs are the stepped engine: the ratio is 1, whatever the noise)
    ratio = {(float(x["E"]), float(x["n"])): float(x["skip_over_stepped"]) if int(x["skip_used"]) else 1.0 for x in sk}
    for r in rows:
        q = ratio.get((r["E_Pa"], r["n"]))
        if q is not None and "s_per_period_model" in r:
            r["s_per_period_skip"] = r["s_per_period_model"] * q


def pareto_only(res, media):
    """The figure from the committed tables (tests/bench/results/accuracy_dem.csv and
    accuracy_dem_skip.csv)."""
    rows = []
    for x in read_csv(os.path.join(res, "accuracy_dem.csv")):
        r = {}
        for k, v in x.items():
            if v not in ("", None):
                try:
                    r[k] = float(v)
                except ValueError:
                    r[k] = v
        rows.append(r)
    skip_p = os.path.join(res, "accuracy_dem_skip.csv")
    if os.path.exists(skip_p):
        skip_times(rows, read_csv(skip_p))
    n_ref = max(r["n"] for r in rows if r["E_Pa"] == REF_E)
    pareto_plot(rows, media, n_ref)


def pareto_plot(rows, media, n_ref):
    """Six panels of error against run time; run time = steps per period x 1000 grains / the
    median grain-step rate of the runs at that E (one thread), which removes the load noise of
    single runs on the shared machine and keeps the E dependence of the cost per step."""
    panels = [("impact_tc_err", "single impact: contact time, max rel. error", "log"),
              ("impact_e_err", "single impact: restitution, max rel. error", "log"),
              ("traj_async_dz_E", "one grain, A 0.105, h 1.88, 3 periods: max |dz| (sigma) vs 200 GPa t_c/240", "log"),
              ("traj_sync_dz_E", "one grain, A 0.025, h 1.2: attractor max |dz| (sigma) vs 200 GPa t_c/240", "log"),
              ("T_signed", "T_ss at phi 0.5: T/T_ref - 1 (bars 1 sigma; grey: reference 1 sigma)", "linear"),
              ("c_sync_signed", "c at the synchronized point (A 0.025, h 1.2, phi 0.05): c - c_ref", "linear")]
    ref = [r for r in rows if r["E_Pa"] == REF_E and r["n"] == n_ref]
    for r in rows:
        if "T_ss" in r and ref and "T_ss" in ref[0]:
            r["T_signed"] = r["T_ss"] / ref[0]["T_ss"] - 1
        if "c_sync" in r and ref and "c_sync" in ref[0]:
            r["c_sync_signed"] = r["c_sync"] - ref[0]["c_sync"]
    skip = any("s_per_period_skip" in r for r in rows)
    tkey = "s_per_period_skip" if skip else "s_per_period_model"
    fig, axs = plt.subplots(2, 3, figsize=(18, 9.5))
    Es = sorted({r["E_Pa"] for r in rows}, reverse=True)
    cmap = plt.get_cmap("viridis")
    for ax, (key, title, yscale) in zip(axs.flat, panels):
        for k, E in enumerate(Es):
            rr = [r for r in rows if r["E_Pa"] == E and key in r and "s_per_period_model" in r]
            if not rr:
                continue
            y = [r[key] if yscale == "linear" else max(r[key], 1e-12) for r in rr]
            col = cmap(k / max(1, len(Es) - 1))
            if skip:
                # the stepped engine's times, faint: the same errors, bit for bit
                ax.plot([r["s_per_period_model"] for r in rr], y, "o--", color=col, alpha=0.25, ms=3, lw=0.8)
            x = [r[tkey] if tkey in r else r["s_per_period_model"] for r in rr]
            ax.plot(x, y, "o-", color=col, label=e_label(E))
            if key == "T_signed":
                ax.errorbar(x, y, yerr=[r["T_ss_err"] / ref[0]["T_ss"] for r in rr], fmt="none", ecolor=col, alpha=0.6)
            for r, xi, yi in zip(rr, x, y):
                ax.annotate("%g" % r["n"], (xi, yi), textcoords="offset points", xytext=(4, 3), fontsize=7)
                if r["E_Pa"] == REF_E and r["n"] == 30:
                    ax.plot([xi], [yi], "s", ms=12, mfc="none", mec="r", mew=1.5)
                if r["E_Pa"] == REF_E and r["n"] == 20:
                    ax.plot([xi], [yi], "D", ms=12, mfc="none", mec="m", mew=1.5)
        ax.set_xscale("log")
        ax.set_yscale(yscale)
        if key == "T_signed" and ref:
            e0 = ref[0]["T_ss_err"] / ref[0]["T_ss"]
            ax.axhspan(-e0, e0, color="0.85", zorder=0)
            ax.axhline(0, color="k", lw=0.6)
        if key == "c_sync_signed":
            ax.axhline(0, color="k", lw=0.6)
        ax.set_xlabel("run time: s per drive period for 1000 grains, 1 thread" + (" (skipping)" if skip else ""))
        ax.set_title(title, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, title="E (labels: n of dt = t_c/n)", title_fontsize=7)
    fig.suptitle("DEM run time against error. Red square: the current default (200 GPa, t_c/30); magenta "
                 "diamond: the knee (200 GPa, t_c/20); observables against 200 GPa, t_c/%g" % n_ref +
                 ("\nsolid: run times with free-flight skipping (dem.skip, the scenes' default; settings under 5000 "
                  "steps per period are stepped); faint dashed: the same settings stepped (the same errors, bit for bit)"
                  if skip else ""), fontsize=10)
    fig.tight_layout()
    fig.savefig(os.path.join(media, "accuracy_dem_pareto.png"), dpi=110)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("study", nargs="?")
    ap.add_argument("--pareto-only", action="store_true")
    ap.add_argument("--results", default="tests/bench/results")
    ap.add_argument("--media", default="media")
    a = ap.parse_args()
    os.makedirs(a.media, exist_ok=True)
    if a.pareto_only:
        pareto_only(a.results, a.media)
        return
    if not a.study:
        ap.error("STUDY is required (or --pareto-only)")
    os.makedirs(a.results, exist_ok=True)
    md = []
    theory(a.study, a.results, md)
    cg(a.study, a.results, a.media, md)
    dem(a.study, a.results, a.media, md)
    text = "\n".join(md) + "\n"
    with open(os.path.join(a.study, "tables.md"), "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
