"""og-sim with the fixed-point core (make REAL=fixed) against og-sim with the double core, same
config, same plant, same programs: the fixed core tracks within 1.2 times the double core's
errors (issue 17), line by line.

Among them tests/gcode/pcb2gcode_drill.ngc (G81 cycles): its stick-slip is sensitive to the
period in which the integral restored across rests (control.h) starts, which keys on non-zero
desired rates; a fixed sample a hair into a motion keeps its rates non-zero (fx_traj.h) as the
og_real one does, without which two of its lines tracked at 38.8 um against 20.7 um.

Its lines 17 to 19 are bistable besides: the plant sticks at one place or another, and the
double core itself tracks its line 19 at 22.7 um with the config's lead of 1.5 periods and at
34.4 um with 1.499 or 1.501 (the fixed core: 34.3 um and 22.5 um); over 21 leads from 1.47 to
1.53 the double core's line 19 is at 34 um 4 times, the fixed core's 9 times, and their lines
17 and 18 at 38 um 10 and 8 times. A ratio of one run to one run measures which state each
fell into, not the fixed core: that program is compared by the mean of each figure over those
21 leads (LEAD_SWEEP), in both cores."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "orthoglide.ini"
# make test passes OG_BIN (the double programs) and OG_BIN_FIXED (the fixed build's, which
# REAL=fixed SAN=1 check builds); by hand, build/bin and build/fixed-san/bin.
DOUBLE = [Path(os.environ["OG_BIN"])] if os.environ.get("OG_BIN") else []
DOUBLE += [REPO / "build" / "bin"]
FIXED = [Path(os.environ["OG_BIN_FIXED"])] if os.environ.get("OG_BIN_FIXED") else []
FIXED += [REPO / "build" / "fixed-san" / "bin", REPO / "build" / "fixed" / "bin"]

# Ratio allowed, and an absolute floor (m) under which a difference is rounding, not tracking.
RATIO = 1.2
FLOOR_M = 0.05e-6
# The bistable program's runs: the config's feedforward lead times these.
LEAD_SWEEP = tuple(1.0 + 0.002 * j for j in range(-10, 11))


def config_with_lead(tmp: Path, factor: float) -> Path:
    """CONFIG with its feedforward_lead_periods times factor."""
    lines = CONFIG.read_text().splitlines()
    found = False
    for i, line in enumerate(lines):
        key, sep, value = line.partition("=")
        if sep and key.strip() == "feedforward_lead_periods":
            lead = float(value.split(";")[0]) * factor
            lines[i] = f"feedforward_lead_periods = {lead:.6f}"
            found = True
    assert found, f"{CONFIG}: no feedforward_lead_periods"
    out = tmp / f"lead_{factor:.6f}.ini"
    out.write_text("\n".join(lines) + "\n")
    return out


def mean_figures(runs: list[dict[str, object]]) -> dict[str, float]:
    """Each tracking figure's mean over runs (m)."""
    fs = [figures(r) for r in runs]
    assert all(f.keys() == fs[0].keys() for f in fs)
    return {k: sum(f[k] for f in fs) / len(fs) for k in fs[0]}


def og_sim(dirs: list[Path], *args: str, config: Path = CONFIG) -> dict[str, object]:
    """Run the first og-sim found in dirs with args; its summary JSON."""
    exe = next((d / "og-sim" for d in dirs if (d / "og-sim").is_file()), None)
    if exe is None:
        pytest.fail(f"og-sim not built in {', '.join(map(str, dirs))}")
    r = subprocess.run(
        [str(exe), "--config", str(config), *args], capture_output=True, text=True, check=False
    )
    assert r.returncode == 0, r.stderr
    summary: dict[str, object] = json.loads(r.stdout)
    return summary


def figures(s: dict[str, object]) -> dict[str, float]:
    """The tracking figures of a summary: overall and per line (m)."""
    out = {
        k: float(s[k]) for k in ("max_joint_error_m", "rms_joint_error_m", "max_cartesian_error_m")
    }
    lines = s["by_line"]
    assert isinstance(lines, list)
    for e in lines:
        out[f"line {e['line']} max_joint_error_m"] = float(e["max_joint_error_m"])
    return out


@pytest.mark.parametrize(
    "args",
    [
        ("--path", "thesis-circle"),
        ("--program", str(REPO / "examples" / "thesis_circle.ngc")),
        ("--program", str(REPO / "examples" / "planes_arcs.ngc")),
        ("--program", str(REPO / "examples" / "square_dwell.ngc")),
        ("--program", str(REPO / "tests" / "gcode" / "grbl_style_engrave.ngc")),
        ("--program", str(REPO / "tests" / "gcode" / "helical_bore_inch.ngc")),
        ("--program", str(REPO / "tests" / "gcode" / "pcb2gcode_drill.ngc")),
    ],
    ids=["thesis-path", "thesis-program", "planes-arcs", "square-dwell", "grbl", "helix", "g81"],
)
def test_fixed_core_tracks_within_1_2_times_the_double_core(
    args: tuple[str, str], tmp_path: Path
) -> None:
    configs = [CONFIG]
    if args[-1].endswith("pcb2gcode_drill.ngc"):
        configs = [config_with_lead(tmp_path, x) for x in LEAD_SWEEP]
    ds = [og_sim(DOUBLE, *args, config=c) for c in configs]
    fs = [og_sim(FIXED, *args, config=c) for c in configs]
    assert all(r["fault"] == "" for r in ds + fs)
    assert all(d["cycles"] == f["cycles"] for d, f in zip(ds, fs))
    fd, ff = mean_figures(ds), mean_figures(fs)
    assert fd.keys() == ff.keys()
    if len(configs) > 1:
        print(f"{args[-1]}: means over {len(configs)} leads")
    worst = 0.0
    for k, vd in fd.items():
        vf = ff[k]
        print(f"{args[-1]}: {k}: double {vd * 1e6:.3f} um, fixed {vf * 1e6:.3f} um")
        assert vf <= RATIO * vd + FLOOR_M, f"{k}: fixed {vf} m against double {vd} m"
        if vd > FLOOR_M:
            worst = max(worst, vf / vd)
    print(f"{args[-1]}: worst ratio fixed / double {worst:.3f}")
