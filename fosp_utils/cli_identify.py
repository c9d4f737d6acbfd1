"""``python -m fosp_utils identify DATA.csv [--no-delay] [--plot FILE.png]``.

Reads a step test (CSV with a header row holding the columns ``t,u,y``, in
any order, other columns ignored), fits ``K e^{-L s}/(T s + 1)**n`` with
:func:`fosp_utils.identify.identify` and prints one JSON object on stdout.
Bad input exits with status 2 and one line on stderr naming the problem.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

__all__ = ["add_parser", "add_arguments", "run", "read_step_test"]

COLUMNS = ("t", "u", "y")
HELP = "identify K, T, n and a dead time L from a step test (CSV t,u,y)"


def read_step_test(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Columns ``t, u, y`` of a CSV step test; ValueError naming what is wrong."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as e:
        raise ValueError(f"cannot read {path}: {e.strerror or e}") from e
    except UnicodeDecodeError as e:
        raise ValueError(f"{path} is not a UTF-8 text CSV file") from e
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise ValueError(f"{path} is empty: expected a header row with the columns t,u,y")
    header = [c.strip().lower() for c in rows[0]]
    for name in COLUMNS:
        if name not in header:
            raise ValueError(f"{path}: missing column {name!r} (the header has: "
                             f"{', '.join(header) or 'nothing'}; expected t,u,y)")
    idx = [header.index(name) for name in COLUMNS]
    data = np.empty((len(rows) - 1, 3))
    for i, row in enumerate(rows[1:], start=2):
        for j, (name, k) in enumerate(zip(COLUMNS, idx, strict=True)):
            cell = row[k].strip() if k < len(row) else ""
            try:
                data[i - 2, j] = float(cell) if cell else np.nan
            except ValueError:
                raise ValueError(f"{path}: line {i}, column {name!r}: {cell!r} is not a "
                                 "number") from None
            if not np.isfinite(data[i - 2, j]):
                raise ValueError(f"{path}: line {i}, column {name!r}: NaN or missing value")
    return data[:, 0], data[:, 1], data[:, 2]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("data", metavar="DATA.csv", help="step test with columns t,u,y")
    p.add_argument("--no-delay", action="store_true", help="fix the dead time L = 0")
    p.add_argument("--plot", metavar="FILE.png", default=None,
                   help="draw the data and the fitted response")


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("identify", help=HELP, description=__doc__.splitlines()[0])
    add_arguments(p)
    p.set_defaults(run=run)
    return p


def _plot(path: str, t, u, y, res) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fosp_utils.identify import step_response

    fig, (ax, axu) = plt.subplots(2, 1, sharex=True, figsize=(7, 5),
                                  gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(t, y, ".", ms=2, color="0.5", label="data")
    tf = np.linspace(t[0], t[-1], 2000)
    ax.plot(tf, step_response(tf, res.K, res.T, res.n, res.L, res.t0, res.u_step, res.y0),
            color="C0", label=f"fit: K={res.K:.4g}, T={res.T:.4g} s, n={res.n:.4g}, "
                              f"L={res.L:.4g} s")
    ax.set_ylabel("y")
    ax.legend(loc="lower right")
    axu.step(t, u, where="post", color="C1")
    axu.set_ylabel("u")
    axu.set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from fosp_utils.identify import identify

    try:
        t, u, y = read_step_test(args.data)
        res = identify(t, u, y, delay=not args.no_delay)
    except ValueError as e:
        print(f"python -m fosp_utils identify: error: {e}", file=sys.stderr)
        return 2
    if args.plot:
        _plot(args.plot, t, u, y, res)
    print(json.dumps(res.as_dict()))
    return 0
