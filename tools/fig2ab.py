#!/usr/bin/python3
"""Draw the paper's Fig. 2a/2b (Maire et al., PRL 132, 238202 (2024)) from the sweep tables of
tools/fig2ab.sh: T_ss(phi) of the DEM cell on the paths h = 1.88 (a) and h = 1.63 (b), hot starts
(filled) and cold starts (open), and T(t) of the runs next to each transition (c, d); classify each
curve's transition and print the evidence.

Input: a directory with <start>_h<digits>_A<digits>[_e<digits>][_N<n>][_<suffix>].h5 (vibro sweep
tables, /tables/sweep; e: e_gw, default 0.9; a suffix marks a refinement merged into its curve),
when the sweeps kept their runs <name>.h5.runs/pNNNNN/*.h5 (each run's /timeseries/T), and
optionally n500_pass.h5 (the N = 500 locating pass, varying dem.phi, dem.A and dem.h; drawn as
crosses: the finite-size comparison).

State of a run: absorbing when T at the end of the run is below dem.T_absorb (a run that decays
late counts as absorbing even when the sweep's own 'absorbing' flag, which asks for 10 % of the
run below the threshold, is not yet set); its T_ss is then drawn as 0. Active runs: T_ss and its
block-average error from the sweep table.

Protocol (docs/fig2.md), per (A, h):
  phi_c       midpoint between the largest absorbing and the smallest active phi of the hot starts
              (half the spacing as its uncertainty);
  bistable    phi where the hot start ends active and the cold start ends absorbing;
  jump        fit the first three active hot points with the most concave continuous onset
              we admit, T = a (phi - phi0)^beta with the 2D directed-percolation exponent
              beta = 0.58 (T^(1/beta) is linear in phi: weighted least squares, errors scaled by
              sqrt(chi2/dof) when above 1); gap = phi_abs - phi0, phi_abs the largest absorbing
              phi below the active ones. A continuous onset has phi0 >= phi_abs (gap <= 0 within
              its error); gap > max(2 sigma, half a grid step) means the active branch ends at a
              finite T_ss: a jump. (Also listed: J = T_ss(phi_a) / T_ss(phi_a + 0.1).)
  verdict     discontinuous if bistable at some phi, or a jump;
              continuous if the cold starts (where run) agree with the hot starts and no jump;
              undetermined otherwise.

Run with Debian's python3 (python3-matplotlib, python3-h5py):
  /usr/bin/python3 tools/fig2ab.py build/fig2ab -o media/fig2ab.png
"""
import argparse
import glob
import json
import os
import re
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

T_ABSORB = 1e-6
BETA_DP = 0.58  # order-parameter exponent of 2D directed percolation (Hinrichsen 2000)
NAME = re.compile(r"(hot|cold)_h(\d)(\d+)_A(\d)(\d+)(?:_e(\d)(\d+))?(_N\d+)?(?:_[a-z]+)?$")
E_GW_DEFAULT = 0.9
# panels: (h, e_gw) of each column
PANELS = ((1.88, 0.9), (1.63, 0.9), (1.65, 0.7))
# (h, A, e_gw) where isolated grains of this material (E = 1e8 Pa) synchronize (s > 0.9, vibro syncmap)
# curves whose T(t) near phi_c is drawn in the lower panels
TT = {1.88: (0.065, 0.105), 1.63: (0.115, 0.14), 1.65: (0.13, 0.145)}
SYNC = {(1.88, 0.065, 0.9), (1.63, 0.115, 0.9), (1.65, 0.145, 0.7)}


def parse_name(stem):
    m = NAME.match(stem)
    if not m:
        return None
    start, h0, h1, a0, a1, e0, e1, n = m.groups()
    e = float(e0 + "." + e1) if e0 else E_GW_DEFAULT
    return start + (n or ""), float(h0 + "." + h1), float(a0 + "." + a1), e


def read_sweep(path):
    with h5py.File(path, "r") as f:
        t = f["/tables/sweep"]
        cols = {k: np.asarray(t[k]) for k in t.keys()}
    order = np.argsort(cols["dem.phi"])
    return {k: v[order] for k, v in cols.items()}


def read_series(path, point):
    runs = glob.glob("%s.runs/p%05d/*.h5" % (path[:-3] if path.endswith(".h5") else path, point))
    runs = [r for r in runs if os.path.basename(r) != "sweep.h5"]
    if not runs:
        runs = glob.glob("%s.runs/p%05d/*.h5" % (path, point))
    if not runs:
        return None
    with h5py.File(runs[0], "r") as f:
        return np.asarray(f["timeseries/t"]), np.asarray(f["timeseries/T"])


def load(work):
    curves = {}
    for path in sorted(glob.glob(os.path.join(work, "*.h5"))):
        key = parse_name(os.path.basename(path)[:-3])
        if key is None:
            continue
        start, h, A, e = key
        c = read_sweep(path)
        ok = c["status"] == 0
        phi = c["dem.phi"][ok]
        Tf = c["T_final"][ok]
        Tss = c["T_ss"][ok]
        err = c["T_ss_err"][ok]
        pts = c["point"][ok]
        absorbed = ~(Tf >= T_ABSORB)
        series = [read_series(path, int(p)) for p in pts]
        d = dict(phi=phi, T=np.where(absorbed, 0.0, Tss), err=np.where(absorbed, 0.0, err), absorbed=absorbed,
                 series=series, Tf=Tf, path=path)
        cur = curves.setdefault((h, A, e), {})
        if start in cur:
            # a refinement (<name>_<suffix>.h5): merge, the later file's points replacing equal phi
            old = cur[start]
            keep = ~np.isin(np.round(old["phi"], 6), np.round(d["phi"], 6))
            cat = {k: (np.concatenate([old[k][keep], d[k]]) if k not in ("series", "path")
                       else None) for k in d}
            cat["series"] = [sr for sr, kp in zip(old["series"], keep) if kp] + d["series"]
            order = np.argsort(cat["phi"])
            d = {k: (v[order] if isinstance(v, np.ndarray) else v) for k, v in cat.items()}
            d["series"] = [cat["series"][i] for i in order]
            d["path"] = path
        cur[start] = d
    return curves


def load_pass(path):
    """The N = 500 locating pass (one table varying dem.phi, dem.A, dem.h): {(h, A): (phi, T)}."""
    out = {}
    if not path or not os.path.exists(path):
        return out
    c = read_sweep(path)
    ok = c["status"] == 0
    for h in np.unique(c["dem.h"][ok]):
        for A in np.unique(c["dem.A"][ok]):
            m = ok & (c["dem.h"] == h) & (c["dem.A"] == A)
            ab = ~(c["T_final"][m] >= T_ABSORB)
            out[(round(float(h), 3), round(float(A), 3), E_GW_DEFAULT)] = (c["dem.phi"][m], np.where(ab, 0.0, c["T_ss"][m]), ab)
    return out


def classify(cur):
    hot = cur.get("hot")
    if hot is None or not hot["absorbed"].any() or hot["absorbed"].all():
        return None
    phi, T, err, ab = hot["phi"], hot["T"], hot["err"], hot["absorbed"]
    act = np.where(~ab)[0]
    # the hot-start threshold: first active phi above which every run is active
    ia = next(k for k in act if (~ab[k:]).all())
    lo = phi[ia - 1] if ia > 0 else np.nan
    phi_a = phi[ia]
    r = dict(phi_c=0.5 * (lo + phi_a), phi_c_err=0.5 * (phi_a - lo), phi_a=float(phi_a), T_a=float(T[ia]),
             err_a=float(err[ia]))
    up = phi_a + 0.1
    r["T_up"] = float(np.interp(up, phi[ia:], T[ia:])) if up <= phi[-1] + 1e-9 else float(T[-1])
    r["J"] = r["T_a"] / r["T_up"] if r["T_up"] > 0 else np.nan
    r["z"] = r["T_a"] / r["err_a"] if r["err_a"] > 0 else np.inf
    k3 = slice(ia, min(ia + 3, len(phi)))
    x, y = phi[k3], T[k3] ** (1 / BETA_DP)
    ey = np.maximum((1 / BETA_DP) * T[k3] ** (1 / BETA_DP - 1) * err[k3], 1e-12)
    r["phi0"], r["phi0_err"] = np.nan, np.nan
    if len(x) >= 2:
        w = 1 / ey ** 2
        X = np.vstack([np.ones_like(x), x]).T
        cov = np.linalg.inv(X.T @ (X * w[:, None]))
        b0, b1 = cov @ (X.T @ (w * y))
        if len(x) > 2:
            chi2 = float(np.sum(w * (y - b0 - b1 * x) ** 2)) / (len(x) - 2)
            cov = cov * max(chi2, 1.0)
        if b1 > 0:
            phi0 = -b0 / b1
            # d phi0 = -(d b0 + phi0 d b1) / b1
            g = np.array([-1 / b1, -phi0 / b1])
            r["phi0"], r["phi0_err"] = float(phi0), float(np.sqrt(g @ cov @ g))
    r["gap"] = float(lo - r["phi0"]) if np.isfinite(lo) else np.nan
    step = float(phi_a - lo) if np.isfinite(lo) else 0.025
    r["jump"] = bool(np.isfinite(r["gap"]) and r["gap"] > max(2 * r["phi0_err"], 0.5 * step))
    # active hot runs below the threshold (re-entrant or long-lived) are listed, not used
    r["hot_active_below"] = [float(p) for p in phi[:ia][~ab[:ia]]]
    bist, agree = [], []
    cold = cur.get("cold")
    if cold is not None:
        for p, cab, cT in zip(cold["phi"], cold["absorbed"], cold["T"]):
            k = np.where(np.abs(phi - p) < 1e-9)[0]
            if len(k) == 0:
                continue
            if not ab[k[0]] and cab:
                bist.append(float(p))
            elif ab[k[0]] == cab:
                agree.append(float(p))
        r["cold_threshold"] = float(cold["phi"][~cold["absorbed"]].min()) if (~cold["absorbed"]).any() else np.nan
    r["bistable"] = bist
    r["agree"] = agree
    r["cold_run"] = cold is not None
    if bist or r["jump"]:
        r["verdict"] = "discontinuous"
    elif cold is not None and not bist and not r["jump"]:
        r["verdict"] = "continuous"
    else:
        r["verdict"] = "undetermined"
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("work", help="directory with the sweep tables of tools/fig2ab.sh")
    ap.add_argument("-o", "--out", default="media/fig2ab.png")
    ap.add_argument("--json", help="write the classification here (default: next to the PNG's work dir)")
    ap.add_argument("--dpi", type=int, default=130)
    args = ap.parse_args()
    curves = load(args.work)
    n500 = load_pass(os.path.join(args.work, "n500_pass.h5"))
    if not curves:
        sys.exit("fig2ab.py: no sweep tables in %s" % args.work)

    panels = [pe for pe in PANELS if any(abs(k[0] - pe[0]) < 1e-9 and abs(k[2] - pe[1]) < 1e-9 for k in curves)]
    fig, axs = plt.subplots(2, len(panels), figsize=(8.0 * len(panels), 10.5), constrained_layout=True, squeeze=False)
    colors = {0.09: "tab:blue", 0.105: "tab:orange", 0.115: "tab:purple", 0.121: "tab:green", 0.14: "tab:red",
              0.13: "tab:brown", 0.145: "tab:pink", 0.065: "tab:cyan", 0.07: "tab:olive"}
    summary = []
    for col, (h, egw) in enumerate(panels):
        ax, axt = axs[0, col], axs[1, col]
        keys = sorted(k for k in curves if abs(k[0] - h) < 1e-9 and abs(k[2] - egw) < 1e-9)
        for key in keys:
            hh, A = key[0], key[1]
            cur = curves[key]
            c = colors.get(A, None)
            r = classify(cur)
            tag = ""
            if r:
                tag = ", $\\phi_c$ = %.3f, %s" % (r["phi_c"], r["verdict"])
                summary.append(dict(h=h, A=A, e_gw=egw, **{k: v for k, v in r.items()}))
            big = A in (0.105, 0.121)
            if (round(h, 3), round(A, 3), egw) in SYNC:
                tag += " [synchronized]"
            for start in sorted(k for k in cur if k.startswith("hot_N")):
                d = cur[start]
                ax.errorbar(d["phi"], d["T"], yerr=d["err"], fmt="D-.", color=c, ms=5, lw=0.9, capsize=2,
                            mfc="0.8", mew=1.0, label="A = %g, N = %s hot" % (A, start[5:]))
                act = np.where(~d["absorbed"])[0]
                if r and len(act):
                    k2 = next(k for k in act if (~d["absorbed"][k:]).all())
                    if k2 > 0:
                        summary[-1]["phi_c_" + start[4:]] = 0.5 * (d["phi"][k2] + d["phi"][k2 - 1])
                    summary[-1]["T_" + start[4:]] = [[float(p), float(t), float(e)]
                                                     for p, t, e in zip(d["phi"], d["T"], d["err"])]
            for start in ("hot", "cold"):
                d = cur.get(start)
                if d is None:
                    continue
                mk = "o" if start == "hot" else "s"
                ax.errorbar(d["phi"], d["T"], yerr=d["err"], fmt=mk + ("-" if start == "hot" else "--"),
                            color=c, ms=7 if big else 4.5, lw=1.6 if big else 0.9, capsize=2,
                            mfc=c if start == "hot" else "white", mew=1.2,
                            label=("A = %g%s" % (A, tag)) if start == "hot" else "A = %g cold start" % A)
            p5 = n500.get((round(h, 3), round(A, 3), egw))
            if p5 is not None:
                ax.plot(p5[0], p5[1], "x:", color=c, ms=5, lw=0.8, label="A = %g, N = 500 (locating pass)" % A)
                act5 = np.where(~p5[2])[0]
                if r and len(act5):
                    k5 = next(k for k in act5 if (~p5[2][k:]).all())
                    if k5 > 0:
                        r["phi_c_N500"] = 0.5 * (p5[0][k5] + p5[0][k5 - 1])
                        summary[-1]["phi_c_N500"] = r["phi_c_N500"]
            # T(t) of the hot runs at the two grid points around phi_c and of the cold run at phi_a
            if r and A in TT.get(round(h, 3), ()) and cur["hot"]["series"][0] is not None:
                d = cur["hot"]
                for p in (r["phi_c"] - r["phi_c_err"], r["phi_a"]):
                    k = int(np.argmin(np.abs(d["phi"] - p)))
                    s = d["series"][k]
                    if s is not None:
                        axt.semilogy(s[0], np.maximum(s[1], 1e-12), "-", color=c, lw=0.9,
                                     alpha=1.0 if p == r["phi_a"] else 0.55,
                                     label="A = %g, $\\phi$ = %.3f hot" % (A, d["phi"][k]))
                cd = cur.get("cold")
                if cd is not None and cd["series"][0] is not None:
                    k = int(np.argmin(np.abs(cd["phi"] - r["phi_a"])))
                    s = cd["series"][k]
                    if s is not None and abs(cd["phi"][k] - r["phi_a"]) < 1e-6:
                        axt.semilogy(s[0], np.maximum(s[1], 1e-12), ":", color=c, lw=1.2,
                                     label="A = %g, $\\phi$ = %.3f cold" % (A, cd["phi"][k]))
        ax.set_xlabel(r"$\phi$")
        ax.set_ylabel(r"$T_{ss}$  [$m(\sigma f)^2$]")
        ax.set_title("(%s) h = %g$\\sigma$, $e_{gw}$ = %g: circles hot ($v_0$ = 1 $\\sigma f$), squares cold ($v_0$ = 0.02)"
                     % ("abe"[col], h, egw), fontsize=9.5)
        ax.legend(fontsize=7, loc="upper left", ncol=2)
        top = max(float(np.max(d["T"] + d["err"])) for k in keys for d in curves[k].values())
        ax.set_ylim(-0.01, 1.55 * top)  # room for the legend
        axt.axhline(T_ABSORB, color="0.5", lw=0.8, ls="--")
        axt.set_ylim(1e-12, 2)
        axt.set_xlabel("t  [drive periods]")
        axt.set_ylabel(r"$T(t)$  [$m(\sigma f)^2$]")
        axt.set_title("(%s) h = %g$\\sigma$, $e_{gw}$ = %g: T(t) next to each $\\phi_c$ (dashed: absorbing threshold)"
                      % ("cdf"[col], h, egw), fontsize=9.5)
        axt.legend(fontsize=6.5, loc="lower left", ncol=2)
    fig.suptitle("DEM, N = 1000, steel ($e_{gg}$ = 0.9, $\\mu$ = 0.3; $e_{gw}$ as titled), E = 1e8 Pa; "
                 "T = 0: absorbing at the end of the run",
                 fontsize=11)
    fig.savefig(args.out, dpi=args.dpi)
    js = args.json or os.path.join(args.work, "fig2ab_classification.json")
    with open(js, "w") as f:
        json.dump(summary, f, indent=1, default=float)
    for r in summary:
        print("h = %.2f A = %.3f e_gw = %.1f: phi_c = %.4f +- %.4f, first active phi = %.3f T_ss = %.4g +- %.2g, J = %.2f; "
              "DP-onset fit phi0 = %.4f +- %.4f, gap = %.4f (jump: %s); bistable at %s, hot = cold at %s, "
              "hot active below threshold at %s -> %s"
              % (r["h"], r["A"], r["e_gw"], r["phi_c"], r["phi_c_err"], r["phi_a"], r["T_a"], r["err_a"], r["J"], r["phi0"],
                 r["phi0_err"], r["gap"], r["jump"], r["bistable"], r["agree"], r["hot_active_below"], r["verdict"]))
        if "phi_c_N500" in r:
            print("    N = 500 locating pass (steps of 0.05): phi_c = %.3f" % r["phi_c_N500"])
        if "T_N2000" in r:
            print("    N = 2000: phi_c = %s, T_ss(phi) = %s" % (r.get("phi_c_N2000", "n/a"), r["T_N2000"]))
    print("fig2ab.py: wrote %s and %s" % (args.out, js))


if __name__ == "__main__":
    main()
