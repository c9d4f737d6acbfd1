"""``python -m fosp_utils export``: a design as sampled second-order sections (JSON).

``--design KP,KI,LAM,CHI --plant K,T,N`` or ``--report DIR/report.json`` (the
``tune`` report: ``{"plant": {"K", "T", "n", ...}, "chosen": {"kp", "ki",
"lam", "chi", ...}}``), ``--dt DT --out FILE.json``. The file's schema is in
the README and in :mod:`fosp_utils.export`. Bad input exits with status 2 and
one line on stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

__all__ = ["add_parser", "add_arguments", "run"]

HELP = "export a design as discrete-time second-order sections for a PLC (JSON)"


def _floats(text: str, names: tuple[str, ...], flag: str) -> list[float]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != len(names):
        raise ValueError(f"{flag} takes {len(names)} comma-separated numbers "
                         f"{','.join(names)}, got {text!r}")
    out = []
    for name, p in zip(names, parts, strict=True):
        try:
            v = float(p)
        except ValueError:
            raise ValueError(f"{flag}: {name} = {p!r} is not a number") from None
        if not math.isfinite(v):
            raise ValueError(f"{flag}: {name} must be finite, got {p!r}")
        out.append(v)
    return out


def _from_report(path: str) -> tuple[list[float], list[float]]:
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as e:
        raise ValueError(f"--report: cannot read {path}: {e.strerror or e}") from e
    except json.JSONDecodeError as e:
        raise ValueError(f"--report: {path} is not valid JSON ({e.msg}, line {e.lineno})") from e
    if not isinstance(doc, dict):
        raise ValueError(f"--report: {path} must hold a JSON object with 'plant' and 'chosen'")
    vals = {}
    for section, keys in (("plant", ("K", "T", "n")), ("chosen", ("kp", "ki", "lam", "chi"))):
        sub = doc.get(section)
        if not isinstance(sub, dict):
            raise ValueError(f"--report: {path} has no object {section!r}")
        for k in keys:
            v = sub.get(k)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"--report: {section}.{k} must be a finite number, got {v!r}")
            vals[(section, k)] = float(v)
    L = doc["plant"].get("L", 0.0)
    if isinstance(L, int | float) and not isinstance(L, bool) and L != 0.0:
        raise ValueError(f"--report: plant.L = {L} is a dead time; the exported loop has none "
                         "(the predictor's model is K/(T s + 1)**n): export a model without L")
    return ([vals[("chosen", k)] for k in ("kp", "ki", "lam", "chi")],
            [vals[("plant", k)] for k in ("K", "T", "n")])


def add_arguments(p: argparse.ArgumentParser) -> None:
    from fosp_utils.approx import METHODS
    from fosp_utils.export import DISCRETISATIONS
    from fosp_utils.scenario import PAPER_SCENARIO as S

    p.add_argument("--design", metavar="KP,KI,LAM,CHI", help="the design")
    p.add_argument("--plant", metavar="K,T,N", help="the model K/(T s + 1)**N (and the plant)")
    p.add_argument("--report", metavar="DIR/report.json",
                   help="take the design and plant from a tune report instead")
    p.add_argument("--dt", type=float, required=True, metavar="DT", help="sample time in s")
    p.add_argument("--out", required=True, metavar="FILE.json", help="output file")
    p.add_argument("--wb", type=float, default=1e-4, metavar="RAD_S",
                   help="approximation band, lower edge in rad/s (default 1e-4)")
    p.add_argument("--wh", type=float, default=None, metavar="RAD_S",
                   help="approximation band, upper edge in rad/s (default pi/dt, Nyquist)")
    p.add_argument("--approx-method", choices=sorted(METHODS), default="fit",
                   help="rational approximation of the fractional factors (default fit)")
    p.add_argument("--order", type=int, default=None, metavar="N",
                   help="approximation order (default: 2 pairs/decade for fit, N=5 for oustaloup)")
    p.add_argument("--discretisation", choices=DISCRETISATIONS, default="tustin",
                   help="map of each continuous factor to z (default tustin)")
    p.add_argument("--u-min", type=float, default=None, metavar="U",
                   help="actuator lower limit (default none)")
    p.add_argument("--u-max", type=float, default=None, metavar="U",
                   help="actuator upper limit (default none)")
    p.add_argument("--t-r", type=float, default=S.t_r, help=f"set-point step time, s ({S.t_r})")
    p.add_argument("--r", type=float, default=S.r, help=f"set-point step ({S.r})")
    p.add_argument("--t-d", type=float, default=S.t_d, help=f"disturbance time, s ({S.t_d})")
    p.add_argument("--d", type=float, default=S.d, help=f"input disturbance ({S.d})")
    p.add_argument("--t-end", type=float, default=S.t_end, help=f"horizon, s ({S.t_end})")


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("export", help=HELP, description=__doc__.splitlines()[0])
    add_arguments(p)
    p.set_defaults(run=run)
    return p


def _run(args: argparse.Namespace) -> int:
    from fosp_utils.export import (
        _check_limits,
        controller_document,
        deviation_report,
        export_design,
        export_settings,
        write_json,
    )
    from fosp_utils.models import Plant
    from fosp_utils.scenario import Scenario

    if args.report is not None:
        if args.design is not None or args.plant is not None:
            raise ValueError("--report replaces --design and --plant; give one or the other")
        design, plant = _from_report(args.report)
    else:
        if args.design is None or args.plant is None:
            raise ValueError("give --design KP,KI,LAM,CHI and --plant K,T,N, or --report FILE")
        design = _floats(args.design, ("KP", "KI", "LAM", "CHI"), "--design")
        plant = _floats(args.plant, ("K", "T", "N"), "--plant")
    if not (math.isfinite(args.dt) and args.dt > 0):
        raise ValueError(f"--dt must be > 0 (allowed range (0, inf)), got {args.dt}")
    model = Plant(*plant)
    scenario = Scenario(args.t_r, args.r, args.t_d, args.d, args.t_end)
    u_min, u_max = _check_limits(args.u_min, args.u_max)
    settings = export_settings(args.dt, wb=args.wb, wh=args.wh, method=args.approx_method,
                               order=args.order)
    ctrl = export_design(*design, model=model, dt=args.dt, settings=settings,
                         discretisation=args.discretisation)
    report = deviation_report(ctrl, model, scenario, u_min, u_max)
    doc = controller_document(ctrl, report, scenario, u_min, u_max)
    write_json(args.out, doc)
    s = report["sampled"]
    line = (f"wrote {args.out}: {sum(len(b['sos']) for b in doc['blocks'].values())} sections; "
            f"sampled vs exact: ITAE {100 * s['itae_rel']:+.3f} %, energy "
            f"{100 * s['energy_rel']:+.3f} %, max |dy| {s['max_abs_dy']:.3g}")
    if "limited" in report:
        lim = report["limited"]
        raw = report["limited_without_anti_windup"]
        line += (f"; with limits: ITAE {lim['itae']:.6g}, energy {lim['energy']:.6g}, "
                 f"saturated {100 * lim['saturated_fraction']:.2g} % of samples "
                 f"(clamp without anti-windup: ITAE {raw['itae']:.6g})")
    print(line, file=sys.stderr)
    return 0


def run(args: argparse.Namespace) -> int:
    try:
        return _run(args)
    except ValueError as e:
        print(f"python -m fosp_utils export: error: {e}", file=sys.stderr)
        return 2
