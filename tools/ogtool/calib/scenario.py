"""The calibration figures of docs/calibration.md: ``python -m ogtool.calib.scenario``.

Synthetic machines (offsets of a few mm; then also 1 mrad axis tilts), readings from the exact
forward model with the plant indicator's behaviour (Gaussian noise sigma, 10 µm resolution), two
repeats; each method's recovered-offset error, for one draw and as the RMS over many draws.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence

import numpy as np

from ogtool.calib.calibrate import calibrate_measurements
from ogtool.calib.config import DEFAULT_LEG_LENGTH_M
from ogtool.calib.geometry import ErrorParams, FloatArray
from ogtool.calib.measurements import Measurements
from ogtool.calib.synth import synthesize
from ogtool.calib.thesis import thesis6

OFFSETS_M = np.array([2.5e-3, -1.5e-3, 3.5e-3])
# 1 mrad on every tilt, signs mixed, with a net rotation and a net mean (x: toward y, toward z;
# y: toward z, toward x; z: toward x, toward y).
TILTS_RAD = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0]]) * 1e-3

Solver = Callable[[Measurements], FloatArray]


def _method(method: str, param_set: str, noise_mm: float) -> Solver:
    def solve(meas: Measurements) -> FloatArray:
        r = calibrate_measurements(meas, method, param_set, noise_mm)
        return np.asarray(r.offsets_m)

    return solve


def _physics6(noise_mm: float) -> Solver:
    def solve(meas: Measurements) -> FloatArray:
        return np.asarray(
            thesis6(meas, DEFAULT_LEG_LENGTH_M, noise_mm, physics=True).offsets_mm * 1e-3
        )

    return solve


def _solvers(noise_mm: float, extended: bool) -> list[tuple[str, Solver]]:
    out = [
        ("thesis6 (annex V rows)", _method("thesis6", "offsets", noise_mm)),
        ("thesis12 (annex V rows)", _method("thesis12", "offsets", noise_mm)),
        ("linear 6, derived rows (c on axis, b on lateral)", _physics6(noise_mm)),
        ("nonlinear --params offsets", _method("nonlinear", "offsets", noise_mm)),
    ]
    if extended:
        out += [
            (
                "nonlinear --params offsets+directions",
                _method("nonlinear", "offsets+directions", noise_mm),
            ),
            ("nonlinear --params all", _method("nonlinear", "all", noise_mm)),
        ]
    return out


def run(
    truth: ErrorParams,
    solvers: Sequence[tuple[str, Solver]],
    noise_mm: float,
    repeats: int,
    trials: int,
    seed: int,
) -> list[tuple[str, FloatArray, FloatArray, float]]:
    """Per solver: noiseless bias, first-draw error (µm, x y z) and RMS error (µm) over trials."""
    clean = synthesize(truth, noise_mm=0.0, repeats=repeats)
    bias = [(solve(clean) - truth.encoder_offset_m) * 1e6 for _, solve in solvers]
    sq = np.zeros(len(solvers))
    first: list[FloatArray] = []
    for t in range(trials):
        meas = synthesize(
            truth, noise_mm=noise_mm, repeats=repeats, seed=seed + t, resolution_mm=0.01
        )
        for k, (_, solve) in enumerate(solvers):
            err_um = (solve(meas) - truth.encoder_offset_m) * 1e6
            if t == 0:
                first.append(err_um)
            sq[k] += float(np.mean(err_um**2))
    return [
        (name, bias[k], first[k], math.sqrt(sq[k] / trials)) for k, (name, _) in enumerate(solvers)
    ]


def _xyz(v: FloatArray) -> str:
    return ", ".join(f"{x:+.0f}" for x in v)


def _table(title: str, rows: list[tuple[str, FloatArray, FloatArray, float]], trials: int) -> str:
    out = [
        f"### {title}",
        "",
        "| method | noiseless bias x, y, z (µm) | error x, y, z (µm), draw 1 "
        f"| RMS error (µm), {trials} draws |",
        "|---|---|---|---|",
    ]
    for name, bias, err, rms in rows:
        out.append(f"| {name} | {_xyz(bias)} | {_xyz(err)} | {rms:.0f} |")
    return "\n".join(out)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the two scenario tables (markdown)."""
    ap = argparse.ArgumentParser(prog="python -m ogtool.calib.scenario", description=__doc__)
    ap.add_argument("--trials", type=int, default=100, help="noise draws (default 100)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the first draw (default 1)")
    ap.add_argument("--noise-mm", type=float, default=0.01, help="indicator sigma (default 0.01)")
    ap.add_argument("--repeats", type=int, default=2, help="repeats (default 2)")
    a = ap.parse_args(argv)
    offsets = ErrorParams(encoder_offset_m=OFFSETS_M)
    tilted = ErrorParams(encoder_offset_m=OFFSETS_M, axis_direction_error_rad=TILTS_RAD)
    head = (
        f"offsets {', '.join(f'{v * 1e3:+.1f}' for v in OFFSETS_M)} mm; indicator sigma "
        f"{a.noise_mm * 1e3:.0f} µm, 10 µm resolution; {a.repeats} repeats"
    )
    print(
        _table(
            f"Offsets only ({head})",
            run(offsets, _solvers(a.noise_mm, False), a.noise_mm, a.repeats, a.trials, a.seed),
            a.trials,
        )
    )
    print()
    tilt_text = ", ".join(f"{v * 1e3:+.0f}" for v in TILTS_RAD.reshape(-1))
    print(
        _table(
            f"Offsets and axis tilts ({head}; tilts x0 x1 y0 y1 z0 z1 = {tilt_text} mrad)",
            run(tilted, _solvers(a.noise_mm, True), a.noise_mm, a.repeats, a.trials, a.seed),
            a.trials,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
