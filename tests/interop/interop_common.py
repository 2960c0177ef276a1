"""Helpers shared by the interop tests: periodic comparison and failure collection."""
import numpy as np

fails = []


def pclose(a, b, L, atol):
    """a == b on a periodic axis of side L (a DEM /state may hold a grain just outside [0, L))."""
    d = np.asarray(a, float) - np.asarray(b, float)
    return np.all(np.abs(d - L * np.round(d / L)) <= atol)


def check(cond, what):
    if not cond:
        fails.append(what)
        print("FAIL:", what)
