"""Exact geometry of the true Orthoglide and the dial-indicator readings of the §7 procedure.

Conventions are those of the plant (sim_plant/plant_model.hpp, config/plant.ini [errors]) so that
a fitted parameter can be compared with a plant config's hidden value:

- carriage i sits at ``c_i = o_i + q_i d_i``, ``o_i`` = ``axis_origin_error_<i>_m`` (nominal 0),
  ``d_i`` the unit axis direction tilted by ``axis_direction_error_<i>_rad = (a, b)``:
  ``d_i[i] = cos b cos a``, ``d_i[i+1] = cos b sin a``, ``d_i[i+2] = sin b`` (indices cyclic);
- leg i joins ``c_i`` to the platform point ``p``: ``|p - c_i| = L + leg_length_error_m[i]``;
- ``encoder_offset_m`` = true joint - the joint the controller believes, so a commanded pose
  ``p_c`` puts the true joints at ``mgi_nominal(p_c) + encoder_offset_m``;
- working branch: det U < 0 (rows u_i = p - c_i), the platform on the origin side.

The controller's nominal model is firmware/kinematics: ``q_i = p_i + sqrt(L² - p_j² - p_k²)``,
isotropic pose ``p = 0``, ``q = (L, L, L)``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ogtool.errors import CalibrationError

FloatArray = npt.NDArray[np.float64]

AXES = ("x", "y", "z")
POSES = ("min", "iso", "max")

# Calibration poses along the moving axis from the isotropic pose (annex V: r_max, r_min), m.
POSE_MAX_M = 0.150
POSE_MIN_M = 0.270

# The six (axis, lateral) configurations in annex V's data order E = [X_y, Y_x, Y_z, Z_y, X_z, Z_x].
CONFIGURATIONS: tuple[tuple[int, int], ...] = ((0, 1), (1, 0), (1, 2), (2, 1), (0, 2), (2, 0))

# Newton on the leg constraints stops when the step is below this (m).
_FK_TOL_M = 1e-15
_FK_MAX_ITERATIONS = 50

# Flat parameter vector: names in the plant's key spelling, [x]/[y]/[z] a component of a
# 3-vector, [0]/[1] the tilt toward the next axis / toward the one after.
OFFSET_NAMES = tuple(f"encoder_offset_m[{a}]" for a in AXES)
LENGTH_NAMES = tuple(f"leg_length_error_m[{a}]" for a in AXES)
DIRECTION_NAMES = tuple(f"axis_direction_error_{a}_rad[{k}]" for a in AXES for k in (0, 1))
ORIGIN_NAMES = tuple(f"axis_origin_error_{a}_m[{c}]" for a in AXES for c in AXES)
PARAM_NAMES: tuple[str, ...] = OFFSET_NAMES + LENGTH_NAMES + DIRECTION_NAMES + ORIGIN_NAMES


def config_label(axis: int, lateral: int) -> str:
    """Annex V's name of a configuration, e.g. X_y = moving axis x read along y."""
    return f"{AXES[axis].upper()}_{AXES[lateral]}"


def _zeros(*shape: int) -> FloatArray:
    return np.zeros(shape, dtype=np.float64)


@dataclass(frozen=True)
class ErrorParams:
    """The error parameters of the true machine against the nominal one (plant [errors])."""

    encoder_offset_m: FloatArray = field(default_factory=lambda: _zeros(3))
    leg_length_error_m: FloatArray = field(default_factory=lambda: _zeros(3))
    # row i: the tilts (toward axis i+1, toward axis i+2) of axis i, rad
    axis_direction_error_rad: FloatArray = field(default_factory=lambda: _zeros(3, 2))
    # row i: origin of axis i (the point where q_i = 0) in the base frame, m
    axis_origin_error_m: FloatArray = field(default_factory=lambda: _zeros(3, 3))

    def vector(self) -> FloatArray:
        """The flat parameter vector in PARAM_NAMES order."""
        return np.concatenate(
            [
                np.asarray(self.encoder_offset_m, dtype=np.float64).reshape(3),
                np.asarray(self.leg_length_error_m, dtype=np.float64).reshape(3),
                np.asarray(self.axis_direction_error_rad, dtype=np.float64).reshape(6),
                np.asarray(self.axis_origin_error_m, dtype=np.float64).reshape(9),
            ]
        )

    @staticmethod
    def from_vector(v: Sequence[float] | FloatArray) -> ErrorParams:
        """The parameters of a flat vector in PARAM_NAMES order."""
        a = np.asarray(v, dtype=np.float64)
        if a.shape != (len(PARAM_NAMES),):
            raise ValueError(f"expected {len(PARAM_NAMES)} parameters, got shape {a.shape}")
        return ErrorParams(
            encoder_offset_m=a[0:3].copy(),
            leg_length_error_m=a[3:6].copy(),
            axis_direction_error_rad=a[6:12].reshape(3, 2).copy(),
            axis_origin_error_m=a[12:21].reshape(3, 3).copy(),
        )

    @staticmethod
    def from_names(values: dict[str, float]) -> ErrorParams:
        """The parameters given by name (PARAM_NAMES), every other one zero."""
        v = _zeros(len(PARAM_NAMES))
        for name, value in values.items():
            if name not in PARAM_NAMES:
                raise ValueError(f"unknown error parameter {name!r}")
            v[PARAM_NAMES.index(name)] = value
        return ErrorParams.from_vector(v)


def axis_direction(tilt_rad: Sequence[float] | FloatArray, axis: int) -> FloatArray:
    """Unit direction of an axis tilted by (a, b), as sim_plant/plant_params.cpp builds it."""
    a, b = float(tilt_rad[0]), float(tilt_rad[1])
    d = _zeros(3)
    d[axis] = math.cos(b) * math.cos(a)
    d[(axis + 1) % 3] = math.cos(b) * math.sin(a)
    d[(axis + 2) % 3] = math.sin(b)
    return d


def nominal_mgi(p_m: FloatArray, leg_length_m: float) -> FloatArray:
    """The controller's joint positions for pose p (firmware/kinematics og_kin_mgi)."""
    q = _zeros(3)
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        r = leg_length_m**2 - p_m[j] ** 2 - p_m[k] ** 2
        if r < 0:
            raise CalibrationError(f"pose {p_m.tolist()} m is out of reach of the nominal model")
        q[i] = p_m[i] + math.sqrt(r)
    return q


@dataclass(frozen=True)
class TrueGeometry:
    """Origins, directions and leg lengths of the true machine."""

    origin_m: FloatArray  # row i: o_i
    direction: FloatArray  # row i: d_i (unit)
    leg_length_m: FloatArray  # L_i

    @staticmethod
    def of(params: ErrorParams, leg_length_m: float) -> TrueGeometry:
        """The true geometry of a nominal leg length and its error parameters."""
        tilt = np.asarray(params.axis_direction_error_rad, dtype=np.float64).reshape(3, 2)
        d = np.vstack([axis_direction(tilt[i], i) for i in range(3)])
        lengths = leg_length_m + np.asarray(params.leg_length_error_m, dtype=np.float64)
        if not np.all(lengths > 0):
            raise CalibrationError(f"non-positive leg length {lengths.tolist()} m")
        origin = np.asarray(params.axis_origin_error_m, dtype=np.float64).reshape(3, 3).copy()
        return TrueGeometry(origin_m=origin, direction=d, leg_length_m=lengths)

    def carriages_m(self, q_m: FloatArray) -> FloatArray:
        """Row i: carriage joint centre c_i = o_i + q_i d_i."""
        return self.origin_m + q_m[:, None] * self.direction

    def fk(self, q_m: FloatArray, p_start_m: FloatArray) -> FloatArray:
        """True platform point at true joints q (Newton on |p - c_i|² = L_i², det U < 0)."""
        c = self.carriages_m(q_m)
        l2 = self.leg_length_m**2
        p = np.array(p_start_m, dtype=np.float64)
        for _ in range(_FK_MAX_ITERATIONS):
            u = p[None, :] - c
            f = np.einsum("ij,ij->i", u, u) - l2
            try:
                dp = np.linalg.solve(2.0 * u, -f)
            except np.linalg.LinAlgError:
                raise CalibrationError(f"singular legs at joints {q_m.tolist()} m") from None
            p = p + dp
            if float(np.max(np.abs(dp))) <= _FK_TOL_M:
                break
        else:
            raise CalibrationError(f"forward model did not converge at joints {q_m.tolist()} m")
        if not np.linalg.det(p[None, :] - c) < 0:
            raise CalibrationError(f"wrong assembly branch at joints {q_m.tolist()} m")
        return p


def commanded_pose_m(axis: int, pose: str) -> FloatArray:
    """Commanded Cartesian pose of a calibration pose of the moving axis (iso, max, min)."""
    p = _zeros(3)
    if pose == "max":
        p[axis] = POSE_MAX_M
    elif pose == "min":
        p[axis] = -POSE_MIN_M
    elif pose != "iso":
        raise ValueError(f"unknown pose {pose!r}")
    return p


@dataclass(frozen=True)
class LegState:
    """The true carriages and platform point at one commanded pose."""

    carriages_m: FloatArray  # row i: c_i
    platform_m: FloatArray  # p


def leg_state(
    geometry: TrueGeometry, params: ErrorParams, leg_length_m: float, p_cmd_m: FloatArray
) -> LegState:
    """Where the machine really goes when the controller commands pose p_cmd."""
    q_true = nominal_mgi(p_cmd_m, leg_length_m) + np.asarray(
        params.encoder_offset_m, dtype=np.float64
    )
    p = geometry.fk(q_true, p_cmd_m)
    return LegState(carriages_m=geometry.carriages_m(q_true), platform_m=p)


def _line_lateral_m(state: LegState, axis: int, lateral: int, at_m: float) -> float:
    """e_lateral coordinate of leg `axis`'s line where its e_axis coordinate is `at_m`."""
    c = state.carriages_m[axis]
    p = state.platform_m
    t = (at_m - c[axis]) / (p[axis] - c[axis])
    return float(c[lateral] + t * (p[lateral] - c[lateral]))


def predict_readings_mm(
    params: ErrorParams,
    leg_length_m: float,
    configurations: Iterable[tuple[int, int]] = CONFIGURATIONS,
) -> dict[tuple[int, int, str], float]:
    """Indicator readings (mm, zero at iso) at max and min of each (axis, lateral) configuration.

    The indicator is fixed at the midpoint M of leg `axis` at the iso pose the machine really
    reached and probes along +e_lateral; it reads the e_lateral coordinate of the leg's line at
    the point whose e_axis coordinate equals M's.
    """
    geometry = TrueGeometry.of(params, leg_length_m)
    cache: dict[tuple[int, str], LegState] = {}

    def state(axis: int, pose: str) -> LegState:
        key = (-1 if pose == "iso" else axis, pose)
        if key not in cache:
            cache[key] = leg_state(geometry, params, leg_length_m, commanded_pose_m(axis, pose))
        return cache[key]

    out: dict[tuple[int, int, str], float] = {}
    for axis, lateral in configurations:
        iso = state(axis, "iso")
        mid = 0.5 * (iso.carriages_m[axis] + iso.platform_m)
        zero_m = _line_lateral_m(iso, axis, lateral, float(mid[axis]))
        for pose in ("max", "min"):
            y_m = _line_lateral_m(state(axis, pose), axis, lateral, float(mid[axis]))
            out[(axis, lateral, pose)] = (y_m - zero_m) * 1e3
    return out


@dataclass(frozen=True)
class LinearCoefficients:
    """DESIGN §7 / annex V coefficients: reading(max) = c1 Δρ_i + b1 Δρ_j, (min) = c2, b2."""

    b1: float
    c1: float
    b2: float
    c2: float

    @property
    def b(self) -> float:
        """Coefficient of max - min on the lateral offset (annex V: b = S1 + S2)."""
        return self.b1 - self.b2

    @property
    def c(self) -> float:
        """Coefficient of max - min on the moving-axis offset (annex V's c)."""
        return self.c1 - self.c2

    @staticmethod
    def of(
        leg_length: float, pose_max: float = POSE_MAX_M, pose_min: float = POSE_MIN_M
    ) -> LinearCoefficients:
        """Coefficients for a leg length and pose distances (any one length unit)."""
        s1 = pose_max / leg_length
        s2 = pose_min / leg_length
        t1 = math.tan(math.asin(s1))
        t2 = math.tan(math.asin(s2))
        return LinearCoefficients(b1=s1, c1=(0.5 + s1) * t1, b2=-s2, c2=-(0.5 - s2) * t2)
