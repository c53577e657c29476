"""Annex V's linear calibration systems (thesis §7.2), reproduced as the Matlab code builds them.

Annex V's convention differs from the physics (docs/calibration.md): its rows put b on the
moving axis' offset and c on the lateral one (``X_y`` against ``[b c 0]``), while the exact model
linearises to ``reading = c Δρ_axis + b Δρ_lateral``. thesis6/thesis12 keep annex V's rows so
that its published numbers are reproduced; ``physics_rows`` gives the derived ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ogtool.calib.geometry import (
    CONFIGURATIONS,
    POSE_MAX_M,
    POSE_MIN_M,
    FloatArray,
    LinearCoefficients,
)
from ogtool.calib.measurements import Measurements

# Annex V's 12-equation order: (axis, lateral, pose) of each row of its J12, paired with G.
ANNEX_V_ROWS12: tuple[tuple[int, int, str], ...] = (
    (0, 1, "max"),
    (1, 0, "max"),
    (0, 1, "min"),
    (1, 0, "min"),
    (0, 2, "max"),
    (2, 0, "max"),
    (0, 2, "min"),
    (2, 0, "min"),
    (1, 2, "max"),
    (2, 1, "max"),
    (1, 2, "min"),
    (2, 1, "min"),
)

# Annex V's data (mm, max - min entered as sums of the two dial readings), E = [X_y, Y_x, Y_z,
# Z_y, X_z, Z_x]: experiment 1 (before adjustment) and 2 (after mechanical adjustment).
ANNEX_V_E1_MM = (2.10 + 1.48, 0.8 + 1.09, 1.56 + 2.11, 1.02 + 1.58, 1.13 + 1.14, 1.35 + 1.82)
ANNEX_V_E2_MM = (-(0.28 + 0.56), -(0.12 + 0.64), 0.10 + 0.04, 0.24, 0.13 + 0.45, 0.8 + 0.42)

# Annex V's leg length and pose distances (mm) and its increment (mm).
ANNEX_V_L_MM = 775.0
ANNEX_V_R_MAX_MM = 150.0
ANNEX_V_R_MIN_MM = 270.0
ANNEX_V_INC_MM = 1.041666666666667e-003


def _rows(pairs: list[tuple[float, float]], configs: tuple[tuple[int, int], ...]) -> FloatArray:
    """Rows with (first, second) coefficients on (Δρ_axis, Δρ_lateral) of each configuration."""
    m = np.zeros((len(configs), 3), dtype=np.float64)
    for k, ((axis, lateral), (on_axis, on_lateral)) in enumerate(zip(configs, pairs)):
        m[k, axis] = on_axis
        m[k, lateral] = on_lateral
    return m


def annex_v_j6(co: LinearCoefficients) -> FloatArray:
    """Annex V's J6 = [b c 0; c b 0; 0 b c; 0 c b; b 0 c; c 0 b] against E (CONFIGURATIONS)."""
    return _rows([(co.b, co.c)] * 6, CONFIGURATIONS)


def annex_v_j12(co: LinearCoefficients) -> FloatArray:
    """Annex V's J12 (its code, rows in ANNEX_V_ROWS12 order): b1/b2 on the axis, c1/c2 lateral."""
    pairs = [(co.b1, co.c1) if pose == "max" else (co.b2, co.c2) for _, _, pose in ANNEX_V_ROWS12]
    return _rows(pairs, tuple((a, b) for a, b, _ in ANNEX_V_ROWS12))


def annex_v_g12() -> FloatArray:
    """Annex V's G: covariance (in sigma²) of (max - iso, min - iso) sharing the iso zero."""
    g = 2.0 * np.eye(12)
    for k in range(0, 12, 4):
        for a, b in ((k, k + 2), (k + 1, k + 3)):
            g[a, b] = g[b, a] = 1.0
    return g


def physics_rows6(co: LinearCoefficients) -> FloatArray:
    """The derived max - min rows: c on the moving axis' offset, b on the lateral one."""
    return _rows([(co.c, co.b)] * 6, CONFIGURATIONS)


def physics_rows12(co: LinearCoefficients) -> FloatArray:
    """The derived per-pose rows in ANNEX_V_ROWS12 order: c1/c2 on the axis, b1/b2 lateral."""
    pairs = [(co.c1, co.b1) if pose == "max" else (co.c2, co.b2) for _, _, pose in ANNEX_V_ROWS12]
    return _rows(pairs, tuple((a, b) for a, b, _ in ANNEX_V_ROWS12))


def noise_factor(j: FloatArray, g: FloatArray) -> float:
    """Annex V's f = sqrt(tr(M)/3), M = (JᵀJ)⁻¹ JᵀGJ (JᵀJ)⁻¹: offset sigma per reading sigma."""
    a = np.linalg.pinv(j)
    m = a @ g @ a.T
    return float(np.sqrt(np.trace(m) / 3.0))


@dataclass(frozen=True)
class LinearSolution:
    """Offsets (mm) of a linear system, their covariance (mm²) and annex V's noise factor."""

    offsets_mm: FloatArray
    covariance_mm2: FloatArray
    noise_factor: float
    rows12: FloatArray  # per-pose rows (ANNEX_V_ROWS12 order) used to predict each reading


def solve_linear6(
    e_mm: FloatArray, j6: FloatArray, rows12: FloatArray, noise_mm: float, repeats: FloatArray
) -> LinearSolution:
    """Least squares of the 6 max - min equations (annex V: pinv(J6) E)."""
    a = np.linalg.pinv(j6)
    g = np.diag(2.0 / repeats)
    cov = a @ g @ a.T * noise_mm**2
    return LinearSolution(a @ e_mm, cov, noise_factor(j6, 2.0 * np.eye(6)), rows12)


def solve_linear12(
    y_mm: FloatArray, j12: FloatArray, noise_mm: float, repeats12: FloatArray
) -> LinearSolution:
    """Least squares of the 12 per-pose equations, covariance with annex V's G."""
    a = np.linalg.pinv(j12)
    g = annex_v_g12()
    # Averaging n repeats of a configuration divides its rows' covariance by n.
    scale = 1.0 / np.sqrt(repeats12)
    cov = a @ (g * np.outer(scale, scale)) @ a.T * noise_mm**2
    return LinearSolution(a @ y_mm, cov, noise_factor(j12, g), j12)


def annex_v_offsets_inc(e_mm: tuple[float, ...], inc_mm: float = ANNEX_V_INC_MM) -> FloatArray:
    """What annex V's code prints: pinv(J6) E / inc with its L = 775 mm, r = 150 / 270 mm."""
    co = LinearCoefficients.of(ANNEX_V_L_MM, ANNEX_V_R_MAX_MM, ANNEX_V_R_MIN_MM)
    return np.asarray(np.linalg.pinv(annex_v_j6(co)) @ np.asarray(e_mm) / inc_mm)


def _repeat_counts(meas: Measurements, configs: list[tuple[int, int]]) -> FloatArray:
    return np.array([len(meas.repeats(a, b)) for a, b in configs], dtype=np.float64)


def thesis6(
    meas: Measurements, leg_length_m: float, noise_mm: float, physics: bool = False
) -> LinearSolution:
    """Annex V's 6-equation solve of a measurement set (physics=True: the derived rows)."""
    co = LinearCoefficients.of(leg_length_m, POSE_MAX_M, POSE_MIN_M)
    e = np.array(
        [
            meas.mean_difference_mm(a, b, "max") - meas.mean_difference_mm(a, b, "min")
            for a, b in CONFIGURATIONS
        ]
    )
    j6 = physics_rows6(co) if physics else annex_v_j6(co)
    rows12 = physics_rows12(co) if physics else annex_v_j12(co)
    return solve_linear6(e, j6, rows12, noise_mm, _repeat_counts(meas, list(CONFIGURATIONS)))


def thesis12(
    meas: Measurements, leg_length_m: float, noise_mm: float, physics: bool = False
) -> LinearSolution:
    """Annex V's 12-equation system solved by least squares (physics=True: the derived rows)."""
    co = LinearCoefficients.of(leg_length_m, POSE_MAX_M, POSE_MIN_M)
    y = np.array([meas.mean_difference_mm(a, b, pose) for a, b, pose in ANNEX_V_ROWS12])
    j12 = physics_rows12(co) if physics else annex_v_j12(co)
    reps = _repeat_counts(meas, [(a, b) for a, b, _ in ANNEX_V_ROWS12])
    return solve_linear12(y, j12, noise_mm, reps)
