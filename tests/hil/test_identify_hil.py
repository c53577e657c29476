"""Hardware-in-the-loop: the dynamic identification as a machine builder runs it. og-plant plays
a machine heavier than the controller's model (config/plant_heavy.ini: masses +10 %, friction
+20 %); og-firmware records an excitation program from ``ogtool identify excite`` (lockstep,
1 ms, quantised encoders, the commanded torques); ``ogtool identify run`` computes the
``[dynamics]`` fragment from that log; og-firmware runs the thesis program with the fragment over
its config and tracks as the controller does on a plant equal to its model."""

from __future__ import annotations

import json
from pathlib import Path

from conftest import MACHINE_INI, ROOT, og_sim, run_firmware, start_plant, stop_plant

from ogtool.cli import main

HEAVY = ROOT / "config" / "plant_heavy.ini"
PROGRAM = ROOT / "examples" / "thesis_circle.ngc"
# The heavy plant's masses and friction (config/plant_heavy.ini).
TRUE = {
    "carriage_mass_x": 16.5,
    "carriage_mass_y": 16.5,
    "carriage_mass_z": 16.5,
    "leg_mass_x": 4.4,
    "leg_mass_y": 4.4,
    "leg_mass_z": 4.4,
    "platform_mass": 22.0,
    "viscous_x": 48.0,
    "viscous_y": 48.0,
    "viscous_z": 48.0,
    "coulomb_x": 36.0,
    "coulomb_y": 36.0,
    "coulomb_z": 36.0,
}


def _by_line(summary: dict, key: str = "by_line") -> dict[int, float]:
    return {int(e["line"]): float(e["max_joint_error_m"]) for e in summary[key]}


def test_identified_from_an_hil_recording_the_heavy_plant_tracks_as_plant_equal_model(
    tmp_path: Path,
) -> None:
    exc, log, frag, rep = (tmp_path / n for n in ("exc.ngc", "run.csv", "dyn.ini", "id.json"))
    assert (
        main(
            ["identify", "excite", "-o", str(exc), "--config", str(MACHINE_INI), "--duration", "12"]
        )
        == 0
    )
    plant = start_plant(tmp_path, plant_ini=HEAVY)
    try:
        rc, rec, err = run_firmware(tmp_path, "--program", str(exc), "--log", str(log))
        assert rc == 0 and rec["fault"] == "", err
    finally:
        stop_plant(plant)
    assert (
        main(
            [
                "identify",
                "run",
                str(log),
                "--config",
                str(MACHINE_INI),
                "-o",
                str(frag),
                "--report",
                str(rep),
            ]
        )
        == 0
    )
    got = json.loads(rep.read_text())["parameters"]
    # The targets: masses within 2 %, friction within 10 % (measured within 0.2 % and
    # 0.01 % on og-sim's log and on this one).
    for name, true in TRUE.items():
        rel = abs(got[name]["value"] - true) / true
        assert rel < (0.02 if "mass" in name else 0.10), (name, got[name]["value"], true)

    plant = start_plant(tmp_path, plant_ini=HEAVY)
    try:
        rc, hil, err = run_firmware(tmp_path, "--config", str(frag), "--program", str(PROGRAM))
        assert rc == 0 and hil["fault"] == "", err
    finally:
        stop_plant(plant)
    # plant = model, as the encoders measure it (HIL equals og-sim there: test_program_mdi).
    model = _by_line(og_sim("--program", str(PROGRAM)), "by_line_measured")
    ident = _by_line(hil)
    print(f"HIL, heavy plant, identified [dynamics]: per line {ident}; plant = model {model}")
    for line in (8, 9, 10):
        assert ident[line] <= 1.5 * model[line], (line, ident[line], model[line])
