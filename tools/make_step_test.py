"""Write data/step_test.csv: a noisy step test of a plant that is not the paper's.

Plant ``2 e^{-8 s} / (12 s + 1)**3.6`` at rest with input 0.5 and output 4.0,
input step of +1.5 at t = 20 s, sampled every 0.5 s for 300 s, Gaussian
measurement noise of standard deviation 0.02 on y (about 0.7 % of the
response), fixed seed. The noise-free response is the regularised lower
incomplete gamma function (scipy.special.gammainc), written here without the
package so that the data do not depend on the code that identifies them.

Usage: python tools/make_step_test.py [OUT.csv]   (default data/step_test.csv)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import scipy.special

K, T, N, L = 2.0, 12.0, 3.6, 8.0
U0, STEP, T_STEP = 0.5, 1.5, 20.0
Y0 = 4.0
DT, T_END, NOISE, SEED = 0.5, 300.0, 0.02, 20261215


def make(path: Path) -> None:
    rng = np.random.default_rng(SEED)
    t = np.arange(0.0, T_END + DT / 2, DT)
    u = np.where(t >= T_STEP, U0 + STEP, U0)
    x = np.maximum(t - T_STEP - L, 0.0) / T
    y = Y0 + K * STEP * scipy.special.gammainc(N, x) + rng.normal(0.0, NOISE, t.size)
    lines = ["t,u,y"] + [f"{a:.1f},{b:.3f},{c:.6f}" for a, b, c in zip(t, u, y, strict=True)]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    make(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent.parent
         / "data" / "step_test.csv")
