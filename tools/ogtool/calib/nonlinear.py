"""Nonlinear calibration: the exact forward model fitted by Levenberg-Marquardt.

The readings are whitened with the covariance of (max - iso, min - iso) pairs that share their
iso zero (annex V's G block [[2, 1], [1, 2]] sigma²), so the fit is weighted least squares and the
parameter covariance is (JᵀJ)⁻¹ sigma² with J the whitened Jacobian. Parameters are scaled to
characteristic units (1 mm for lengths, 1 mrad for tilts) for the identifiability report.

A parameter combination is unidentifiable when the indicator noise leaves its 1 sigma above one
characteristic unit (1 mm / 1 mrad), or when the Jacobian is numerically rank deficient along it.
The fit cannot determine such combinations; it holds their non-offset part at the nominal value
(zero), so the offsets absorb what the poses cannot attribute to geometry (docs/calibration.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from ogtool.calib.geometry import (
    DIRECTION_NAMES,
    LENGTH_NAMES,
    OFFSET_NAMES,
    ORIGIN_NAMES,
    PARAM_NAMES,
    ErrorParams,
    FloatArray,
    predict_readings_mm,
)
from ogtool.calib.measurements import Difference, Measurements
from ogtool.errors import CalibrationError

PARAM_SETS: dict[str, tuple[str, ...]] = {
    "offsets": OFFSET_NAMES,
    "offsets+lengths": OFFSET_NAMES + LENGTH_NAMES,
    "offsets+directions": OFFSET_NAMES + DIRECTION_NAMES,
    "all": OFFSET_NAMES + LENGTH_NAMES + DIRECTION_NAMES,
    "all+origins": OFFSET_NAMES + LENGTH_NAMES + DIRECTION_NAMES + ORIGIN_NAMES,
}

# Characteristic size of every parameter (m or rad): the unit of the scaled Jacobian.
CHARACTERISTIC_SIZE = 1e-3

# A combination whose 1 sigma exceeds this many characteristic sizes is unidentifiable; above
# WEAK_SIGMA it is fitted but reported as poorly determined.
UNIDENTIFIABLE_SIGMA = 1.0
WEAK_SIGMA = 0.1
# Relative singular value under which the Jacobian counts as rank deficient whatever the noise.
RANK_RTOL = 1e-9
# Weight of a combination's offsets when the fit holds its non-offset part at zero.
_OFFSET_CONSTRAINT_WEIGHT = 1e-6
# Central-difference step of the Jacobian, in characteristic units (1e-7 m / 1e-7 rad).
_JAC_STEP = 1e-4
# A weight below this is left out of a named combination.
_NAME_WEIGHT_MIN = 0.02

# Whitening of one (max - iso, min - iso) pair: W with W G Wᵀ = I, G = [[2, 1], [1, 2]].
_PAIR_WHITEN = np.linalg.inv(np.linalg.cholesky(np.array([[2.0, 1.0], [1.0, 2.0]])))


@dataclass(frozen=True)
class Combination:
    """A parameter combination the poses cannot separate: weights by name (scaled units)."""

    singular_value: float  # whitened scaled Jacobian, mm per characteristic unit
    sigma_scaled: float  # 1 sigma along the combination, characteristic units
    weights: dict[str, float]

    def describe(self) -> str:
        """The combination as text, e.g. '+1 encoder_offset_m[x] -1.06 leg_length_error_m[x]'."""
        return " ".join(f"{w:+.3g} {n}" for n, w in self.weights.items())


@dataclass(frozen=True)
class Identifiability:
    """Singular values (mm / characteristic unit) of the whitened scaled Jacobian and the rest."""

    singular_values: list[float]
    condition_number: float
    unidentifiable: list[Combination]
    weak: list[Combination]


@dataclass(frozen=True)
class NonlinearFit:
    """The fitted parameters, their 1 sigma, the model of each reading, the identifiability."""

    names: tuple[str, ...]
    params: ErrorParams
    values: dict[str, float]
    sigma: dict[str, float]
    predicted_mm: list[float]
    identifiability: Identifiability
    iterations: int


class _Problem:
    """The whitened residuals of a measurement set as a function of scaled active parameters."""

    def __init__(
        self, meas: Measurements, names: Sequence[str], leg_length_m: float, base: ErrorParams
    ) -> None:
        self.diffs: list[Difference] = meas.differences()
        self.names = tuple(names)
        self.index = np.array([PARAM_NAMES.index(n) for n in self.names])
        self.leg_length_m = leg_length_m
        self.base = base.vector()
        self.measured = np.array([d.value_mm for d in self.diffs])
        self.configs = sorted({(d.axis, d.lateral) for d in self.diffs})

    def params(self, x: FloatArray) -> ErrorParams:
        """Error parameters of scaled active values x (others from the base)."""
        v = self.base.copy()
        v[self.index] = v[self.index] + x * CHARACTERISTIC_SIZE
        return ErrorParams.from_vector(v)

    def predict(self, x: FloatArray) -> FloatArray:
        """Model value (mm) of every difference."""
        model = predict_readings_mm(self.params(x), self.leg_length_m, self.configs)
        return np.array([model[(d.axis, d.lateral, d.pose)] for d in self.diffs])

    def whiten(self, r: FloatArray) -> FloatArray:
        """Whitened residuals: each (max, min) pair times _PAIR_WHITEN."""
        pairs = r.reshape(-1, 2)
        return np.asarray((pairs @ _PAIR_WHITEN.T).reshape(-1))

    def residuals(self, x: FloatArray) -> FloatArray:
        """Whitened model - measured (mm)."""
        return self.whiten(self.predict(x) - self.measured)

    def jacobian(self, x: FloatArray) -> FloatArray:
        """Whitened Jacobian (mm per characteristic unit) by central differences."""
        cols = []
        for k in range(len(x)):
            e = np.zeros_like(x)
            e[k] = _JAC_STEP
            cols.append((self.predict(x + e) - self.predict(x - e)) / (2.0 * _JAC_STEP))
        j = np.column_stack(cols)
        return np.column_stack([self.whiten(j[:, k]) for k in range(j.shape[1])])


def _directions(j: FloatArray, noise_mm: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Singular values and the right singular vectors (columns) of unidentifiable and weak ones."""
    _, s, vt = np.linalg.svd(j, full_matrices=True)
    n = j.shape[1]
    s_full = np.zeros(n)
    s_full[: len(s)] = s
    s_max = float(s_full.max()) if n else 0.0
    with np.errstate(divide="ignore"):
        sigma = noise_mm / s_full
    bad = (s_full <= RANK_RTOL * s_max) | (sigma > UNIDENTIFIABLE_SIGMA)
    weak = ~bad & (sigma > WEAK_SIGMA)
    return s_full, vt[bad].T, vt[weak].T


def _readable_basis(sub: FloatArray) -> FloatArray:
    """A sparse basis (rows) of a subspace (columns of sub): reduced row echelon, largest pivots."""
    rows = sub.T.copy()
    m, n = rows.shape
    pivots: list[int] = []
    for r in range(m):
        free = [c for c in range(n) if c not in pivots]
        part = np.abs(rows[r:, free])
        i, c = np.unravel_index(int(np.argmax(part)), part.shape)
        col = free[int(c)]
        rows[[r, r + int(i)]] = rows[[r + int(i), r]]
        rows[r] /= rows[r, col]
        for k in range(m):
            if k != r:
                rows[k] -= rows[k, col] * rows[r]
        pivots.append(col)
    return rows


def _combinations(
    j: FloatArray, sub: FloatArray, noise_mm: float, names: Sequence[str]
) -> list[Combination]:
    """Named combinations spanning a subspace, each with its own singular value and 1 sigma."""
    out: list[Combination] = []
    if sub.shape[1] == 0:
        return out
    for v in _readable_basis(sub):
        sv = float(np.linalg.norm(j @ v) / np.linalg.norm(v))
        sigma = noise_mm / sv if sv > 0 else float("inf")
        order = sorted(range(len(names)), key=lambda c: -abs(v[c]))
        weights = {names[c]: float(v[c]) for c in order if abs(v[c]) >= _NAME_WEIGHT_MIN}
        out.append(Combination(sv, sigma, weights))
    return out


def _identifiability(
    j: FloatArray, noise_mm: float, names: Sequence[str]
) -> tuple[Identifiability, FloatArray]:
    """The report of a whitened scaled Jacobian and the unidentifiable basis it implies."""
    s, null, weak = _directions(j, noise_mm)
    s_min = float(s.min())
    cond = float(s.max() / s_min) if s_min > 0 else float("inf")
    report = Identifiability(
        singular_values=[float(x) for x in s],
        condition_number=cond,
        unidentifiable=_combinations(j, null, noise_mm, names),
        weak=_combinations(j, weak, noise_mm, names),
    )
    return report, null


def _constrained_basis(null: FloatArray, names: Sequence[str]) -> FloatArray:
    """Orthonormal basis of the scaled steps whose non-offset part is free of null directions."""
    n = len(names)
    if null.shape[1] == 0:
        return np.eye(n)
    w = np.array([_OFFSET_CONSTRAINT_WEIGHT if x in OFFSET_NAMES else 1.0 for x in names])
    c = (null * w[:, None]).T
    basis: FloatArray = scipy.linalg.null_space(c)
    return basis


def fit_nonlinear(
    meas: Measurements,
    param_set: str,
    leg_length_m: float,
    noise_mm: float,
    max_rounds: int = 4,
) -> NonlinearFit:
    """Fit the chosen parameter set to a measurement set; raises CalibrationError on failure."""
    if param_set not in PARAM_SETS:
        raise CalibrationError(
            f"unknown parameter set {param_set!r} (expected {', '.join(PARAM_SETS)})"
        )
    if not noise_mm > 0:
        raise CalibrationError(f"indicator noise must be positive, got {noise_mm} mm")
    names = PARAM_SETS[param_set]

    # Offsets first: well conditioned, and a good start for the larger sets.
    start = _solve(
        _Problem(meas, OFFSET_NAMES, leg_length_m, ErrorParams()), np.eye(3), np.zeros(3)
    )
    prob = _Problem(meas, names, leg_length_m, ErrorParams())
    x = np.zeros(len(names))
    x[:3] = start[0]
    iterations = start[1]
    dims: int | None = None
    for _ in range(max_rounds):
        _, null = _identifiability(prob.jacobian(x), noise_mm, names)
        if dims == null.shape[1]:
            break
        dims = null.shape[1]
        x, it = _solve(prob, _constrained_basis(null, names), x)
        iterations += it
    j = prob.jacobian(x)
    report, null = _identifiability(j, noise_mm, names)
    basis = _constrained_basis(null, names)
    jb = j @ basis
    cov_scaled = basis @ np.linalg.pinv(jb.T @ jb) @ basis.T * noise_mm**2
    sigma = np.sqrt(np.clip(np.diag(cov_scaled), 0.0, None)) * CHARACTERISTIC_SIZE
    params = prob.params(x)
    full = params.vector()
    return NonlinearFit(
        names=names,
        params=params,
        values={n: float(full[PARAM_NAMES.index(n)]) for n in names},
        sigma={n: float(s) for n, s in zip(names, sigma)},
        predicted_mm=[float(v) for v in prob.predict(x)],
        identifiability=report,
        iterations=iterations,
    )


def _solve(prob: _Problem, basis: FloatArray, x0: FloatArray) -> tuple[FloatArray, int]:
    """Levenberg-Marquardt over x = x0 + basis z; returns x and the function evaluations."""

    def fun(z: FloatArray) -> FloatArray:
        return prob.residuals(x0 + basis @ z)

    def jac(z: FloatArray) -> FloatArray:
        return np.asarray(prob.jacobian(x0 + basis @ z) @ basis)

    z0 = np.zeros(basis.shape[1])
    try:
        sol = scipy.optimize.least_squares(
            fun, z0, jac=jac, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=400
        )
    except CalibrationError as e:
        raise CalibrationError(f"nonlinear fit failed: {e}") from e
    if sol.status <= 0:
        raise CalibrationError(f"nonlinear fit did not converge: {sol.message}")
    return x0 + basis @ sol.x, int(sol.nfev)
