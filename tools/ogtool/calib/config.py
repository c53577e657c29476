"""The two machine numbers calibration needs, from the controller's ini (hal/linux/og_config.c)."""

from __future__ import annotations

import configparser
import math
from dataclasses import dataclass
from pathlib import Path

from ogtool.errors import CalibrationError

# Built-in defaults: config/orthoglide.ini (DESIGN §3, annex V); a test checks they agree.
DEFAULT_LEG_LENGTH_M = 0.775
DEFAULT_ENCODER_INC_PER_MM = 960.0

# (section, key, min, max) as og_config.c accepts them.
_LEG_KEY = ("geometry", "leg_length_m", 0.05, 10.0)
_INC_KEY = ("drive", "encoder_inc_per_mm", 1.0, 1e6)


@dataclass(frozen=True)
class CalibConfig:
    """Nominal leg length (m) and encoder resolution (increments per mm)."""

    leg_length_m: float = DEFAULT_LEG_LENGTH_M
    encoder_inc_per_mm: float = DEFAULT_ENCODER_INC_PER_MM
    source: str = "built-in defaults"


def _number(path: Path, cp: configparser.ConfigParser, key: tuple[str, str, float, float]) -> float:
    section, name, lo, hi = key
    text = cp.get(section, name)
    tokens = text.split()
    if len(tokens) != 1:
        raise CalibrationError(f"{path}: [{section}] {name} = '{text}': expects one number")
    try:
        v = float(tokens[0])
    except ValueError:
        raise CalibrationError(f"{path}: [{section}] {name} = '{text}': not a number") from None
    if not math.isfinite(v) or not lo <= v <= hi:
        raise CalibrationError(
            f"{path}: [{section}] {name} = '{text}': out of range [{lo:g}, {hi:g}]"
        )
    return v


def read_config(path: Path | None) -> CalibConfig:
    """Leg length and encoder resolution from an ini file (absent keys: the defaults)."""
    if path is None:
        return CalibConfig()
    cp = configparser.ConfigParser(inline_comment_prefixes=(";", "#"), interpolation=None)
    try:
        with path.open() as f:
            cp.read_file(f)
    except OSError as e:
        raise CalibrationError(f"{path}: cannot read: {e.strerror}") from e
    except configparser.Error as e:
        raise CalibrationError(f"{path}: not a valid ini file: {e}") from e
    leg = DEFAULT_LEG_LENGTH_M
    inc = DEFAULT_ENCODER_INC_PER_MM
    if cp.has_option(_LEG_KEY[0], _LEG_KEY[1]):
        leg = _number(path, cp, _LEG_KEY)
    if cp.has_option(_INC_KEY[0], _INC_KEY[1]):
        inc = _number(path, cp, _INC_KEY)
    return CalibConfig(leg_length_m=leg, encoder_inc_per_mm=inc, source=str(path))
