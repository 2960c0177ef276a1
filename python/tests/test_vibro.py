"""Tests of the Python module `vibro` (libvibro through ctypes).

Run by ctest (label python) with VIBRO_LIBRARY = the build's libvibro, VIBRO_BIN = the build's
vibro and PYTHONPATH = python/. The references are independent of the module: the kinetic
theory is recomputed here from the paper's equations in NumPy, and cells are compared with what
the vibro executable writes for the same scene and seed (same scene + seed => same numbers).
"""

import math
import os
import subprocess

import numpy as np
import pytest

import vibro

VIBRO = os.environ.get("VIBRO_BIN", "vibro")
HERE = os.path.dirname(os.path.abspath(__file__))
EXAMPLE = os.path.join(HERE, "..", "examples", "fig3_point.py")

h5py = pytest.importorskip("h5py")


def chi(phi):
    """Henderson's contact value (DESIGN.md section 5)."""
    return (1 - 7 * phi / 16) / (1 - phi) ** 2


def T_inf_ref(phi, alpha=0.95, delta=0.025, gamma=0.01):
    """Eq. 8 solved here: with x = sqrt(T), tau_s = inf and m = sigma = 1, G = 0 is the quadratic
    (1 - a^2) x^2 + (4 gamma / w - a D sqrt(pi)) x - D^2 = 0, w = 8 phi chi / sqrt(pi)."""
    w = 8 * phi * chi(phi) / math.sqrt(math.pi)
    a2 = 1 - alpha ** 2
    b = 4 * gamma / w - alpha * delta * math.sqrt(math.pi)
    x = (-b + math.sqrt(b * b + 4 * a2 * delta ** 2)) / (2 * a2)
    return x * x


def G_ref(phi, T, tau_s, alpha=0.95, delta=0.025, gamma=0.01):
    """Eq. 7 with the Enskog frequency and the effective kick Dbar = D (1 - exp(-2 omega tau_s))."""
    omega = 8 * phi * chi(phi) / math.sqrt(math.pi) * math.sqrt(T)
    dbar = delta * (1 - math.exp(-2 * omega * tau_s))
    return omega / 2 * (dbar ** 2 + alpha * dbar * math.sqrt(math.pi * T) - T * (1 - alpha ** 2)) - 2 * gamma * T


def write(path, text):
    with open(path, "w") as f:
        f.write(text)
    return str(path)


CG_SCENE = """engine = "cg";
run = { label = "py"; duration = 60.0; sample_dt = 2.5; seed = 11; };
cg = { N = 600; phi = 0.35; T0 = 0.02; tau_s = 40.0; };
output = { hdf5 = "py.h5"; frame_dt = 30.0; still = "py.png"; still_t = 30.0; };
render = { width = 320; height = 180; };
"""


def run_cli(scene, cwd):
    subprocess.run([VIBRO, "run", scene, "--quiet", "--force"], cwd=cwd, check=True, stdout=subprocess.DEVNULL)


# ---- cells -----------------------------------------------------------------------------------

def test_cg_initial_state():
    c = vibro.Cell("cg", N=1200, phi=0.285, T0=0.0173, seed=5)
    assert c.engine == "cg" and c.N == 1200 and c.t == 0.0
    assert c.box == pytest.approx(math.sqrt(math.pi * 1200 / (4 * 0.285)), rel=1e-14)
    xy, v = c.positions, c.velocities
    assert xy.shape == (1200, 2) and v.shape == (1200, 2)
    assert np.all((xy >= 0) & (xy < c.box))
    # T0 is exact and the total momentum is zero (vb_cg_create's documented initial state)
    assert 0.5 * np.mean(np.sum(v ** 2, axis=1)) == pytest.approx(0.0173, rel=1e-12)
    assert c.T == pytest.approx(0.0173, rel=1e-12)
    assert np.abs(v.sum(axis=0)).max() < 1e-12 * 1200
    # no two disks overlap (minimum image distance >= sigma = 1, up to round-off)
    d = xy[:, None, :] - xy[None, :, :]
    d -= c.box * np.round(d / c.box)
    r2 = np.sum(d ** 2, axis=2) + np.eye(1200) * 10
    assert r2.min() >= 1 - 1e-9


def test_cg_matches_the_cli_run(tmp_path):
    """T(t) sampled from Python equals the /timeseries of `vibro run` of the same scene, and the
    rendered frame equals the CLI's still at the same time."""
    scene = write(tmp_path / "py.cfg", CG_SCENE)
    run_cli(scene, tmp_path)
    with h5py.File(tmp_path / "py.h5", "r") as f:
        t_ref = f["timeseries/t"][:]
        T_ref = f["timeseries/T"][:]
    c = vibro.Cell(scene=scene)
    t, T = c.run(60.0, sample_dt=2.5)
    assert len(t) == len(t_ref) == 25
    np.testing.assert_allclose(t, t_ref, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(T, T_ref)  # same scene + seed => the same numbers, exactly

    c2 = vibro.Cell(scene=scene)
    c2.run_until(30.0)
    img = c2.render()
    import matplotlib.image as mpimg
    ref = np.round(mpimg.imread(tmp_path / "py.png")[:, :, :3] * 255).astype(np.uint8)
    assert img.shape == ref.shape == (180, 320, 3)
    np.testing.assert_array_equal(img, ref)


def test_keywords_and_scene_file_agree(tmp_path):
    scene = write(tmp_path / "k.cfg", CG_SCENE)
    a = vibro.Cell(scene=scene, N=400, sets={"run.seed": 3})
    b = vibro.Cell("cg", N=400, phi=0.35, T0=0.02, tau_s=40.0, seed=3)
    a.run_until(20.0)
    b.run_until(20.0)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.velocities, b.velocities)
    np.testing.assert_array_equal(a.array("since"), b.array("since"))
    c = vibro.Cell("cg", N=400, phi=0.35, T0=0.02, tau_s=40.0, seed=4)
    c.run_until(20.0)
    assert not np.array_equal(b.positions, c.positions)


def test_absorbing_cell_decays_exactly():
    """Below phi_c a cell without kicks after a while ends absorbing; from then on T decays as
    exp(-2 gamma t) exactly (DESIGN.md 4.4)."""
    c = vibro.Cell("cg", N=300, phi=0.02, T0=1e-4, delta=0.0, gamma=0.0125, seed=2)
    c.run_until(2000.0)
    assert c.absorbing
    T1 = c.T
    c.run_until(2100.0)
    assert c.T == pytest.approx(T1 * math.exp(-2 * 0.0125 * 100.0), rel=1e-12)


def test_dem_cell(tmp_path):
    scene = write(tmp_path / "d.cfg", """engine = "dem";
run = { label = "d"; duration = 2.0; sample_dt = 0.5; seed = 9; threads = 1; };
dem = { N = 60; phi = 0.25; h = 1.75; A = 0.1; E = 1e8; };
output = { hdf5 = "d.h5"; };
""")
    run_cli(scene, tmp_path)
    with h5py.File(tmp_path / "d.h5", "r") as f:
        T_ref = f["timeseries/T"][:]
    c = vibro.Cell(scene=scene)
    assert c.engine == "dem"
    t, T = c.run(2.0, sample_dt=0.5)
    np.testing.assert_array_equal(T, T_ref)
    p, v = c.positions, c.velocities
    assert p.shape == (60, 3) and v.shape == (60, 3)
    # every sphere between the plates: z - radius above the floor, z + radius below the ceiling
    # (the overlap allowed is dem.max_overlap, 0.05 sigma by default)
    floor = 0.1 * math.sin(2 * math.pi * c.t)
    assert np.all(p[:, 2] - 0.5 > floor - 0.05) and np.all(p[:, 2] + 0.5 < floor + 1.75 + 0.05)
    img = c.render(view="side", width=400, height=120)
    assert img.shape == (120, 400, 3) and len(np.unique(img.reshape(-1, 3), axis=0)) > 20


def test_dem_phases(tmp_path):
    """With dem.phase (the default) the cell measures the vertical phases as `vibro run` does: after 20 periods
    they equal, bit for bit, the phases in the run's H5MD trajectory at the same time, and a
    phase-coloured frame equals the one `vibro render` draws from that trajectory."""
    scene = write(tmp_path / "p.cfg", """engine = "dem";
run = { label = "p"; duration = 20.0; sample_dt = 0.5; seed = 4; threads = 1; };
dem = { N = 80; phi = 0.3; phase = true; };
output = { hdf5 = "p.h5"; trajectory = true; frame_dt = 20.0; };
render = { colour = "phase"; view = "side"; width = 320; height = 180; };
""")
    run_cli(scene, tmp_path)
    with h5py.File(tmp_path / "p.h5", "r") as f:
        ph_ref = f["particles/all/phase/value"][-1]
        assert f["particles/all/phase/time"][-1] == 20.0
    c = vibro.Cell(scene=scene)
    c.run_until(20.0)
    ph = c.array("phase")
    assert np.all(np.isfinite(ph)) and np.all((ph >= 0) & (ph < 2 * math.pi))
    np.testing.assert_array_equal(ph, ph_ref)
    img = c.render()
    subprocess.run([VIBRO, "render", "p.h5", "--quiet", "--set", "output.png=r"], cwd=tmp_path, check=True)
    import matplotlib.image
    ref = (matplotlib.image.imread(str(tmp_path / "r_000001.png"))[:, :, :3] * 255 + 0.5).astype(np.uint8)
    np.testing.assert_array_equal(img, ref)
    with pytest.raises(vibro.VibroError, match="dem.phase = true"):
        vibro.Cell("dem", N=40, phase=False).array("phase")


def test_errors_name_the_key():
    with pytest.raises(vibro.VibroError, match=r"cg\.phi = 1\.3: must be a number in .*0\.8\]"):
        vibro.Cell("cg", phi=1.3)
    with pytest.raises(vibro.VibroError, match="nosuchkey"):
        vibro.Cell("cg", nosuchkey=1)
    with pytest.raises(vibro.VibroError, match="engine"):
        vibro.Cell("lattice")
    c = vibro.Cell("cg", N=100, phi=0.2)
    with pytest.raises(vibro.VibroError, match="x, y, z, vx, vy, vz, since"):
        c.array("w")
    with pytest.raises(vibro.VibroError, match="render.width"):
        c.render(width=13)
    with pytest.raises(vibro.VibroError):
        c.run_until(-1.0)
    assert c.t == 0.0


# ---- theory ----------------------------------------------------------------------------------

def test_theory_closed_form_against_eq8():
    for phi in (0.12, 0.3, 0.55, 0.7):
        assert vibro.theory.T_inf(phi) == pytest.approx(T_inf_ref(phi), rel=1e-12)
    arr = vibro.theory.T_inf(np.array([0.2, 0.4]), alpha=0.9, delta=0.03, gamma=0.02)
    np.testing.assert_allclose(arr, [T_inf_ref(0.2, 0.9, 0.03, 0.02), T_inf_ref(0.4, 0.9, 0.03, 0.02)], rtol=1e-12)


def test_theory_roots_are_zeros_of_G():
    roots = vibro.theory.roots(0.3, tau_s=10.0)
    assert [s for _, s in roots] == ["stable", "unstable", "stable"]
    assert roots[0][0] == 0.0
    for T, _ in roots[1:]:
        # |G| at the root against the size of its terms (G ~ omega T): a relative 1e-9
        scale = 8 * 0.3 * chi(0.3) / math.sqrt(math.pi) * T ** 1.5
        assert abs(G_ref(0.3, T, 10.0)) < 1e-9 * scale
        assert G_ref(0.3, T * 0.999, 10.0) * G_ref(0.3, T * 1.001, 10.0) < 0
    assert [s for _, s in vibro.theory.roots(0.15, tau_s=10.0)] == ["stable"]


def test_theory_thresholds():
    phi_star, T_star, phi_c = vibro.theory.thresholds(tau_s=10.0)
    # phi_c: mean free path pi / (8 sqrt 2 phi chi) = Delta / gamma = 2.5
    assert math.pi / (8 * math.sqrt(2) * phi_c * chi(phi_c)) == pytest.approx(2.5, rel=1e-10)
    # phi*: one double root; a little below it only T = 0, a little above three roots
    assert len(vibro.theory.roots(phi_star - 1e-4, tau_s=10.0)) == 1
    assert len(vibro.theory.roots(phi_star + 1e-4, tau_s=10.0)) == 3
    assert abs(G_ref(phi_star, T_star, 10.0)) < 1e-9 * T_star
    assert math.isnan(vibro.theory.thresholds()[0])  # tau_s = inf: no saddle-node


def test_readme_example_reproduces_a_fig3_point():
    """The README's example: T_ss of a cg run at phi = 0.3 against eq. 8 (the paper's Fig. 3
    point; README: 0.0809 simulated at N = 20000, 0.0804 theory). The script prints both and
    the relative difference; at N = 5000 it lies within 1.5 % (the README's agreement within
    about 1 % plus three standard errors of this shorter run)."""
    out = subprocess.run(["/usr/bin/python3", EXAMPLE], check=True, capture_output=True, text=True).stdout
    vals = dict(line.split("=", 1) for line in out.strip().splitlines() if "=" in line)
    T_sim, T_th = float(vals["T_ss"]), float(vals["T_theory"])
    assert T_th == pytest.approx(T_inf_ref(0.3), rel=1e-12)
    assert abs(T_sim / T_th - 1) < 0.015
