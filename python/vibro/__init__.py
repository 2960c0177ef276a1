"""vibro from Python: cells of the coarse-grained (cg) and DEM models of a vibrated granular
layer, built from keyword parameters or a scene file, run to a time, read as NumPy arrays,
drawn to NumPy images; and the kinetic theory of the coarse-grained model.

    import vibro
    c = vibro.Cell("cg", N=2000, phi=0.3, seed=3)       # cg.* keys by their short names
    t, T = c.run(500.0, sample_dt=1.0)                   # T(t) sampled on the way, NumPy arrays
    xy, v = c.positions, c.velocities                    # (N, 2) for cg, (N, 3) for dem
    img = c.render(colour="energy", width=640, height=360)   # (360, 640, 3) uint8
    vibro.theory.T_inf(0.3)                              # closed-form T_ss, tau_s = inf (eq. 8)

Units are the engines' (see `vibro help units`): cg m = sigma = 1 and time tau-hat; dem grain
diameters, drive periods and m (sigma f)^2 for T. Keys and their ranges: `vibro help scene`.
The module calls libvibro (vibro/api.h) through ctypes; $VIBRO_LIBRARY overrides its path.
"""

import ctypes
import math
import os

import numpy as np

__all__ = ["Cell", "VibroError", "theory", "version", "library_path"]


class VibroError(RuntimeError):
    """An error reported by libvibro (bad input names the key, the value, the range, the unit)."""

    def __init__(self, code, message):
        super().__init__(message)
        self.code = code


class _Err(ctypes.Structure):
    _fields_ = [("code", ctypes.c_int), ("msg", ctypes.c_char * 1024)]


def library_path():
    """The libvibro this module loads: $VIBRO_LIBRARY, else the one installed beside it."""
    env = os.environ.get("VIBRO_LIBRARY")
    if env:
        return env
    try:
        from . import _config
    except ImportError:
        raise VibroError(1, "libvibro not found: set VIBRO_LIBRARY to build/src/api/libvibro.so, "
                            "or install vibro (cmake --install BUILD --prefix P)") from None
    return os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), _config.LIBRARY))


_lib = ctypes.CDLL(library_path())
_P = ctypes.c_void_p
_D = ctypes.c_double
_DP = ctypes.POINTER(ctypes.c_double)
_E = ctypes.POINTER(_Err)
for name, res, args in [
    ("vb_api_version", ctypes.c_char_p, []),
    ("vb_api_scene_engine", ctypes.c_char_p, [ctypes.c_char_p, _E]),
    ("vb_sim_create", _P, [ctypes.c_char_p, ctypes.c_char_p, ctypes.POINTER(ctypes.c_char_p), ctypes.c_int, _E]),
    ("vb_sim_destroy", None, [_P]),
    ("vb_sim_engine", ctypes.c_char_p, [_P]),
    ("vb_sim_n", ctypes.c_long, [_P]),
    ("vb_sim_box", _D, [_P]),
    ("vb_sim_time", _D, [_P]),
    ("vb_sim_temperature", _D, [_P]),
    ("vb_sim_absorbing", ctypes.c_int, [_P]),
    ("vb_sim_run_until", ctypes.c_int, [_P, _D, _E]),
    ("vb_sim_get", ctypes.c_int, [_P, ctypes.c_char_p, _DP, _E]),
    ("vb_sim_set_render", ctypes.c_int, [_P, ctypes.POINTER(ctypes.c_char_p), ctypes.c_int, _E]),
    ("vb_sim_render_size", None, [_P, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int)]),
    ("vb_sim_render", ctypes.c_int, [_P, ctypes.POINTER(ctypes.c_ubyte), _E]),
    ("vb_api_theory_T_inf", _D, [_D, _D, _D, _D, _E]),
    ("vb_api_theory_roots", ctypes.c_int, [_D, _D, _D, _D, _D, _DP, ctypes.POINTER(ctypes.c_int), ctypes.c_int, _E]),
    ("vb_api_theory_thresholds", ctypes.c_int, [_D, _D, _D, _D, _DP, _DP, _DP, _E]),
]:
    fn = getattr(_lib, name)
    fn.restype = res
    fn.argtypes = args


def version():
    """The library's version string, e.g. "0.1.0"."""
    return _lib.vb_api_version().decode()


def _check(rc, err):
    if rc != 0:
        raise VibroError(err.code or rc, err.msg.decode(errors="replace"))


def _value(v):
    """A Python value as the text of a scene assignment (what `--set key=value` takes)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and math.isinf(v) and v > 0:
        return "inf"
    if isinstance(v, str):
        return '"%s"' % v if not v.startswith('"') else v
    return repr(v) if isinstance(v, float) else str(v)


def _assignments(section, params):
    """Keyword parameters as "key=value" strings: a short name goes to `section`, a name with
    a double underscore names the section (run__seed -> run.seed)."""
    out = []
    for k, v in params.items():
        key = k.replace("__", ".") if "__" in k else "%s.%s" % (section, k)
        out.append(("%s=%s" % (key, _value(v))).encode())
    return out


def _c_strings(items):
    arr = (ctypes.c_char_p * max(len(items), 1))(*items)
    return arr, len(items)


class Cell:
    """A cg or DEM cell at t = 0.

    Cell(engine="cg", scene=None, sets=None, **params)
      engine  "cg" or "dem" (ignored with a scene file, which names its own engine)
      scene   path of a scene file (libconfig, as for `vibro run`), or None for the defaults
      sets    mapping of full keys to values, e.g. {"run.seed": 4, "render.view": "side"}
      params  keys of the engine's section by their short names (phi=0.3 is cg.phi=0.3 for cg),
              or section__key for other sections (run__seed=4); seed=... is the run seed.
    Output keys (output.*) are not acted on: the cell writes no files.
    """

    def __init__(self, engine="cg", scene=None, sets=None, **params):
        self._h = None
        section = engine
        if scene is not None:  # the file names its engine, which short names refer to
            err = _Err()
            name = _lib.vb_api_scene_engine(os.fspath(scene).encode(), ctypes.byref(err))
            if not name:
                raise VibroError(err.code or 2, err.msg.decode(errors="replace"))
            section = name.decode()
            scene = os.fspath(scene)
        if "seed" in params:
            params["run__seed"] = params.pop("seed")
        items = _assignments(section, params)
        for k, v in (sets or {}).items():
            items.append(("%s=%s" % (k, _value(v))).encode())
        arr, n = _c_strings(items)
        err = _Err()
        h = _lib.vb_sim_create(scene.encode() if scene else None, engine.encode(), arr, n, ctypes.byref(err))
        if not h:
            raise VibroError(err.code or 2, err.msg.decode(errors="replace"))
        self._h = h
        self.engine = _lib.vb_sim_engine(h).decode()

    def close(self):
        """Free the cell (also done when it is garbage-collected)."""
        if self._h:
            _lib.vb_sim_destroy(self._h)
            self._h = None

    def __del__(self):
        self.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @property
    def N(self):
        """Number of grains."""
        return _lib.vb_sim_n(self._h)

    @property
    def box(self):
        """Periodic box side L, grain diameters."""
        return _lib.vb_sim_box(self._h)

    @property
    def t(self):
        """Current time (cg: tau-hat; dem: drive periods)."""
        return _lib.vb_sim_time(self._h)

    @property
    def T(self):
        """Instantaneous horizontal temperature (m/2)<vx^2 + vy^2> (cg: m sigma^2/tau-hat^2;
        dem: m (sigma f)^2)."""
        return _lib.vb_sim_temperature(self._h)

    @property
    def absorbing(self):
        """True once the cell is certainly absorbing (cg: no collision can happen again; dem: T
        below dem.T_absorb)."""
        return bool(_lib.vb_sim_absorbing(self._h))

    def run_until(self, t):
        """Advance to time t (>= self.t)."""
        err = _Err()
        _check(_lib.vb_sim_run_until(self._h, float(t), ctypes.byref(err)), err)

    def run(self, t_end, sample_dt=None):
        """Advance to t_end; with sample_dt, also sample T every sample_dt from the current time
        (both ends included) and return the NumPy arrays (t, T)."""
        if sample_dt is None:
            self.run_until(t_end)
            return None
        if not sample_dt > 0:
            raise VibroError(2, "sample_dt = %r: must be > 0" % (sample_dt,))
        t0 = self.t
        n = int(math.floor((t_end - t0) / sample_dt + 1e-9))
        times = [t0 + k * sample_dt for k in range(n + 1)]
        if times[-1] < t_end:
            times.append(t_end)
        Ts = np.empty(len(times))
        for k, tk in enumerate(times):
            if k:
                self.run_until(tk)
            Ts[k] = self.T
        return np.asarray(times), Ts

    def array(self, name):
        """One per-grain array at the current time: x, y, z, vx, vy, vz, since (cg) or phase (a DEM
        cell made with dem={"phase": True}: vertical phases in [0, 2 pi), as `vibro run` measures
        them; render(colour="phase") draws them)."""
        out = np.empty(self.N, dtype=np.float64)
        err = _Err()
        _check(_lib.vb_sim_get(self._h, name.encode(), out.ctypes.data_as(_DP), ctypes.byref(err)), err)
        return out

    def _stack(self, names):
        return np.column_stack([self.array(k) for k in names])

    @property
    def positions(self):
        """Positions, grain diameters, wrapped into [0, L): (N, 2) for cg, (N, 3) for dem."""
        return self._stack(["x", "y"] if self.engine == "cg" else ["x", "y", "z"])

    @property
    def velocities(self):
        """Velocities (cg: sigma/tau-hat; dem: sigma f): (N, 2) for cg, (N, 3) for dem."""
        return self._stack(["vx", "vy"] if self.engine == "cg" else ["vx", "vy", "vz"])

    def render(self, **render):
        """The current state drawn as a movie frame: a (height, width, 3) uint8 array.
        Keyword arguments are render.* keys (view, colour, scale, cmin, cmax, width, height,
        overlay, theme); they stay set for later calls."""
        if render:
            arr, n = _c_strings(_assignments("render", render))
            err = _Err()
            _check(_lib.vb_sim_set_render(self._h, arr, n, ctypes.byref(err)), err)
        w, h = ctypes.c_int(), ctypes.c_int()
        _lib.vb_sim_render_size(self._h, ctypes.byref(w), ctypes.byref(h))
        img = np.empty((h.value, w.value, 3), dtype=np.uint8)
        err = _Err()
        _check(_lib.vb_sim_render(self._h, img.ctypes.data_as(ctypes.POINTER(ctypes.c_ubyte)), ctypes.byref(err)), err)
        return img


class _Theory:
    """Kinetic theory of the coarse-grained model (paper eq. 5-8), m = sigma = 1. Defaults are
    the paper's Fig. 3 parameters: alpha = 0.95, delta = 0.025, gamma = 0.01."""

    @staticmethod
    def T_inf(phi, alpha=0.95, delta=0.025, gamma=0.01):
        """Closed-form steady temperature for tau_s = infinity (eq. 8), m sigma^2/tau-hat^2.
        phi may be a number or an array."""
        def one(p):
            err = _Err()
            T = _lib.vb_api_theory_T_inf(alpha, delta, gamma, float(p), ctypes.byref(err))
            if err.code:
                raise VibroError(err.code, err.msg.decode(errors="replace"))
            return T
        if np.ndim(phi) == 0:
            return one(phi)
        return np.array([one(p) for p in np.ravel(phi)]).reshape(np.shape(phi))

    @staticmethod
    def roots(phi, tau_s=math.inf, alpha=0.95, delta=0.025, gamma=0.01):
        """Every stationary temperature at phi, increasing (T = 0 first), as a list of
        (T, stability) with stability "stable", "unstable" or "marginal"."""
        cap = 16
        T = (ctypes.c_double * cap)()
        st = (ctypes.c_int * cap)()
        err = _Err()
        n = _lib.vb_api_theory_roots(alpha, delta, gamma, tau_s, float(phi), T, st, cap, ctypes.byref(err))
        if n < 0:
            raise VibroError(err.code, err.msg.decode(errors="replace"))
        names = {1: "stable", 0: "unstable", -1: "marginal"}
        return [(T[k], names[st[k]]) for k in range(n)]

    @staticmethod
    def thresholds(tau_s=math.inf, alpha=0.95, delta=0.025, gamma=0.01):
        """(phi_star, T_star, phi_c): the saddle-node where the active branch appears (NaN for
        tau_s = inf) and the mean-free-path estimate l(phi_c) = delta/gamma."""
        a, b, c = ctypes.c_double(), ctypes.c_double(), ctypes.c_double()
        err = _Err()
        _check(_lib.vb_api_theory_thresholds(alpha, delta, gamma, tau_s, ctypes.byref(a), ctypes.byref(b),
                                             ctypes.byref(c), ctypes.byref(err)), err)
        return a.value, b.value, c.value


theory = _Theory()
