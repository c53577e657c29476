"""What identification needs from the controller's ini (hal/linux/og_config.c's keys)."""

from __future__ import annotations

import configparser
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ogtool.errors import IdentificationError

FloatArray = npt.NDArray[np.float64]


def _v3(a: float, b: float, c: float) -> FloatArray:
    return np.array([a, b, c], dtype=np.float64)


@dataclass(frozen=True)
class IdentConfig:
    """The machine the controller believes it drives; defaults: config/orthoglide.ini."""

    leg_length_m: float = 0.775
    workspace_min_m: float = -0.31639242510949389
    workspace_max_m: float = 0.1826692518065248
    transmission_min: float = 0.5
    transmission_max: float = 2.0
    q_min_m: float = 0.306
    q_max_m: float = 0.968
    qd_max_m_s: float = 1.2
    qdd_max_m_s2: float = 17.0
    carriage_mass_kg: FloatArray = field(default_factory=lambda: _v3(15.0, 15.0, 15.0))
    leg_mass_kg: FloatArray = field(default_factory=lambda: _v3(4.0, 4.0, 4.0))
    platform_mass_kg: float = 20.0
    gravity_m_s2: FloatArray = field(default_factory=lambda: _v3(0.0, 0.0, -9.81))
    viscous_n_s_m: FloatArray = field(default_factory=lambda: _v3(40.0, 40.0, 40.0))
    coulomb_n: FloatArray = field(default_factory=lambda: _v3(30.0, 30.0, 30.0))
    rated_force_n: float = 1500.0
    force_max_permille: float = 3000.0
    period_s: float = 1e-3
    source: str = "built-in defaults"


# (section, key, attribute, values (1, 3 or 13 for "one or three"), min, max, scale)
_ONE_OR_THREE = 13
_KEYS: tuple[tuple[str, str, str, int, float, float, float], ...] = (
    ("geometry", "leg_length_m", "leg_length_m", 1, 0.05, 10.0, 1.0),
    ("geometry", "workspace_min_m", "workspace_min_m", 1, -10.0, 10.0, 1.0),
    ("geometry", "workspace_max_m", "workspace_max_m", 1, -10.0, 10.0, 1.0),
    ("geometry", "transmission_min", "transmission_min", 1, 1e-3, 1e3, 1.0),
    ("geometry", "transmission_max", "transmission_max", 1, 1e-3, 1e3, 1.0),
    ("joints", "q_min_m", "q_min_m", 1, -10.0, 10.0, 1.0),
    ("joints", "q_max_m", "q_max_m", 1, -10.0, 10.0, 1.0),
    ("joints", "qd_max_m_s", "qd_max_m_s", 1, 1e-6, 100.0, 1.0),
    ("joints", "qdd_max_m_s2", "qdd_max_m_s2", 1, 1e-6, 1e4, 1.0),
    ("dynamics", "carriage_mass_kg", "carriage_mass_kg", _ONE_OR_THREE, 1e-3, 1e4, 1.0),
    ("dynamics", "leg_mass_kg", "leg_mass_kg", _ONE_OR_THREE, 0.0, 1e4, 1.0),
    ("dynamics", "platform_mass_kg", "platform_mass_kg", 1, 1e-3, 1e4, 1.0),
    ("dynamics", "gravity_m_s2", "gravity_m_s2", 3, -100.0, 100.0, 1.0),
    ("dynamics", "viscous_n_s_m", "viscous_n_s_m", _ONE_OR_THREE, 0.0, 1e6, 1.0),
    ("dynamics", "coulomb_n", "coulomb_n", _ONE_OR_THREE, 0.0, 1e5, 1.0),
    ("drive", "rated_force_n", "rated_force_n", 1, 1e-3, 1e6, 1.0),
    ("drive", "force_max_permille", "force_max_permille", 1, 1.0, 32767.0, 1.0),
    ("servo", "period_us", "period_s", 1, 50.0, 1e6, 1e-6),
)

# Keys of the [dynamics] fragment this tool writes, and their accepted ranges (og_config.c).
FRAGMENT_RANGES: dict[str, tuple[float, float]] = {
    k[1]: (k[4], k[5]) for k in _KEYS if k[0] == "dynamics" and k[1] != "gravity_m_s2"
}


def _parse(path: Path, section: str, key: str, text: str, count: int) -> list[float]:
    tokens = text.split()
    want = "one or three numbers" if count == _ONE_OR_THREE else f"{count} number(s)"
    ok = len(tokens) in ((1, 3) if count == _ONE_OR_THREE else (count,))
    if not ok:
        raise IdentificationError(f"{path}: [{section}] {key} = '{text}': expects {want}")
    values = []
    for tok in tokens:
        try:
            v = float(tok)
        except ValueError:
            raise IdentificationError(
                f"{path}: [{section}] {key} = '{text}': '{tok}' is not a number"
            ) from None
        if not math.isfinite(v):
            raise IdentificationError(f"{path}: [{section}] {key} = '{text}': not finite")
        values.append(v)
    return values


def read_config(paths: Sequence[Path]) -> IdentConfig:
    """The config from ini files read in order, later files overriding keys (as og-sim's
    repeatable --config); no file: the built-in defaults. Raises IdentificationError naming
    the file, the section, the key and the value."""
    values: dict[str, object] = {}
    for path in paths:
        cp = configparser.ConfigParser(inline_comment_prefixes=(";", "#"), interpolation=None)
        try:
            with path.open() as f:
                cp.read_file(f)
        except OSError as e:
            raise IdentificationError(f"{path}: cannot read: {e.strerror}") from e
        except configparser.Error as e:
            raise IdentificationError(f"{path}: not a valid ini file: {e}") from e
        for section, key, attr, count, lo, hi, scale in _KEYS:
            if not cp.has_option(section, key):
                continue
            text = cp.get(section, key)
            nums = _parse(path, section, key, text, count)
            for v in nums:
                if not lo <= v <= hi:
                    raise IdentificationError(
                        f"{path}: [{section}] {key} = '{text}': out of range [{lo:g}, {hi:g}]"
                    )
            if count == 1:
                values[attr] = nums[0] * scale
            else:
                values[attr] = np.array(nums * 3 if len(nums) == 1 else nums, dtype=np.float64)
    if paths:
        values["source"] = " + ".join(str(p) for p in paths)
    cfg = IdentConfig(**values)  # type: ignore[arg-type]
    where = str(paths[-1]) if paths else "built-in defaults"
    if not cfg.workspace_min_m < cfg.workspace_max_m:
        raise IdentificationError(f"{where}: [geometry] workspace_min_m >= workspace_max_m")
    if not cfg.q_min_m < cfg.q_max_m:
        raise IdentificationError(f"{where}: [joints] q_min_m >= q_max_m")
    return cfg
