#!/usr/bin/python3
"""Draw the synchronization map (paper Fig. 2c; Maire et al., PRL 132, 238202 (2024)) from the
tables written by `vibro syncmap -o FILE.h5` (/tables/syncmap: columns A, h, s, s_floor, c,
c_period, periodic; attributes nA, nh, grains, dem.*).

One row per map, three panels over (A, h): the degree of synchronization s, the synchronized
fraction c (the largest group of grains on one common vertical trajectory), and the period of
that group where c is large. The paths of the paper's Fig. 2a (h = 1.88) and Fig. 2b (h = 1.63)
are marked at the amplitudes given with --paths-A (default: the paper's, including A = 0.105 and
0.121), the extra points of --extra (A,h pairs) as stars, and the lift-off amplitude
A = g / (2 pi f)^2 (below it a grain resting on the floor never leaves it) as a dashed line.

Run with Debian's python3 (python3-matplotlib, python3-h5py):
  /usr/bin/python3 tools/fig2c.py syncmap.h5 [more.h5 ...] -o media/fig2c.png
"""
import argparse
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

PATH_H = (1.88, 1.63)
PATH_A = (0.07, 0.09, 0.105, 0.121, 0.14)


def read_map(path):
    with h5py.File(path, "r") as f:
        t = f["/tables/syncmap"]
        cols = {k: np.asarray(t[k]) for k in ("A", "h", "s", "s_floor", "c", "c_period", "periodic")}
        attrs = {k: t.attrs[k] for k in t.attrs}
        status = f["/results"].attrs.get("status", b"ok")
    if isinstance(status, bytes):
        status = status.decode()
    nA, nh = int(attrs["nA"]), int(attrs["nh"])
    n = len(cols["A"])
    if n != nA * nh:
        sys.exit("fig2c.py: %s holds %d of %d x %d points (status %s); rerun the map" % (path, n, nA, nh, status))
    grid = {k: v.reshape(nA, nh) for k, v in cols.items()}
    return grid, attrs


def edges(v):
    """Cell edges around grid values (uniform or not)."""
    v = np.asarray(v, dtype=float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def mark_paths(ax, A_paths, grid):
    """A_paths: the amplitudes marked, one list for both paths or a dict {h: list}."""
    Amin, Amax = grid["A"][0, 0], grid["A"][-1, 0]
    for h, mk, name in zip(PATH_H, ("o", "s"), ("Fig. 2a", "Fig. 2b")):
        As = A_paths.get(h, []) if isinstance(A_paths, dict) else A_paths
        As = [a for a in As if Amin - 1e-9 <= a <= Amax + 1e-9]
        if not As:
            continue
        ax.plot([min(As), max(As)], [h, h], "-", color="white", lw=2.6, zorder=3)
        ax.plot([min(As), max(As)], [h, h], "-", color="black", lw=1.0, zorder=4)
        ax.plot(As, [h] * len(As), mk, ms=6, mfc="white", mec="black", mew=1.2, zorder=5,
                label="%s path, h = %g" % (name, h))
        for a in As:
            if abs(a - 0.105) < 1e-9 or abs(a - 0.121) < 1e-9:
                ax.plot([a], [h], mk, ms=7, mfc="red", mec="black", mew=1.0, zorder=6)


def liftoff_A(at):
    """Amplitude (sigma) where the plate's peak acceleration (2 pi f)^2 A reaches g."""
    g = float(at.get("dem.g", 9.81))
    f = float(at.get("dem.f", 53.0))
    sigma = float(at.get("dem.sigma", 2.5e-3))
    return g / ((2 * np.pi * f) ** 2 * sigma)


def draw_row(fig, axs, path, A_paths, extra, first):
    g, at = read_map(path)
    Ae, he = edges(g["A"][:, 0]), edges(g["h"][0, :])
    floor = float(np.median(g["s_floor"]))
    E = float(at.get("dem.E", np.nan))
    e = float(at.get("dem.e_gw", np.nan))
    tag = "E = %.3g Pa, $e_{gw}$ = %g" % (E, e)

    ax = axs[0]
    pm = ax.pcolormesh(Ae, he, g["s"].T, cmap="viridis", vmin=0, vmax=1, shading="flat")
    fig.colorbar(pm, ax=ax, label=r"$s = \langle|\langle e^{i\theta_j}\rangle|\rangle_t$")
    ax.set_title(r"%s: $s$ (random floor %.3f)" % (tag, floor), fontsize=9.5)

    ax = axs[1]
    pm = ax.pcolormesh(Ae, he, g["c"].T, cmap="magma", vmin=0, vmax=1, shading="flat")
    fig.colorbar(pm, ax=ax, label="largest coinciding group / N")
    ax.set_title(r"%s: synchronized fraction $c$" % tag, fontsize=9.5)

    ax = axs[2]
    per = np.where(g["c"] >= 0.5, g["c_period"], -1).astype(float)
    per = np.ma.masked_less(per, 0)
    cmap = plt.get_cmap("tab10", 9)
    cmap.set_bad("0.85")
    pm = ax.pcolormesh(Ae, he, per.T, cmap=cmap, vmin=-0.5, vmax=8.5, shading="flat")
    cb = fig.colorbar(pm, ax=ax, ticks=range(0, 9), label="period, drive periods (0 = aperiodic)")
    cb.ax.set_yticklabels(["0"] + [str(k) for k in range(1, 9)])
    ax.set_title("%s: period where c >= 1/2 (grey: c < 1/2)" % tag, fontsize=9.5)

    Al = liftoff_A(at)
    for ax in axs:
        ax.set_xlabel(r"$A/\sigma$")
        ax.set_ylabel(r"$h/\sigma$")
        mark_paths(ax, A_paths, g)
        ax.axvline(Al, color="white", lw=2.2, ls="-", zorder=2)
        ax.axvline(Al, color="black", lw=1.0, ls="--", zorder=2, label="lift-off A = %.4f" % Al)
        for (a, h) in extra:
            ax.plot([a], [h], "*", ms=12, mfc="magenta", mec="black", mew=0.8, zorder=7,
                    label="control A = %g, h = %g" % (a, h))
    if first:
        axs[0].legend(loc="lower right", fontsize=6.5, framealpha=0.85)
    return at


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("map", nargs="+", help="HDF5 files of vibro syncmap (one row each)")
    ap.add_argument("-o", "--out", default="media/fig2c.png", help="PNG to write (default media/fig2c.png)")
    ap.add_argument("--paths-A", default=",".join("%g" % a for a in PATH_A),
                    help="amplitudes marked on the h = 1.88 and 1.63 paths, A,A,... for both or "
                         "1.88=A,A,...;1.63=A,A,... per path (default %(default)s)")
    ap.add_argument("--dpi", type=int, default=150)
    ap.add_argument("--extra", default="", help="extra points A,h;A,h;... drawn as stars")
    ap.add_argument("--title", default="", help="text appended to the figure title")
    args = ap.parse_args()
    if "=" in args.paths_A:  # per path: H=A,A,...;H=A,...
        A_paths = {}
        for part in args.paths_A.split(";"):
            h, As = part.split("=")
            A_paths[float(h)] = [float(x) for x in As.split(",") if x]
    else:
        A_paths = [float(x) for x in args.paths_A.split(",") if x]
    extra = [tuple(float(v) for v in p.split(",")) for p in args.extra.split(";") if p]

    n = len(args.map)
    fig, axs = plt.subplots(n, 3, figsize=(15.5, 4.6 * n + 0.3), constrained_layout=True, squeeze=False)
    at = None
    for k, path in enumerate(args.map):
        at = draw_row(fig, axs[k], path, A_paths, extra, k == 0)
    fig.suptitle("Isolated grains between the vibrating plates (vibro syncmap): %d grains per point, %d transient "
                 "periods, step t_c/%g, coincidence within %g sigma in z (red markers: A = 0.105, 0.121)%s"
                 % (int(at["grains"]), int(at["periods"]), float(at.get("dem.dt_per_tc", 30)), float(at["tol_z"]), args.title),
                 fontsize=10)
    fig.savefig(args.out, dpi=args.dpi)
    print("fig2c.py: wrote %s" % args.out)


if __name__ == "__main__":
    main()
