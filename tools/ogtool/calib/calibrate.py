"""``ogtool calibrate``: solve a measurement file by one method and write RESULT.json atomically."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ogtool.calib.config import CalibConfig, read_config
from ogtool.calib.geometry import AXES, OFFSET_NAMES
from ogtool.calib.measurements import Measurements, read_measurements
from ogtool.calib.nonlinear import PARAM_SETS, Combination, fit_nonlinear
from ogtool.calib.thesis import ANNEX_V_ROWS12, LinearSolution, thesis6, thesis12
from ogtool.errors import CalibrationError
from ogtool.files import write_text_atomic

METHODS = ("thesis6", "thesis12", "nonlinear")
DEFAULT_NOISE_MM = 0.01

# A result beyond these is refused, not written: a fit that ran away on inconsistent readings.
# 50 mm is also what `ogtool offsets write` accepts.
OFFSET_LIMIT_M = 0.05
LENGTH_LIMIT_M = 0.05
TILT_LIMIT_RAD = 0.1
ORIGIN_LIMIT_M = 0.05

# Residuals (reading - iso zero, sigma sqrt(2) times the indicator's) above this many times
# sqrt(2) x noise in RMS mean the model does not explain the readings.
RESIDUAL_WARN_FACTOR = 3.0


@dataclass(frozen=True)
class Residual:
    """Model - measured of one max or min reading (both relative to the iso zero), mm."""

    axis: int
    lateral: int
    pose: str
    repeat: int
    line: int
    measured_mm: float
    predicted_mm: float

    @property
    def residual_mm(self) -> float:
        """Predicted minus measured, mm."""
        return self.predicted_mm - self.measured_mm


@dataclass(frozen=True)
class CalibrationResult:
    """Everything RESULT.json holds."""

    method: str
    param_set: str
    source: str
    config: CalibConfig
    noise_mm: float
    offsets_m: list[float]
    sigma_m: list[float]
    params: dict[str, float]
    params_sigma: dict[str, float]
    residuals: list[Residual]
    noise_factor: float | None = None
    identifiability: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def offsets_inc(self) -> list[int]:
        """Offsets in encoder increments, rounded to the nearest (0x607C is an INT32)."""
        per_m = self.config.encoder_inc_per_mm * 1e3
        return [round(v * per_m) for v in self.offsets_m]

    @property
    def rms_residual_mm(self) -> float:
        """Root mean square of the residuals, mm."""
        r = [x.residual_mm for x in self.residuals]
        return math.sqrt(sum(v * v for v in r) / len(r))

    @property
    def max_residual_mm(self) -> float:
        """Largest absolute residual, mm."""
        return max(abs(x.residual_mm) for x in self.residuals)

    @property
    def residuals_explained(self) -> bool:
        """Whether the residual RMS is within RESIDUAL_WARN_FACTOR of the expected noise."""
        return self.rms_residual_mm <= RESIDUAL_WARN_FACTOR * math.sqrt(2.0) * self.noise_mm

    def to_json(self) -> dict[str, Any]:
        """The RESULT.json document."""
        per_m = self.config.encoder_inc_per_mm * 1e3
        doc: dict[str, Any] = {
            "method": self.method,
            "params_set": self.param_set,
            "source": self.source,
            "config": self.config.source,
            "leg_length_m": self.config.leg_length_m,
            "encoder_inc_per_mm": self.config.encoder_inc_per_mm,
            "noise_mm": self.noise_mm,
            "offsets_m": self.offsets_m,
            "offsets_inc": self.offsets_inc,
            "sigma_m": self.sigma_m,
            "sigma_inc": [s * per_m for s in self.sigma_m],
            "params": self.params,
            "params_sigma": self.params_sigma,
            "rms_residual_mm": self.rms_residual_mm,
            "max_residual_mm": self.max_residual_mm,
            "residuals_explained_by_noise": self.residuals_explained,
            "residuals_mm": [
                {
                    "axis": AXES[r.axis],
                    "lateral": AXES[r.lateral],
                    "pose": r.pose,
                    "repeat": r.repeat,
                    "line": r.line,
                    "measured_mm": r.measured_mm,
                    "predicted_mm": r.predicted_mm,
                    "residual_mm": r.residual_mm,
                }
                for r in self.residuals
            ],
        }
        if self.noise_factor is not None:
            doc["noise_factor"] = self.noise_factor
        if self.identifiability is not None:
            doc["identifiability"] = self.identifiability
        doc.update(self.extra)
        return doc


def _linear_result(
    method: str, meas: Measurements, cfg: CalibConfig, noise_mm: float, sol: LinearSolution
) -> CalibrationResult:
    """A thesis method's result; its residuals use annex V's per-pose rows (J12)."""
    row_of = {key: k for k, key in enumerate(ANNEX_V_ROWS12)}
    residuals = [
        Residual(
            d.axis,
            d.lateral,
            d.pose,
            d.repeat,
            d.line,
            d.value_mm,
            float(sol.rows12[row_of[(d.axis, d.lateral, d.pose)]] @ sol.offsets_mm),
        )
        for d in meas.differences()
    ]
    offsets = [float(v) * 1e-3 for v in sol.offsets_mm]
    sigma = [float(math.sqrt(sol.covariance_mm2[i, i])) * 1e-3 for i in range(3)]
    return CalibrationResult(
        method=method,
        param_set="offsets",
        source=meas.source,
        config=cfg,
        noise_mm=noise_mm,
        offsets_m=offsets,
        sigma_m=sigma,
        params=dict(zip(OFFSET_NAMES, offsets)),
        params_sigma=dict(zip(OFFSET_NAMES, sigma)),
        residuals=residuals,
        noise_factor=sol.noise_factor,
    )


def _combo_json(c: Combination) -> dict[str, Any]:
    return {
        "combination": c.weights,
        "text": c.describe(),
        "singular_value": c.singular_value,
        "sigma_scaled": c.sigma_scaled,
    }


def _finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _check_plausible(result: CalibrationResult) -> CalibrationResult:
    """Refuse a result with a parameter beyond its limit (names it); returns the result."""
    for name, value in result.params.items():
        if name.startswith("encoder_offset_m"):
            limit, unit = OFFSET_LIMIT_M, "m"
        elif name.startswith("leg_length_error_m"):
            limit, unit = LENGTH_LIMIT_M, "m"
        elif "_rad[" in name:
            limit, unit = TILT_LIMIT_RAD, "rad"
        else:
            limit, unit = ORIGIN_LIMIT_M, "m"
        if not (math.isfinite(value) and abs(value) <= limit):
            raise CalibrationError(
                f"{result.source}: {result.method} gives {name} = {value:.6g} {unit}, beyond "
                f"{limit:g} {unit}: the readings are inconsistent with the model (rms residual "
                f"{result.rms_residual_mm:.3f} mm); nothing written"
            )
    return result


def _with_home(result: CalibrationResult, meas: Measurements) -> CalibrationResult:
    """Carry the drives' home offsets at measurement time into RESULT.json (home_offset_inc):
    ogtool offsets write adds the offsets to them, so writing the same result twice is harmless."""
    if meas.home_offset_inc is not None:
        result.extra["home_offset_inc"] = list(meas.home_offset_inc)
    return result


def calibrate_measurements(
    meas: Measurements,
    method: str,
    param_set: str = "offsets",
    noise_mm: float = DEFAULT_NOISE_MM,
    config: CalibConfig | None = None,
) -> CalibrationResult:
    """Solve a validated measurement set by one method."""
    cfg = config or CalibConfig()
    if not (math.isfinite(noise_mm) and noise_mm > 0):
        raise CalibrationError(f"--noise-mm must be a positive number of mm, got {noise_mm}")
    if method in ("thesis6", "thesis12"):
        if param_set != "offsets":
            raise CalibrationError(f"method {method} fits the offsets only, not {param_set!r}")
        solve = thesis6 if method == "thesis6" else thesis12
        sol = solve(meas, cfg.leg_length_m, noise_mm)
        return _with_home(_check_plausible(_linear_result(method, meas, cfg, noise_mm, sol)), meas)
    if method != "nonlinear":
        raise CalibrationError(f"unknown method {method!r} (expected {', '.join(METHODS)})")
    try:
        fit = fit_nonlinear(meas, param_set, cfg.leg_length_m, noise_mm)
    except CalibrationError as e:
        raise CalibrationError(f"{meas.source}: {e}; nothing written") from e
    residuals = [
        Residual(d.axis, d.lateral, d.pose, d.repeat, d.line, d.value_mm, p)
        for d, p in zip(meas.differences(), fit.predicted_mm)
    ]
    ident = fit.identifiability
    report = {
        "scaled_units": "parameters in mm (lengths) and mrad (angles); readings in mm, whitened",
        "singular_values": ident.singular_values,
        "condition_number": _finite_or_none(ident.condition_number),
        "unidentifiable": [_combo_json(c) for c in ident.unidentifiable],
        "weak": [_combo_json(c) for c in ident.weak],
    }
    offsets = [fit.values[n] for n in OFFSET_NAMES]
    result = CalibrationResult(
        method=method,
        param_set=param_set,
        source=meas.source,
        config=cfg,
        noise_mm=noise_mm,
        offsets_m=offsets,
        sigma_m=[fit.sigma[n] for n in OFFSET_NAMES],
        params=fit.values,
        params_sigma=fit.sigma,
        residuals=residuals,
        identifiability=report,
        extra={"function_evaluations": fit.iterations},
    )
    return _with_home(_check_plausible(result), meas)


def calibrate_file(
    path: Path,
    method: str,
    param_set: str = "offsets",
    noise_mm: float = DEFAULT_NOISE_MM,
    config_path: Path | None = None,
) -> CalibrationResult:
    """Read, validate and solve a measurement file."""
    if method not in METHODS:
        raise CalibrationError(f"unknown method {method!r} (expected {', '.join(METHODS)})")
    if param_set not in PARAM_SETS:
        raise CalibrationError(
            f"unknown parameter set {param_set!r} (expected {', '.join(PARAM_SETS)})"
        )
    cfg = read_config(config_path)
    return calibrate_measurements(read_measurements(path), method, param_set, noise_mm, cfg)


def write_result(path: Path, result: CalibrationResult) -> None:
    """Write RESULT.json atomically: a temporary file in the same folder, then rename."""
    text = json.dumps(result.to_json(), indent=2, allow_nan=False) + "\n"
    try:
        write_text_atomic(path, text)
    except OSError as e:
        raise CalibrationError(f"{path}: cannot write: {e.strerror}") from e


def summary(result: CalibrationResult) -> str:
    """A short human summary: offsets (µm, inc), 1 sigma, residuals, condition number."""
    lines = [f"method {result.method} ({result.param_set}), {result.source}"]
    for i, axis in enumerate(AXES):
        lines.append(
            f"  offset {axis}: {result.offsets_m[i] * 1e6:+10.1f} um  "
            f"{result.offsets_inc[i]:+7d} inc  (1 sigma {result.sigma_m[i] * 1e6:.1f} um)"
        )
    lines.append(
        f"  residuals: rms {result.rms_residual_mm * 1e3:.1f} um, "
        f"max {result.max_residual_mm * 1e3:.1f} um over {len(result.residuals)} readings"
    )
    if not result.residuals_explained:
        lines.append(
            f"  WARNING: residual rms is over {RESIDUAL_WARN_FACTOR:g} x the expected "
            f"{math.sqrt(2.0) * result.noise_mm * 1e3:.1f} um: this model does not explain "
            "the readings"
            + (
                " (axis tilts? try --params offsets+directions)"
                if result.method == "nonlinear"
                else ""
            )
        )
    if result.noise_factor is not None:
        lines.append(f"  noise factor (annex V f): {result.noise_factor:.4g}")
    if result.identifiability is not None:
        cond = result.identifiability["condition_number"]
        lines.append("  condition number: " + ("inf" if cond is None else f"{cond:.3g}"))
        for c in result.identifiability["unidentifiable"]:
            lines.append(f"  unidentifiable: {c['text']}")
        for c in result.identifiability["weak"]:
            lines.append(f"  weak (1 sigma {c['sigma_scaled']:.2f} mm|mrad): {c['text']}")
    others = {k: v for k, v in result.params.items() if k not in OFFSET_NAMES}
    for name, value in others.items():
        unit, scale = ("mrad", 1e3) if "_rad[" in name else ("um", 1e6)
        lines.append(
            f"  {name}: {value * scale:+.3f} {unit} "
            f"(1 sigma {result.params_sigma[name] * scale:.3f} {unit})"
        )
    return "\n".join(lines)
