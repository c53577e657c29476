"""ogtool measure: the DESIGN §7 procedure through an MDI client against a machine simulated by
the calibration's exact forward model, then calibrated; the MDI client against a socket server
speaking og-firmware's protocol; failures keep what was measured."""

from __future__ import annotations

import socket
import threading
from pathlib import Path

import numpy as np
import pytest

from ogtool.calib.calibrate import calibrate_file
from ogtool.calib.config import DEFAULT_LEG_LENGTH_M
from ogtool.calib.geometry import AXES, CONFIGURATIONS, ErrorParams, predict_readings_mm
from ogtool.errors import OgToolError
from ogtool.files import write_text_atomic
from ogtool.mdi import MdiClient, MdiError
from ogtool.measure import gcode_for, measurement_csv, run_procedure

TRUE_OFFSETS_M = np.array([0.0031, -0.0018, 0.0024])


class FakeMachine:
    """Stands for og-firmware's MDI: remembers the commanded pose of each absolute rapid."""

    def __init__(self, fail_after: int | None = None) -> None:
        self.pose_mm = np.zeros(3)
        self.moves = 0
        self.fail_after = fail_after

    def status(self) -> dict[str, object]:
        return {
            "phase": "run",
            "state": "idle",
            "fault": "",
            "q_m": [float(v) / 1000 for v in self.pose_mm],
            "position_inc": [round(float(v) * 960) for v in self.pose_mm],
        }

    def move(self, gcode: str) -> None:
        self.moves += 1
        if self.fail_after is not None and self.moves > self.fail_after:
            raise MdiError(f"og-firmware refused or stopped {gcode!r}: error: fault: test")
        words = gcode.split()
        assert words[:2] == ["G90", "G0"], gcode
        for w in words[2:]:
            self.pose_mm[AXES.index(w[0].lower())] = float(w[1:])


class ModelGauge:
    """The indicator reading the forward model at the machine's commanded pose."""

    def __init__(self, machine: FakeMachine, params: ErrorParams) -> None:
        self.machine = machine
        self.pred = predict_readings_mm(params, DEFAULT_LEG_LENGTH_M)
        self.config: tuple[int, int] | None = None

    def mount(self, axis: int, lateral: int) -> None:
        assert not self.machine.pose_mm.any(), "mounted away from the isotropic pose"
        self.config = (axis, lateral)

    def zero(self) -> None:
        assert self.config is not None

    def read_mm(self) -> float:
        assert self.config is not None
        axis, lateral = self.config
        d = self.machine.pose_mm[axis]
        if d == 0:
            return 0.0
        return self.pred[(axis, lateral, "max" if d > 0 else "min")]

    def close(self) -> None:
        pass


def test_measure_visits_every_configuration_and_the_calibration_recovers_the_offsets(
    tmp_path: Path,
) -> None:
    machine = FakeMachine()
    gauge = ModelGauge(machine, ErrorParams(encoder_offset_m=TRUE_OFFSETS_M.copy()))
    seen: list[int] = []
    readings, joints = run_procedure(machine, gauge, 2, lambda d, t, s: seen.append(d))  # type: ignore[arg-type]
    # 6 configurations x 2 repeats x 3 poses, one progress step each.
    assert len(readings) == 36 and seen == list(range(1, 37))
    assert {(r.axis, r.lateral) for r in readings} == set(CONFIGURATIONS)
    assert {r.pose for r in readings} == {"iso", "max", "min"}
    meas = tmp_path / "meas.csv"
    write_text_atomic(meas, measurement_csv(readings, joints))
    header = meas.read_text().splitlines()[0]
    assert header == (
        "axis,lateral,pose,reading_mm,repeat,q_x_m,q_y_m,q_z_m,q_x_inc,q_y_inc,q_z_inc"
    )
    # The max pose of x: 150 mm = 144000 increments on x.
    row_max = meas.read_text().splitlines()[2]
    assert row_max.endswith(",0.150000000,0.000000000,0.000000000,144000,0,0")
    result = calibrate_file(meas, "nonlinear", "offsets", 0.01, None)
    # Noise-free readings of the same model: recovered to the CSV's 1 nm print precision.
    assert np.allclose(result.offsets_m, TRUE_OFFSETS_M, atol=1e-8)


def test_home_offsets_while_measuring_go_into_the_result(tmp_path: Path) -> None:
    machine = FakeMachine()
    gauge = ModelGauge(machine, ErrorParams(encoder_offset_m=TRUE_OFFSETS_M.copy()))
    readings, joints = run_procedure(machine, gauge, 1)  # type: ignore[arg-type]
    meas = tmp_path / "meas.csv"
    write_text_atomic(meas, measurement_csv(readings, joints, (120, -7, 0)))
    assert meas.read_text().splitlines()[0].endswith(
        ",home_offset_x_inc,home_offset_y_inc,home_offset_z_inc"
    )
    result = calibrate_file(meas, "nonlinear", "offsets", 0.01, None)
    assert result.to_json()["home_offset_inc"] == [120, -7, 0]
    # The drives' 0x607C changing in the middle of a measurement is refused, naming the row.
    lines = meas.read_text().splitlines()
    lines[5] = lines[5].rsplit(",", 3)[0] + ",121,-7,0"
    meas.write_text("\n".join(lines) + "\n")
    with pytest.raises(OgToolError, match=r":6: fields home_offset_\*_inc: \[121, -7, 0\] differ"):
        calibrate_file(meas, "nonlinear", "offsets", 0.01, None)


def test_a_failure_mid_procedure_keeps_what_was_measured() -> None:
    machine = FakeMachine(fail_after=5)
    gauge = ModelGauge(machine, ErrorParams(encoder_offset_m=TRUE_OFFSETS_M.copy()))
    with pytest.raises(OgToolError) as e:
        run_procedure(machine, gauge, 2)  # type: ignore[arg-type]
    readings, _ = e.value.partial  # type: ignore[attr-defined]
    assert len(readings) == 4  # iso, then iso max min of the first repeat; the 6th move failed
    assert "fault: test" in str(e.value)


def test_measure_refuses_a_machine_that_is_not_ready() -> None:
    class Busy(FakeMachine):
        def status(self) -> dict[str, object]:
            return {"phase": "approach", "state": "running", "fault": "", "q_m": [0, 0, 0]}

    m = Busy()
    with pytest.raises(OgToolError, match="not ready for MDI moves: phase 'approach'"):
        run_procedure(m, ModelGauge(m, ErrorParams()), 1)  # type: ignore[arg-type]
    assert m.moves == 0
    with pytest.raises(OgToolError, match="--repeats must be at least 1"):
        run_procedure(m, ModelGauge(m, ErrorParams()), 0)  # type: ignore[arg-type]


def test_gcode_for_writes_millimetres_absolute() -> None:
    assert gcode_for([0.15, 0.0, -0.27]) == "G90 G0 X150.0000 Y0.0000 Z-270.0000"


def _serve(path: Path, replies: dict[str, str], got: list[str]) -> threading.Thread:
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(str(path))
    srv.listen(1)

    def run() -> None:
        conn, _ = srv.accept()
        f = conn.makefile("rw")
        for line in f:
            got.append(line.rstrip("\n"))
            f.write(replies.get(got[-1], "error: line 9, column 1: unknown G code G5") + "\n")
            f.flush()
        conn.close()
        srv.close()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def test_mdi_client_speaks_one_line_per_request_and_raises_on_error_replies(
    tmp_path: Path,
) -> None:
    path = tmp_path / "mdi.sock"
    got: list[str] = []
    t = _serve(path, {"G0 X1": "ok", "?": '{"state": "idle", "phase": "run"}'}, got)
    with MdiClient(path, timeout_s=5) as c:
        c.move("G0 X1")
        assert c.status()["state"] == "idle"
        with pytest.raises(MdiError, match="unknown G code G5"):
            c.move("G5")
        with pytest.raises(MdiError, match="one line"):
            c.request("G0\nX1")
    t.join(timeout=5)
    assert got == ["G0 X1", "?", "G5"]
    with pytest.raises(MdiError, match="cannot connect"):
        MdiClient(tmp_path / "nobody.sock")


def _serve_statuses(path: Path, phases: list[str]) -> threading.Thread:
    """A server answering '?' with the next phase of the list (the last one repeats)."""
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(str(path))
    srv.listen(1)

    def run() -> None:
        conn, _ = srv.accept()
        f = conn.makefile("rw")
        for k, _line in enumerate(f):
            phase = phases[min(k, len(phases) - 1)]
            f.write(f'{{"state": "idle", "phase": "{phase}", "fault": ""}}\n')
            f.flush()
        conn.close()
        srv.close()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def test_wait_ready_waits_for_the_run_phase_and_refuses_a_halted_controller(
    tmp_path: Path,
) -> None:
    path = tmp_path / "mdi.sock"
    t = _serve_statuses(path, ["booting", "configuring", "enabling", "run"])
    with MdiClient(path, timeout_s=5) as c:
        assert c.wait_ready(timeout_s=5)["phase"] == "run"
    t.join(timeout=5)
    path2 = tmp_path / "mdi2.sock"
    t2 = _serve_statuses(path2, ["configuring", "halted"])
    with MdiClient(path2, timeout_s=5) as c, pytest.raises(MdiError, match="phase 'halted'"):
        c.wait_ready(timeout_s=5)
    t2.join(timeout=5)
