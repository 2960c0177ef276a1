#!/usr/bin/env python3
"""One point of the paper's Fig. 3 from Python: the steady temperature of the coarse-grained
model at phi = 0.3 (Delta = 0.025, gamma = 0.01, alpha = 0.95, tau_s = inf) against the kinetic
theory's closed form (eq. 8). N = 5000 disks for 4000 tau-hat, the first 1000 discarded as the
transient (T relaxes at the rate ~ 2 gamma); a few seconds. Prints T_ss with its standard error
from 10 block averages, T_theory and their relative difference."""
import numpy as np

import vibro

phi = 0.3
cell = vibro.Cell("cg", N=5000, phi=phi, alpha=0.95, delta=0.025, gamma=0.01, tau_s=float("inf"),
                  T0=0.05, seed=1)
t, T = cell.run(4000.0, sample_dt=1.0)
steady = T[t >= 1000.0]
blocks = np.array_split(steady, 10)
means = np.array([b.mean() for b in blocks])
T_ss, err = steady.mean(), means.std(ddof=1) / np.sqrt(len(means))
T_th = vibro.theory.T_inf(phi)
print("T_ss=%.5f" % T_ss)
print("T_ss_err=%.5f" % err)
print("T_theory=%.17g" % T_th)
print("rel_diff=%+.4f" % (T_ss / T_th - 1))
