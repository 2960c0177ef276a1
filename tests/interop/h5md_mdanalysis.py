#!/usr/bin/python3
"""interop.h5md_mdanalysis: MDAnalysis (Debian python3-mdanalysis) loads the H5MD trajectories of a
real cg and a real DEM run, and what it reads agrees with what vibro wrote elsewhere in the same
file by other code paths, read with h5py:
  - particle count = /scene N; box = sqrt(pi N / (4 phi)) from /scene (and the plate gap dem.h);
  - frame times = k * output.frame_dt; DEM steps = t * /results/steps_per_period;
  - the last frame's positions and velocities = /state (the runner's end-of-run dump);
  - T = (1/2)<vx^2 + vy^2> of every frame's velocities = /timeseries/T at the same time;
  - the unwrapped positions (position + image * box) move less than a box side between frames,
    and some grain did cross a boundary (so the images were exercised);
  - no warning from MDAnalysis while loading and reading (except DeprecationWarnings of Python
    modules it imports);
and the unit strings an SI trajectory carries follow the H5MD units grammar, with values equal to
the reduced run's times the SI scale (same scene and seed). A trajectory in MD units
(output.h5md_units = "md": nm, ps) is loaded with MDAnalysis' own unit conversion on (its
default): positions, box and velocities in Angstrom and Angstrom/ps, times in ps, equal to the
reduced run's times sigma, 1/f (MDAnalysis 2.4 knows no "m" or "s" lengths and times from H5MD
units, so an SI file loads only with convert_units=False).
Exits 77 (skipped) when MDAnalysis is not installed."""
import math
import os
import re
import subprocess
import sys
import tempfile
import warnings

try:
    import numpy as np
    import h5py
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import MDAnalysis as mda
except ImportError as e:
    print(f"SKIP: {e} (install the Debian package python3-mdanalysis)")
    sys.exit(77)

VIBRO = os.environ.get("VIBRO_BIN", "vibro")
SCENES = os.environ["VIBRO_SCENES"]
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from interop_common import check, fails, pclose  # noqa: E402


def run(scene, out, *sets):
    cmd = [VIBRO, "run", os.path.join(SCENES, scene), "-o", os.path.dirname(out), "--quiet",
           "--set", "output.hdf5=" + os.path.basename(out), "--set", "output.trajectory=true",
           "--set", "output.mp4=", "--set", "output.png=", "--set", "output.still="]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True)


def load(path):
    """What a user does: an empty universe of N atoms, then the H5MD reader. convert_units=False
    because reduced units (sigma, tau-hat) have no unit string MDAnalysis could convert."""
    n = h5py.File(path, "r")["particles/all/position/value"].shape[1]
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        u = mda.Universe.empty(n, trajectory=True)
        u.load_new(path, format="H5MD", convert_units=False)
        frames = [(ts.time, ts.dimensions.copy(), ts.positions.copy(), ts.velocities.copy(), ts.data["step"])
                  for ts in u.trajectory]
    bad = [f"{x.category.__name__}: {x.message}" for x in w if not issubclass(x.category, DeprecationWarning)]
    check(not bad, f"{path}: MDAnalysis warned: {bad}")
    return u, frames


def verify(path, engine, frame_dt, dim_real):
    f = h5py.File(path, "r")
    sc = f["scene"].attrs
    N = int(sc[f"{engine}.N"])
    phi = float(sc[f"{engine}.phi"])
    L = math.sqrt(math.pi * N / (4 * phi))
    u, frames = load(path)
    check(u.atoms.n_atoms == N, f"{path}: {u.atoms.n_atoms} atoms, /scene has N = {N}")
    zedge = float(sc["dem.h"]) if engine == "dem" else 1.0
    times = np.array([fr[0] for fr in frames])
    check(len(frames) >= 5, f"{path}: {len(frames)} frames")
    check(np.allclose(times, frame_dt * np.arange(len(frames)), rtol=0, atol=1e-9 * frame_dt * len(frames)),
          f"{path}: frame times {times} are not k * {frame_dt}")
    for k, (t, dims, pos, vel, step) in enumerate(frames):
        # float32 in MDAnalysis: relative 6e-8; allow 1e-6
        check(np.allclose(dims, [L, L, zedge, 90, 90, 90], rtol=1e-6), f"{path} frame {k}: box {dims}, expected L = {L}")
    if engine == "dem":
        spp = int(f["results"].attrs["steps_per_period"])
        steps = np.array([fr[4] for fr in frames])
        check(np.array_equal(steps, np.rint(times * spp).astype(int)),
              f"{path}: steps {steps} are not t * {spp} (the integrator's steps)")
    else:
        steps = np.array([fr[4] for fr in frames])
        check(np.all(np.diff(steps) > 0), f"{path}: cg steps (events processed) {steps} do not increase")
    # the last frame is the end of the run, which /state holds (written by the runner)
    st = f["state"]
    names = ["x", "y", "z"][:dim_real]
    last = frames[-1]
    check(abs(float(st.attrs["t"]) - last[0]) < 1e-9, f"{path}: /state t = {st.attrs['t']}, last frame t = {last[0]}")
    for c, name in enumerate(names):
        same = pclose(last[2][:, c], st[name][:], L, 1e-6 * L) if c < 2 else np.allclose(last[2][:, c], st[name][:], rtol=0, atol=1e-6 * L)
        check(same, f"{path}: last frame {name} != /state/{name}")
        check(np.allclose(last[3][:, c], st["v" + name][:], rtol=1e-6, atol=1e-7),
              f"{path}: last frame v{name} != /state/v{name}")
    if dim_real == 2:
        check(np.all(last[2][:, 2] == 0) and np.all(last[3][:, 2] == 0), f"{path}: cg z or vz not 0")
    # T of each frame against the sampled time series (the runner's own sums, in double)
    ts_t, ts_T = f["timeseries/t"][:], f["timeseries/T"][:]
    for t, _, _, vel, _ in frames:
        j = np.argmin(abs(ts_t - t))
        if abs(ts_t[j] - t) > 1e-9 * max(1, t):
            continue
        Tm = 0.5 * np.mean(vel[:, 0].astype(float) ** 2 + vel[:, 1].astype(float) ** 2)
        check(abs(Tm - ts_T[j]) <= 1e-5 * ts_T[j], f"{path}: t = {t}: T from MDAnalysis velocities {Tm}, /timeseries/T {ts_T[j]}")
    # images: unwrapped positions are continuous, and some grain crossed a boundary
    img = f["particles/all/image/value"][:]
    pos = f["particles/all/position/value"][:]
    unw = pos[:, :, :2] + img[:, :, :2] * L
    check(np.abs(np.diff(unw, axis=0)).max() < 0.5 * L, f"{path}: unwrapped positions jump between frames")
    check(np.abs(img).max() >= 1, f"{path}: no grain crossed a boundary (the test does not exercise image)")
    for name in ("id", "species", "radius", "mass"):
        check(f[f"particles/all/{name}"].shape == (N,), f"{path}: /particles/all/{name} is not [N]")
    a = f["h5md/author"].attrs["name"]
    check(isinstance(a, bytes), f"{path}: author name is not a fixed-length string")
    print(f"ok: {path}: {N} grains, {len(frames)} frames, box {L:.4f}, last frame = /state, T = /timeseries/T")
    return frames


# H5MD units module grammar: factors separated by one space; at most one number, first; a symbol
# with an optional non-zero signed integer power; no symbol twice.
SI_SYMBOLS = {"m", "kg", "s", "A", "K", "mol", "cd", "rad", "sr", "Hz", "N", "Pa", "J", "W", "C", "V",
              "u"}  # u: the dalton, a unit accepted for use with the SI (SI brochure, table 8)
SI_PREFIXES = ["", "n", "p", "k", "M", "G", "m", "f"]


def unit_ok(u):
    parts = u.split(" ")
    seen = set()
    for k, p in enumerate(parts):
        if re.fullmatch(r"[0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?", p):
            if k:
                return False
            continue
        m = re.fullmatch(r"([A-Za-z]+)([-+]?[1-9][0-9]*)?", p)
        if not m or not any(m.group(1) == pre + sym for pre in SI_PREFIXES for sym in SI_SYMBOLS if sym != "kg" or not pre) \
                or m.group(1) in seen:
            return False
        seen.add(m.group(1))
    return True


with tempfile.TemporaryDirectory() as d:
    cg = os.path.join(d, "cg.h5")
    run("cg_active.cfg", cg, "cg.N=400", "run.duration=200", "output.frame_dt=10", "output.h5md_3d=true",
        "output.author=A. N. Author")
    verify(cg, "cg", 10.0, 2)
    check(h5py.File(cg)["h5md/author"].attrs["name"] == b"A. N. Author", "output.author is not the H5MD author")
    dem = os.path.join(d, "dem.h5")
    run("dem_active.cfg", dem, "dem.N=200", "run.duration=6", "output.frame_dt=1")
    verify(dem, "dem", 1.0, 3)
    # vibro export --format xyz: MDAnalysis' XYZ reader gets the positions of every frame
    for path, dim in ((cg, 2), (dem, 3)):
        xyz = path[:-3] + ".xyz"
        subprocess.run([VIBRO, "export", path, "--format", "xyz", "-o", xyz, "-q"], check=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # XYZ has no masses: MDAnalysis warns that it cannot guess them
            ux = mda.Universe(xyz, format="XYZ")
        h = h5py.File(path, "r")
        P = h["particles/all/position/value"][:]
        zf = h["observables/z_floor/value"][:] if dim == 3 else np.zeros(len(P))
        check(len(ux.trajectory) == len(P), f"{xyz}: {len(ux.trajectory)} frames, the H5MD file has {len(P)}")
        for k, ts in enumerate(ux.trajectory):
            want = P[k].copy()
            want[:, 2] -= zf[k]  # xyz heights are above the bottom plate
            check(np.allclose(ts.positions, want, rtol=0, atol=1e-5), f"{xyz} frame {k}: positions differ from the H5MD frame")
        print(f"ok: {xyz}: {len(P)} frames read by MDAnalysis' XYZ reader = the H5MD positions")
    # a 2D cg trajectory is legal H5MD; MDAnalysis refuses it by design (3D boxes only)
    cg2 = os.path.join(d, "cg2.h5")
    run("cg_active.cfg", cg2, "cg.N=100", "run.duration=10", "output.frame_dt=5")
    try:
        load(cg2)
        check(False, "MDAnalysis loaded a 2D box (the test's premise changed)")
    except ValueError as e:
        check("3-dimensional" in str(e), f"unexpected refusal of the 2D file: {e}")
    # SI: grammar-valid unit strings, the units module declared, values = reduced x scale
    si = os.path.join(d, "si.h5")
    run("dem_active.cfg", si, "dem.N=200", "run.duration=6", "output.frame_dt=1", "output.h5md_units=si")
    fr, fs = h5py.File(dem), h5py.File(si)
    check(fs["h5md/modules/units"].attrs["system"] == b"SI", "SI file: /h5md/modules/units system is not SI")
    sigma, freq, mass = (float(fs["scene"].attrs[k]) for k in ("dem.sigma", "dem.f", "dem.m"))
    want = {"particles/all/position": ("m", sigma), "particles/all/velocity": ("m s-1", sigma * freq),
            "particles/all/box/edges": ("m", sigma), "observables/temperature": ("J", mass * (sigma * freq) ** 2)}
    for g, (unit, scale) in want.items():
        got = fs[g + "/value"].attrs["unit"]
        check(got == unit.encode() and unit_ok(got.decode()), f"SI file: {g}/value unit {got!r}, expected {unit!r}")
        check(fs[g + "/time"].attrs["unit"] == b"s", f"SI file: {g}/time unit is not s")
        check(np.allclose(fs[g + "/value"][:], fr[g + "/value"][:] * scale, rtol=1e-12, atol=0), f"SI file: {g} != reduced x {scale}")
        check(np.allclose(fs[g + "/time"][:], fr[g + "/time"][:] / freq, rtol=1e-12), f"SI file: {g}/time != reduced / f")
    bad = []
    fs.visititems(lambda n, o: bad.append(n) if "unit" in o.attrs and n.startswith(("particles", "observables"))
                  and not unit_ok(o.attrs["unit"].decode()) else None)
    check(not bad, f"SI file: unit strings outside the H5MD grammar: {bad}")
    # the reduced files carry no unit attribute in /particles and /observables (none would parse)
    bad = []
    fr.visititems(lambda n, o: bad.append(n) if "unit" in o.attrs and n.startswith(("particles", "observables")) else None)
    check(not bad, f"reduced file: unit attributes {bad}")
    # MD units: MDAnalysis converts them itself (convert_units=True, its default) to Angstrom, ps
    md = os.path.join(d, "md.h5")
    run("dem_active.cfg", md, "dem.N=200", "run.duration=6", "output.frame_dt=1", "output.h5md_units=md")
    fm = h5py.File(md)
    want = {"particles/all/position": "nm", "particles/all/velocity": "nm ps-1", "particles/all/box/edges": "nm",
            "observables/temperature": "kJ mol-1"}
    for g, unit in want.items():
        got = fm[g + "/value"].attrs["unit"]
        check(got == unit and unit_ok(got), f"MD file: {g}/value unit {got!r}, expected {unit!r}")
    check(fm["particles/all/mass"].attrs["unit"] == "u", "MD file: mass unit is not u")
    N = fm["particles/all/position/value"].shape[1]
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        um = mda.Universe.empty(N, trajectory=True)
        um.load_new(md, format="H5MD")  # convert_units=True
        got = [(ts.time, ts.dimensions.copy(), ts.positions.copy(), ts.velocities.copy()) for ts in um.trajectory]
    bad = [f"{x.category.__name__}: {x.message}" for x in w if not issubclass(x.category, DeprecationWarning)]
    check(not bad, f"MD file: MDAnalysis warned: {bad}")
    A = sigma * 1e10                  # Angstrom per sigma
    ps = 1e12 / freq                  # ps per drive period
    P, V = fr["particles/all/position/value"][:], fr["particles/all/velocity/value"][:]
    Bx = fr["particles/all/box/edges/value"][:]
    check(len(got) == len(P), f"MD file: MDAnalysis read {len(got)} frames, the reduced file has {len(P)}")
    for k, (t, dims, pos, vel) in enumerate(got):
        # float32 in MDAnalysis: relative 6e-8; allow 1e-6
        check(abs(t - fr["particles/all/position/time"][k] * ps) <= 1e-9 * ps * (k + 1), f"MD file frame {k}: time {t} ps")
        check(np.allclose(dims[:3], np.diag(Bx[k]) * A, rtol=1e-6), f"MD file frame {k}: box {dims[:3]} Angstrom")
        check(np.allclose(pos, P[k] * A, rtol=1e-6, atol=1e-6 * A), f"MD file frame {k}: positions != reduced x {A} Angstrom")
        check(np.allclose(vel, V[k] * A / ps, rtol=1e-6, atol=1e-6 * A / ps), f"MD file frame {k}: velocities != reduced x sigma f in Angstrom/ps")
    print(f"ok: {md}: MDAnalysis converted nm, ps to Angstrom, ps: {len(got)} frames = reduced x sigma, 1/f")
    # vibro reads its SI file back in reduced units: render draws the same box
    r = subprocess.run([VIBRO, "render", si, "-o", d, "--quiet", "--set", "output.png=" + os.path.join(d, "f"),
                        "--set", "render.width=64", "--set", "render.height=64", "--set", "render.overlay=false"])
    check(r.returncode == 0, f"vibro render of the SI trajectory exited {r.returncode}")

if fails:
    print(f"{len(fails)} failure(s)")
    sys.exit(1)
print("all checks passed")
