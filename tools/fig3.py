#!/usr/bin/python3
"""Draw the paper's Fig. 3 (Maire et al., PRL 132, 238202 (2024)): steady-state temperature of
the coarse-grained model versus packing fraction, simulations against kinetic theory.

Reads
  * theory tables written by `vibro theory -o FILE.h5` or `vibro run scenes/theory_*.cfg`
    (/tables/theory with columns phi, T, stable, branch; /results phi_c_mfp, phi_star;
    /scene attribute theory.tau_s), one file per tau_s;
  * optionally a sweep table written by `vibro sweep` over a cg scene (/tables/sweep with
    columns cg.phi, T_ss, T_ss_err, absorbing, and cg.tau_s when it was varied);
  * optionally `vibro transition` results over cg.phi (one per tau_s): /tables/transition_values
    (per phi and start: the seed mean of T_ss and the fraction of seeds active) and /results
    (order, phi_c, phi_c_err, phi_c_cold).
Draws, per tau_s, the stable (solid) and unstable (dashed) theory branches, the simulation
points with their one-sigma errors (runs that ended absorbing, or were still decaying with
T_final < T_ss / 2, as open markers at T = 0), the mean-free-path
phi_c (dashed vertical line) and a semi-log inset of the low-phi region for tau_s = inf. With
transition results: hot starts (filled) and cold starts (crosses) at every phi of the scan, the
measured phi_c as a shaded band (its error) and the verdict in the legend. Markers sit at their
true phi (no offsets).

Run with Debian's python3 (python3-matplotlib, python3-h5py):
  /usr/bin/python3 tools/fig3.py --theory th_inf.h5 th_10.h5 --sweep sweep.h5 -o media/fig3.png
"""
import argparse
import math
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


DECAYING = 0.5


def tau_label(tau):
    return r"$1/\tau_s = 0$" if math.isinf(tau) else r"$\tau_s = %g$" % tau


def read_theory(path):
    with h5py.File(path, "r") as f:
        t = f["/tables/theory"]
        tab = {k: np.asarray(t[k]) for k in ("phi", "T", "stable", "branch")}
        res = f["/results"].attrs
        sc = f["/scene"].attrs
        tau = float(sc["theory.tau_s"])
        params = {k: float(sc["theory." + k]) for k in ("alpha", "delta", "gamma")}
        return {
            "tau": tau,
            "tab": tab,
            "phi_c": float(res["phi_c_mfp"]),
            "phi_star": float(res["phi_star"]),
            "T_star": float(res["T_star"]),
            "params": params,
            "path": path,
        }


def branches(th):
    """Stable and unstable positive-T curves; the saddle-node point joins both."""
    tab = th["tab"]
    pos = tab["T"] > 0
    marg = pos & (tab["stable"] == -1)
    out = {}
    for name, sel in (("stable", pos & (tab["stable"] == 1)), ("unstable", pos & (tab["stable"] == 0))):
        sel = sel | marg
        phi, T = tab["phi"][sel], tab["T"][sel]
        order = np.lexsort((T, phi))
        out[name] = (phi[order], T[order])
    return out


def read_sweep(path):
    with h5py.File(path, "r") as f:
        t = f["/tables/sweep"]
        cols = {k: np.asarray(t[k]) for k in t.keys()}
        sc = f["/scene"].attrs
        if "cg.tau_s" not in cols:
            cols["cg.tau_s"] = np.full(len(cols["cg.phi"]), float(sc["cg.tau_s"]))
        meta = {k: sc[k] for k in sc.keys()}
    ok = cols["status"] == 0
    return {k: v[ok] for k, v in cols.items()}, meta


def seed_average(sw, tau):
    """Per phi: mean T_ss over seeds; error = max(combined run errors, seed scatter)."""
    sel = (sw["cg.tau_s"] == tau) if not math.isinf(tau) else np.isinf(sw["cg.tau_s"])
    phis = np.unique(sw["cg.phi"][sel])
    rows = []
    for p in phis:
        s = sel & (sw["cg.phi"] == p)
        T = sw["T_ss"][s]
        E = sw["T_ss_err"][s] if "T_ss_err" in sw else np.zeros_like(T)
        A = sw["absorbing"][s] if "absorbing" in sw else np.zeros_like(T)
        if "T_final" in sw:
            # still decaying at the end of the run (T_final < DECAYING * T_ss): on its way to the
            # absorbing state, so not an active steady state
            A = np.maximum(A, (sw["T_final"][s] < DECAYING * T).astype(float))
        n = len(T)
        m = float(np.nanmean(T))
        err = math.sqrt(float(np.nansum(E ** 2))) / n
        if n > 1:
            err = max(err, float(np.nanstd(T, ddof=1)) / math.sqrt(n))
        rows.append((p, m, err, float(np.mean(A)), n))
    return np.array(rows) if rows else np.zeros((0, 5))


def read_transition(path):
    with h5py.File(path, "r") as f:
        v = f["/tables/transition_values"]
        vals = {k: np.asarray(v[k]) for k in v.keys()}
        res = {}
        for k, x in f["/results"].attrs.items():
            res[k] = x.decode() if isinstance(x, bytes) else (x.item() if hasattr(x, "item") else x)
        tau = float(f["/scene"].attrs["cg.tau_s"])
        n_runs = len(f["/tables/transition/cg.phi"])
        n_unconv = int((np.asarray(f["/tables/transition/converged"]) == 0).sum())
    return {"tau": tau, "vals": vals, "res": res, "n_runs": n_runs, "n_unconv": n_unconv}


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--theory", nargs="+", required=True, help="theory HDF5 files (one per tau_s)")
    ap.add_argument("--sweep", nargs="*", default=[], help="sweep HDF5 files of the cg engine")
    ap.add_argument("--transition", nargs="*", default=[], help="vibro transition HDF5 files (one per tau_s)")
    ap.add_argument("-o", "--out", default="media/fig3.png", help="output PNG (default media/fig3.png)")
    ap.add_argument("--inset-phi", default="0.04:0.26", help="phi range of the semi-log inset (default 0.04:0.26)")
    ap.add_argument("--dpi", type=int, default=160)
    a = ap.parse_args(argv)

    ths = sorted((read_theory(p) for p in a.theory), key=lambda th: -th["tau"] if not math.isinf(th["tau"]) else -1e300)
    sweeps = [read_sweep(p) for p in a.sweep]
    trans = [read_transition(p) for p in a.transition]
    colours = {}
    palette = ["black", "tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange"]
    for i, th in enumerate(ths):
        colours[th["tau"]] = palette[i % len(palette)]
    markers = ["o", "s", "^", "D", "v", "p"]

    fig, ax = plt.subplots(figsize=(7.2, 5.0))
    lo, hi = (float(x) for x in a.inset_phi.split(":"))
    ins = ax.inset_axes([0.53, 0.1, 0.44, 0.42])

    phi_c = ths[0]["phi_c"]
    labelled = set()
    for i, th in enumerate(ths):
        c = colours[th["tau"]]
        br = branches(th)
        inf = math.isinf(th["tau"])
        ax.plot(*br["stable"], "-", color=c, lw=1.1 if inf else 1.8, zorder=4 if inf else 3,
                label=tau_label(th["tau"]) + " theory")
        if len(br["unstable"][0]):
            ax.plot(*br["unstable"], "--", color=c, lw=1.1)
        if not math.isnan(th["phi_star"]):
            ax.plot([th["phi_star"]], [th["T_star"]], "o", ms=3.5, color=c, mfc="white")
        if math.isinf(th["tau"]):
            ins.semilogy(*br["stable"], "-", color=c, lw=1.4)
        for sw, meta in sweeps:
            if "cg.tau_s" not in sw:
                continue
            rows = seed_average(sw, th["tau"])
            if not len(rows):
                continue
            act = rows[:, 3] < 0.5
            m = markers[i % len(markers)]
            label = None if th["tau"] in labelled else tau_label(th["tau"]) + " simulation"
            labelled.add(th["tau"])
            ax.errorbar(rows[act, 0], rows[act, 1], yerr=rows[act, 2], fmt=m, ms=4.5, color=c, capsize=2, label=label)
            ax.plot(rows[~act, 0], np.zeros(np.count_nonzero(~act)), m, ms=4.5, color=c, mfc="white")
            if math.isinf(th["tau"]):
                ins.errorbar(rows[act, 0], rows[act, 1], yerr=rows[act, 2], fmt=m, ms=3.5, color=c, capsize=1.5)
                ymin = 1e-6
                ins.plot(rows[~act, 0], np.full(np.count_nonzero(~act), ymin * 1.5), "v", ms=3.5, color=c, mfc="white")

        for tr in trans:
            if tr["tau"] != th["tau"] and not (math.isinf(tr["tau"]) and math.isinf(th["tau"])):
                continue
            v, res = tr["vals"], tr["res"]
            m = markers[i % len(markers)]
            for start in (0, 1):
                sel = v["start"] == start
                o = np.argsort(v["cg.phi"][sel])
                x, T, e = v["cg.phi"][sel][o], v["T_mean"][sel][o], v["T_err"][sel][o]
                act = (v["n_active"][sel][o] * 2 >= v["n"][sel][o])
                if start == 0:
                    ax.errorbar(x[act], T[act], yerr=e[act], fmt=m, ms=4.5, color=c, capsize=2,
                                label=None if th["tau"] in labelled else tau_label(th["tau"]) + " simulation (hot)")
                    labelled.add(th["tau"])
                    ax.plot(x[~act], np.zeros(np.count_nonzero(~act)), m, ms=4.5, color=c, mfc="white")
                    if math.isinf(th["tau"]):
                        ins.errorbar(x[act], T[act], yerr=e[act], fmt=m, ms=3.5, color=c, capsize=1.5)
                        ins.plot(x[~act], np.full(np.count_nonzero(~act), 1.5e-6), "v", ms=3.5, color=c, mfc="white")
                else:
                    ax.plot(x, np.where(act, T, 0.0), "x", ms=4, color=c, alpha=0.8)
            pc, pe = float(res["phi_c"]), float(res["phi_c_err"])
            if math.isfinite(pc):
                lab = r"%s: $\phi_c$ = %.4f $\pm$ %.4f, %s" % (tau_label(th["tau"]), pc, pe, res["order"])
                pcc = float(res.get("phi_c_cold", float("nan")))
                if math.isfinite(pcc):
                    lab += r" (cold starts ignite at %.3f)" % pcc
                ax.axvspan(pc - pe, pc + pe, color=c, alpha=0.18, lw=0, label=lab)
                if math.isinf(th["tau"]):
                    ins.axvspan(pc - pe, pc + pe, color=c, alpha=0.18, lw=0)
            if not math.isnan(th["phi_star"]):
                ax.axvline(th["phi_star"], color=c, ls=":", lw=0.8)

    for axis in (ax, ins):
        axis.axvline(phi_c, color="0.35", ls=(0, (4, 3)), lw=1.0)
    ax.text(phi_c, 0.38, r" $\phi_c$ (mean free path)", transform=ax.get_xaxis_transform(), va="center", ha="left",
            color="0.3", fontsize=8, rotation=90)
    p = ths[0]["params"]
    ax.set_xlabel(r"packing fraction $\phi$")
    ax.set_ylabel(r"$T_{ss}$  $[m\sigma^2/\hat\tau^2]$")
    ax.set_title(r"coarse-grained model: $\alpha = %g$, $\hat\tau\Delta/\sigma = %g$, $\hat\tau\gamma = %g$"
                 % (p["alpha"], p["delta"], p["gamma"]), fontsize=10)
    ax.set_xlim(0, max(float(np.max(th["tab"]["phi"])) for th in ths) + 0.02)
    ax.set_ylim(bottom=-0.005)
    ax.legend(loc="upper left", fontsize=8, frameon=False)
    ins.set_xlim(lo, hi)
    ins.set_ylim(1e-6, 0.1)
    ins.set_title(r"$1/\tau_s = 0$, semi-log", fontsize=8)
    ins.tick_params(labelsize=7)
    fig.text(0.99, 0.005, "solid: stable, dashed: unstable branch; open circle and dotted line: saddle-node $\\phi^*$\n"
             "filled: hot starts (seed mean), open at 0: absorbed; crosses: cold starts (seed mean); bands: measured $\\phi_c$",
             ha="right", va="bottom", fontsize=6.5, color="0.3")
    fig.tight_layout(rect=(0, 0.035, 1, 1))
    fig.savefig(a.out, dpi=a.dpi)
    print("wrote", a.out)


if __name__ == "__main__":
    main(sys.argv[1:])
