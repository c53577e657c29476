"""Plots of a closed-loop run in the manner of the thesis figures 6.2-6.4.

Joint positions, velocities and accelerations, desired (a) beside simulated or measured (b),
then the tracking error and the drive forces. One PNG per figure.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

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
    return cols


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
    return written
