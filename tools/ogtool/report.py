"""The figures of a hardware-in-the-loop run, for people: tracking error, cycles, the bus."""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path
from typing import Any

import can

from ogtool.errors import OgToolError

SYNC_ID = 0x080


def _load_summary(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except OSError as e:
        raise OgToolError(f"{path}: cannot read the summary: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise OgToolError(f"{path}:{e.lineno}:{e.colno}: not JSON: {e.msg}") from None
    if not isinstance(data, dict):
        raise OgToolError(f"{path}: a summary is a JSON object")
    for key in ("max_joint_error_m", "rms_joint_error_m", "cycles"):
        if key not in data:
            raise OgToolError(f"{path}: field '{key}' missing")
    return data


def sync_periods_s(bus_log: Path) -> list[float]:
    """Periods between successive SYNC frames of a candump-format log (python-can reads it)."""
    try:
        stamps = [m.timestamp for m in can.LogReader(str(bus_log)) if m.arbitration_id == SYNC_ID]
    except (OSError, ValueError) as e:
        raise OgToolError(f"{bus_log}: cannot read the bus log: {e}") from None
    return [b - a for a, b in zip(stamps, stamps[1:])]


def _um(x: float) -> str:
    return f"{x * 1e6:.1f} um"


def hil_report(hil_json: Path, sim_json: Path | None, bus_log: Path | None) -> str:
    """The text report of a HIL run (og-firmware's summary), against og-sim's when given."""
    hil = _load_summary(hil_json)
    sim = _load_summary(sim_json) if sim_json is not None else None
    out: list[str] = []
    out.append(
        f"HIL: max joint error {_um(hil['max_joint_error_m'])}, RMS {_um(hil['rms_joint_error_m'])}"
        f", max Cartesian {_um(hil.get('max_cartesian_error_m', math.nan))}"
        f", fault '{hil.get('fault', '')}'"
    )
    if sim is not None:
        out.append(
            f"og-sim (same config): max {_um(sim['max_joint_error_m'])}, "
            f"RMS {_um(sim['rms_joint_error_m'])}"
        )
    by_sim = {e["line"]: e for e in (sim or {}).get("by_line", [])}
    for e in hil.get("by_line", []):
        line = "holding" if e["line"] == 0 else f"line {e['line']}"
        s = by_sim.get(e["line"])
        ref = f"  (og-sim {_um(s['max_joint_error_m'])})" if s else ""
        out.append(
            f"  {line:>8}: max {_um(e['max_joint_error_m'])}, RMS {_um(e['rms_joint_error_m'])}"
            + ref
        )
    out.append(
        f"cycles {hil['cycles']}, late cycles {hil.get('late_cycles', 0)}, "
        f"skipped SYNCs {hil.get('skipped_syncs', 0)}, lost frames {hil.get('lost_frames', 0)}, "
        f"bus load (worst case) {100 * hil.get('bus_load_worst', 0):.1f} %, "
        f"boot to Operation enabled {hil.get('boot_to_enabled_s', math.nan):.3f} s"
    )
    out.append(
        f"cycle compute mean {hil.get('cycle_compute_mean_us', math.nan):.1f} us, "
        f"max {hil.get('cycle_compute_max_us', math.nan):.1f} us; wake-up lateness mean "
        f"{hil.get('lateness_mean_us', math.nan):.1f} us, max "
        f"{hil.get('lateness_max_us', math.nan):.1f} us"
    )
    if bus_log is not None:
        periods = sync_periods_s(bus_log)
        if len(periods) < 2:
            raise OgToolError(f"{bus_log}: fewer than 3 SYNC frames")
        out.append(
            f"bus log {bus_log.name}: {len(periods) + 1} SYNCs, period mean "
            f"{statistics.fmean(periods) * 1e6:.1f} us, median "
            f"{statistics.median(periods) * 1e6:.1f} us, max {max(periods) * 1e6:.1f} us"
        )
    return "\n".join(out)
