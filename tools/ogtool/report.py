"""The figures of a hardware-in-the-loop run, for people: tracking error, cycles, the bus."""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import can
import numpy as np

from ogtool.errors import OgToolError
from ogtool.logcsv import Columns, read_log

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


# The columns compare_logs reads from an og-firmware or og-sim log.
COMPARED_COLUMNS = (
    "t_s",
    *(f"q{i}_m" for i in (1, 2, 3)),
    *(f"cmd{i}_permille" for i in (1, 2, 3)),
)


def motion_rows(path: Path, columns: Sequence[str] = COMPARED_COLUMNS) -> Columns:
    """The rows of a log from the motion's start (t_s >= 0: og-firmware logs -1 before it), so
    that row k is period k of the program in og-firmware's log and og-sim's. Raises OgToolError
    as ogtool.logcsv.read_log does (file, row, column)."""
    cols = read_log(path, columns)
    keep = cols["t_s"] >= 0
    return {name: v[keep] for name, v in cols.items()}


def compare_logs(hil_csv: Path, sim_csv: Path) -> dict[str, float]:
    """og-firmware's log against og-sim's, period by period from the motion's start: how many
    torque commands (permille, as sent) differ, and the largest joint difference (og-firmware
    logs the joints it measures, og-sim the true ones: the encoder's half increment at most when
    the runs are the same)."""
    a, b = motion_rows(hil_csv), motion_rows(sim_csv)
    n = min(len(a["t_s"]), len(b["t_s"]))
    mismatches = sum(
        int(np.count_nonzero(a[f"cmd{i}_permille"][:n] != b[f"cmd{i}_permille"][:n]))
        for i in (1, 2, 3)
    )
    dq = max(
        float(np.max(np.abs(a[f"q{i}_m"][:n] - b[f"q{i}_m"][:n]), initial=0.0)) for i in (1, 2, 3)
    )
    return {
        "rows": n,
        "rows_hil": len(a["t_s"]),
        "rows_sim": len(b["t_s"]),
        "cmd_mismatches": mismatches,
        "max_joint_difference_m": dq,
    }


def hil_report(
    hil_json: Path,
    sim_json: Path | None,
    bus_log: Path | None,
    logs: tuple[Path, Path] | None = None,
) -> str:
    """The text report of a HIL run (og-firmware's summary), against og-sim's when given (and
    their logs period by period, logs = (og-firmware's, og-sim's))."""
    hil = _load_summary(hil_json)
    sim = _load_summary(sim_json) if sim_json is not None else None
    out: list[str] = []
    out.append(
        f"HIL: max joint error {_um(hil['max_joint_error_m'])}, RMS {_um(hil['rms_joint_error_m'])}"
        f", max Cartesian {_um(hil.get('max_cartesian_error_m', math.nan))}"
        f", fault '{hil.get('fault', '')}'"
    )
    if hil.get("clock") == "bus":
        out.append(
            f"lockstep (bus clock): {hil['cycles']} cycles in {hil.get('wall_s', math.nan):.2f} s "
            f"of wall time, {hil.get('lockstep_lag_s', math.nan):.2f} s behind real time, "
            f"{hil.get('cpu_us_per_cycle', math.nan):.0f} us CPU per cycle"
        )
    # og-sim's errors as the controller measures them (encoder increments), when it has them:
    # the same figures as og-firmware's.
    measured = sim is not None and "by_line_measured" in sim
    if sim is not None:
        key = "max_joint_error_measured_m" if measured else "max_joint_error_m"
        out.append(
            f"og-sim (same config): max {_um(sim[key])}"
            + (" (as measured by the encoders)" if measured else "")
            + f", RMS {_um(sim['rms_joint_error_m'])} (true joints)"
        )
    by_sim = {
        e["line"]: e for e in (sim or {}).get("by_line_measured" if measured else "by_line", [])
    }
    for e in hil.get("by_line", []):
        line = "holding" if e["line"] == 0 else f"line {e['line']}"
        s = by_sim.get(e["line"])
        ref = ""
        if s:
            gap = abs(e["max_joint_error_m"] - s["max_joint_error_m"])
            ref = f"  (og-sim {_um(s['max_joint_error_m'])}, difference {gap * 1e6:.3f} um)"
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
    if logs is not None:
        c = compare_logs(*logs)
        out.append(
            f"period by period against og-sim: {c['rows']} periods, {c['cmd_mismatches']} torque "
            f"commands differ, largest joint difference {c['max_joint_difference_m'] * 1e6:.3f} um "
            "(the encoder's half increment: 0.521 um)"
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
