"""Synthetic measurement sets from the exact forward model, for tests and what-if studies.

Each (configuration, repeat) gets an iso, a max and a min reading; the indicator shows the
model reading plus its zero (``indicator_zero_mm``, what the dial showed at iso before noise)
plus independent Gaussian noise of sigma ``noise_mm``, optionally rounded to ``resolution_mm``
(10 µm for the thesis' dial indicator).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ogtool.calib.geometry import CONFIGURATIONS, ErrorParams, predict_readings_mm
from ogtool.calib.measurements import Measurements, Reading, format_csv

DEFAULT_LEG_LENGTH_M = 0.775


def synthesize(
    truth: ErrorParams,
    leg_length_m: float = DEFAULT_LEG_LENGTH_M,
    noise_mm: float = 0.0,
    repeats: int = 2,
    seed: int = 0,
    resolution_mm: float | None = None,
    indicator_zero_mm: float = 0.0,
) -> Measurements:
    """A validated-shape measurement set of the true machine `truth` (rows in file order)."""
    if repeats < 1:
        raise ValueError("repeats must be >= 1")
    rng = np.random.default_rng(seed)
    model = predict_readings_mm(truth, leg_length_m)
    rows: list[Reading] = []
    line = 2
    for axis, lateral in CONFIGURATIONS:
        for rep in range(1, repeats + 1):
            for pose in ("iso", "max", "min"):
                value = indicator_zero_mm + (0.0 if pose == "iso" else model[(axis, lateral, pose)])
                if noise_mm > 0:
                    value += float(rng.normal(0.0, noise_mm))
                if resolution_mm is not None:
                    value = round(value / resolution_mm) * resolution_mm
                rows.append(Reading(axis, lateral, pose, value, rep, line))
                line += 1
    return Measurements(source="<synthetic>", readings=tuple(rows))


def write_synthetic_csv(path: Path, meas: Measurements) -> None:
    """Write a measurement set as a DESIGN §7 CSV file."""
    path.write_text(format_csv(meas.readings))
