"""Plots of a closed-loop run in the manner of the thesis figures 6.2-6.4.

Joint positions, velocities and accelerations, desired (a) beside simulated or measured (b),
then the tracking error, the drive forces and the tool path in its working plane (desired and
measured, the error magnified). One PNG per figure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
import numpy.typing as npt

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ogtool.errors import OgToolError
from ogtool.logcsv import Columns, read_log

AXES = ("x", "y", "z")

# (file stem, title, column prefix, unit suffix of the column, axis label)
QUANTITIES = (
    ("joint_positions", "Joint positions", "q", "m", "q (m)"),
    ("joint_velocities", "Joint velocities", "qd", "m_s", "q\u0307 (m/s)"),
    ("joint_accelerations", "Joint accelerations", "qdd", "m_s2", "q\u0308 (m/s\u00b2)"),
)


def required_columns() -> list[str]:
    """The columns a log needs for every plot."""
    cols = ["t_s"]
    for _, _, prefix, unit, _ in QUANTITIES:
        for i in (1, 2, 3):
            cols += [f"{prefix}{i}_d_{unit}", f"{prefix}{i}_{unit}"]
    cols += [f"force{i}_n" for i in (1, 2, 3)]
    cols += [f"p{a}_d_m" for a in AXES] + [f"p{a}_m" for a in AXES]
    return cols


@dataclass(frozen=True)
class ToolPathView:
    """The working plane of a run and the magnification of its error for the tool-path plot."""

    plane: tuple[int, int]  # the two Cartesian axes (0 x, 1 y, 2 z) the desired path spans most
    magnification: float  # 1, 2 or 5 times a power of ten
    max_error_m: float  # largest in-plane distance between measured and desired
    rows: npt.NDArray[np.bool_]  # the rows of the run (t_s >= 0: og-firmware logs -1 outside it)


def tool_path_view(log: Columns) -> ToolPathView:
    """The plane of the two Cartesian axes with the widest desired range, and the magnification
    (1, 2 or 5 x 10^k, at least 1) that draws the largest in-plane error as about 5 % of the
    path's extent, as the thesis' figures magnify it."""
    rows = log["t_s"] >= 0
    if not rows.any():
        rows = np.ones_like(log["t_s"], dtype=bool)
    extent = [float(np.ptp(log[f"p{a}_d_m"][rows])) for a in AXES]
    order = sorted(range(3), key=lambda k: -extent[k])
    plane = (min(order[0], order[1]), max(order[0], order[1]))
    err = np.hypot(*(log[f"p{AXES[k]}_m"][rows] - log[f"p{AXES[k]}_d_m"][rows] for k in plane))
    max_err = float(err.max()) if err.size else 0.0
    span = max(extent[plane[0]], extent[plane[1]])
    mag = 1.0
    if max_err > 0 and span > 0:
        want = 0.05 * span / max_err
        exp10 = math.floor(math.log10(want))
        mag = max(
            (m * 10.0**exp10 for m in (1.0, 2.0, 5.0, 10.0) if m * 10.0**exp10 <= want),
            default=10.0**exp10,
        )
        mag = max(mag, 1.0)
    return ToolPathView(plane, mag, max_err, rows)


def _tool_path(log: Columns, out: Path) -> Path:
    v = tool_path_view(log)
    a, b = (AXES[k] for k in v.plane)
    r = v.rows
    da, db = log[f"p{a}_d_m"][r] * 1e3, log[f"p{b}_d_m"][r] * 1e3
    ma = da + (log[f"p{a}_m"][r] * 1e3 - da) * v.magnification
    mb = db + (log[f"p{b}_m"][r] * 1e3 - db) * v.magnification
    fig, ax = plt.subplots(figsize=(7, 7))
    ax.plot(da, db, color="0.5", lw=2.5, label="desired")
    ax.plot(ma, mb, color="C3", lw=1.0, label=f"measured, error x{v.magnification:g}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"{a} (mm)")
    ax.set_ylabel(f"{b} (mm)")
    ax.set_title(f"Tool path in the {a}{b} plane: largest error {v.max_error_m * 1e6:.1f} µm")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    path = out / "tool_path.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _desired_vs_actual(
    log: Columns, out: Path, stem: str, title: str, prefix: str, unit: str, label: str
) -> Path:
    t = log["t_s"]
    fig, (ax_d, ax_a) = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for i, axis in enumerate(AXES, start=1):
        ax_d.plot(t, log[f"{prefix}{i}_d_{unit}"], label=f"joint {axis}")
        ax_a.plot(t, log[f"{prefix}{i}_{unit}"], label=f"joint {axis}")
    ax_d.set_title(f"a) {title.lower()}, desired")
    ax_a.set_title(f"b) {title.lower()}, simulated")
    for ax in (ax_d, ax_a):
        ax.set_xlabel("t (s)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
    ax_d.set_ylabel(label)
    fig.suptitle(title)
    fig.tight_layout()
    path = out / f"{stem}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _per_axis_plot(
    log: Columns,
    out: Path,
    stem: str,
    title: str,
    ylabel: str,
    series: str,
    column: str,
    scale: float,
) -> Path:
    """One figure of a per-axis quantity; column is a format with {i} = 1..3."""
    t = log["t_s"]
    fig, ax = plt.subplots(figsize=(9, 4))
    for i, axis in enumerate(AXES, start=1):
        ax.plot(t, log[column.format(i=i)] * scale, label=f"{series} {axis}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    path = out / f"{stem}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_log(log_path: Path, out_dir: Path) -> list[Path]:
    """Write the PNGs of the log at log_path into out_dir (created); return their paths.

    Raises OgToolError when the log is unreadable, lacks a column or holds a bad value; nothing
    is written then.
    """
    log = read_log(log_path, required_columns())
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OgToolError(f"{out_dir}: cannot create the output folder: {e.strerror}") from e
    written = [
        _desired_vs_actual(log, out_dir, stem, title, prefix, unit, label)
        for stem, title, prefix, unit, label in QUANTITIES
    ]
    for i in (1, 2, 3):
        log[f"e{i}_m"] = log[f"q{i}_d_m"] - log[f"q{i}_m"]
    written.append(
        _per_axis_plot(
            log,
            out_dir,
            "tracking_error",
            "Joint tracking error",
            "q_d \u2212 q (\u00b5m)",
            "joint",
            "e{i}_m",
            1e6,
        )
    )
    written.append(
        _per_axis_plot(
            log,
            out_dir,
            "forces",
            "Drive forces (computed torque)",
            "force (N)",
            "drive",
            "force{i}_n",
            1.0,
        )
    )
    written.append(_tool_path(log, out_dir))
    return written
