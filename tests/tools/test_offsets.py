"""ogtool offsets against three fake drives on python-can's virtual bus.

The fakes are canopen LocalNodes built from config/drive.eds that behave as og-plant's drives
where it matters: 0x6064 = encoder + 0x607C, the encoder reads q_true - encoder offset
(``[errors] encoder_offset_m``), 0x1010:1 "save" keeps the saved 0x607C. Failures are injected
per node (an aborting 0x607C write or save, a wrong read-back, a drive that ignores 0x607C).
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import canopen
import pytest

from ogtool.cli import main
from ogtool.errors import OffsetsBusError, OffsetsError, ResultFileError
from ogtool.offsets import (
    SAVE_SIGNATURE,
    Drives,
    load_result,
    read_states,
    write_offsets,
)

ROOT = Path(__file__).resolve().parents[2]
EDS = ROOT / "config" / "drive.eds"
INC_PER_M = 960_000
SWITCH_ON_DISABLED = 0x4250
OPERATION_ENABLED = 0x1237
_channels = itertools.count()


class FakeDrive:
    """One og-plant-like drive on the virtual bus."""

    def __init__(
        self,
        network: canopen.Network,
        node_id: int,
        q_true_m: float,
        encoder_offset_m: float,
        home_offset_inc: int = 0,
        statusword: int = SWITCH_ON_DISABLED,
    ) -> None:
        self.node = canopen.LocalNode(node_id, str(EDS))
        network.add_node(self.node)
        self.encoder_inc = round((q_true_m - encoder_offset_m) * INC_PER_M)
        self.q_true_inc = round(q_true_m * INC_PER_M)
        self.writes: list[tuple[int, int, int]] = []  # (index, sub, value) accepted
        self.saved_home: int | None = None
        self.abort_home_write: int | None = None  # abort code for a 0x607C write
        self.abort_store: int | None = None  # abort code for 0x1010:1
        self.readback_skew = 0  # added to 0x607C when read, once it has been written
        self.applies_home = True  # 0x6064 includes 0x607C
        self._put(0x607C, home_offset_inc)
        self._put(0x6041, statusword, size=2)
        self.node.add_read_callback(self._on_read)
        self.node.add_write_callback(self._on_write)

    def _put(self, index: int, value: int, size: int = 4) -> None:
        self.node.data_store.setdefault(index, {})[0] = value.to_bytes(size, "little", signed=True)

    @property
    def home(self) -> int:
        return int.from_bytes(self.node.data_store[0x607C][0], "little", signed=True)

    @property
    def position(self) -> int:
        return self.encoder_inc + (self.home if self.applies_home else 0)

    def _on_read(self, index: int, subindex: int, od: Any) -> int | None:
        if index == 0x6064:
            return self.position
        if index == 0x607C and self.readback_skew and self.home_writes():
            return self.home + self.readback_skew
        return None

    def _on_write(self, index: int, subindex: int, od: Any, data: bytes) -> None:
        value = int.from_bytes(data, "little", signed=index == 0x607C)
        if index == 0x607C and self.abort_home_write is not None:
            raise canopen.SdoAbortedError(self.abort_home_write)
        if index == 0x1010:
            if self.abort_store is not None:
                raise canopen.SdoAbortedError(self.abort_store)
            if value != SAVE_SIGNATURE:
                raise canopen.SdoAbortedError(0x08000020)
            self.saved_home = self.home
        self.writes.append((index, subindex, value))

    def home_writes(self) -> list[int]:
        return [v for i, _, v in self.writes if i == 0x607C]


class Rig:
    """The fake drives on one network, the tool's Drives on another, same virtual channel."""

    def __init__(self) -> None:
        self.channel = f"ogtool-offsets-{next(_channels)}"
        self.drive_net = canopen.Network()
        self.tool_net = canopen.Network()
        for net in (self.drive_net, self.tool_net):
            net.NOTIFIER_CYCLE = 0.02  # a quick disconnect
            net.connect(interface="virtual", channel=self.channel)
        self.fakes: dict[int, FakeDrive] = {}

    def add(self, node_id: int, q_true_m: float, offset_m: float, **kw: Any) -> FakeDrive:
        self.fakes[node_id] = FakeDrive(self.drive_net, node_id, q_true_m, offset_m, **kw)
        return self.fakes[node_id]

    def drives(self, timeout_s: float = 1.0) -> Drives:
        return Drives(self.tool_net, EDS, timeout_s)

    def close(self) -> None:
        self.tool_net.disconnect()
        self.drive_net.disconnect()


# The plant's encoder offsets (m) and the calibration's result for them: offsets_inc = Δρ in
# increments. True joints at the isotropic pose.
PLANT_OFFSETS_M = (3.0e-3, -2.0e-3, 1.0e-3)
Q_TRUE_M = (0.775 + 3.0e-3, 0.775 - 2.0e-3, 0.775 + 1.0e-3)


def result_json(**over: Any) -> dict[str, Any]:
    r: dict[str, Any] = {
        "method": "nonlinear",
        "offsets_m": list(PLANT_OFFSETS_M),
        "offsets_inc": [round(v * INC_PER_M) for v in PLANT_OFFSETS_M],
        "sigma_m": [1e-6, 1e-6, 1e-6],
    }
    r.update(over)
    return r


def write_result(tmp_path: Path, data: object, name: str = "result.json") -> Path:
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else json.dumps(data))
    return p


@pytest.fixture
def rig() -> Iterator[Rig]:
    r = Rig()
    for n in (1, 2, 3):
        r.add(n, Q_TRUE_M[n - 1], PLANT_OFFSETS_M[n - 1])
    yield r
    r.close()


def test_write_sets_home_offsets_so_position_actual_is_the_true_joint(
    rig: Rig, tmp_path: Path
) -> None:
    result = load_result(write_result(tmp_path, result_json()))
    lines: list[str] = []
    changes = write_offsets(rig.drives(), result, log=lines.append)
    assert [c.after_inc for c in changes] == [2880, -1920, 960]
    for n, f in rig.fakes.items():
        assert f.home == result.offsets_inc[n - 1]
        assert f.saved_home == result.offsets_inc[n - 1]
        # 0x6064 = q_true - offset + 0x607C = q_true (to the increment)
        assert f.position == f.q_true_inc
    assert "node 2 (y): 0x607C +0 -> -1920 inc (-1920 inc, -2.0000 mm)" in lines
    assert "written and stored" in lines[-1]
    states = read_states(rig.drives())
    assert [s.home_offset_inc for s in states] == [2880, -1920, 960]


def test_no_store_writes_without_saving(rig: Rig, tmp_path: Path) -> None:
    result = load_result(write_result(tmp_path, result_json()))
    write_offsets(rig.drives(), result, store=False, log=lambda s: None)
    assert all(f.home == result.offsets_inc[n - 1] for n, f in rig.fakes.items())
    assert all(f.saved_home is None for f in rig.fakes.values())


def test_read_prints_home_offsets_positions_and_states(
    rig: Rig, capsys: pytest.CaptureFixture[str]
) -> None:
    rig.fakes[2]._put(0x607C, 480)
    rc = main(["offsets", "read", "--can", rig.channel, "--interface", "virtual"])
    out = capsys.readouterr().out.splitlines()
    assert rc == 0
    assert len(out) == 3
    y = rig.fakes[2]
    assert out[1].startswith("node 2 (y): 0x607C      +480 inc (+0.5000 mm), 0x6064 ")
    assert f"0x6064 {y.position:+9d} inc" in out[1]
    assert out[1].endswith("switch on disabled (0x6041 = 0x4250)")


def test_refused_while_a_drive_is_in_operation_enabled_and_nothing_written(
    rig: Rig, tmp_path: Path
) -> None:
    rig.fakes[2]._put(0x6041, OPERATION_ENABLED, size=2)
    result = load_result(write_result(tmp_path, result_json()))
    with pytest.raises(OffsetsError) as e:
        write_offsets(rig.drives(), result, log=lambda s: None)
    msg = str(e.value)
    assert "node 2 (y) is in operation enabled (0x6041 = 0x1237)" in msg
    assert "nothing written" in msg
    assert all(f.writes == [] for f in rig.fakes.values())


def test_aborted_write_on_node_2_restores_node_1_and_names_the_abort(
    rig: Rig, tmp_path: Path
) -> None:
    # Previous offsets in place, the result records them: the targets are previous + Δρ.
    previous = [100, -200, 300]
    for n, f in rig.fakes.items():
        f._put(0x607C, previous[n - 1])
    rig.fakes[2].abort_home_write = 0x06090030
    result = load_result(write_result(tmp_path, result_json(home_offset_inc=previous)))
    with pytest.raises(OffsetsBusError) as e:
        write_offsets(rig.drives(), result, log=lambda s: None)
    msg = str(e.value)
    assert msg.startswith("failed: node 2 (y): writing 0x607C home offset = -2120: ")
    assert "SDO abort 0x06090030 (Value range of parameter exceeded)" in msg
    assert "restored 0x607C on node 1 (x) to 100" in msg
    assert isinstance(e.value.__cause__, canopen.SdoAbortedError)
    assert rig.fakes[1].home_writes() == [100 + 2880, 100]
    assert rig.fakes[2].home_writes() == []  # refused: nothing to restore
    assert rig.fakes[3].writes == []
    assert [f.home for f in rig.fakes.values()] == previous
    assert all(f.saved_home is None for f in rig.fakes.values())


def test_read_back_mismatch_on_node_2_restores_nodes_1_and_2(rig: Rig, tmp_path: Path) -> None:
    rig.fakes[2].readback_skew = 1
    result = load_result(write_result(tmp_path, result_json()))
    with pytest.raises(OffsetsBusError) as e:
        write_offsets(rig.drives(), result, log=lambda s: None)
    msg = str(e.value)
    assert "node 2 (y): read back 0x607C = -1919, wrote -1920" in msg
    assert "restored 0x607C on node 1 (x) to 0" in msg
    # node 2's restore reads back 1 (the skew): reported, not hidden
    assert "RESTORE FAILED: node 2 (y) reads back 0x607C = 1 instead of 0" in msg
    assert rig.fakes[1].home_writes() == [2880, 0]
    assert rig.fakes[2].home_writes() == [-1920, 0]
    assert rig.fakes[2].home == 0
    assert rig.fakes[3].writes == []


def test_store_failure_on_node_3_restores_all_and_saves_the_previous_again(
    rig: Rig, tmp_path: Path
) -> None:
    rig.fakes[3].abort_store = 0x08000020
    result = load_result(write_result(tmp_path, result_json()))
    with pytest.raises(OffsetsBusError) as e:
        write_offsets(rig.drives(), result, log=lambda s: None)
    msg = str(e.value)
    assert 'node 3 (z): writing 0x1010:1 store parameters = 0x65766173 ("save")' in msg
    assert "0x08000020" in msg
    assert (
        "restored 0x607C on node 1 (x) to 0 (saved again), node 2 (y) to 0 (saved again),"
        " node 3 (z) to 0" in msg
    )
    assert "RESTORE FAILED" not in msg
    assert [f.home for f in rig.fakes.values()] == [0, 0, 0]
    assert [f.saved_home for f in rig.fakes.values()] == [0, 0, None]


def test_drive_that_ignores_the_home_offset_is_detected_and_restored(
    rig: Rig, tmp_path: Path
) -> None:
    rig.fakes[1].applies_home = False
    result = load_result(write_result(tmp_path, result_json()))
    with pytest.raises(OffsetsBusError) as e:
        write_offsets(rig.drives(), result, log=lambda s: None)
    assert "node 1 (x): 0x6064 moved +0 inc for a 0x607C change of +2880 inc" in str(e.value)
    assert rig.fakes[1].home == 0
    assert rig.fakes[2].writes == []


def test_dry_run_prints_the_plan_and_writes_nothing(
    rig: Rig, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_result(tmp_path, result_json())
    rc = main(
        ["offsets", "write", str(path), "--dry-run", "--can", rig.channel, "--interface", "virtual"]
    )
    out = capsys.readouterr().out
    assert rc == 0
    assert "node 1 (x): 0x607C +0 -> +2880 inc (+2880 inc, +3.0000 mm)" in out
    assert "node 3 (z): 0x607C +0 -> +960 inc (+960 inc, +1.0000 mm)" in out
    assert "dry run" in out and "nothing written" in out
    assert all(f.writes == [] for f in rig.fakes.values())


def test_existing_offsets_need_a_base_relative_adds_absolute_replaces(
    rig: Rig, tmp_path: Path
) -> None:
    for f in rig.fakes.values():
        f._put(0x607C, 960)
    result = load_result(write_result(tmp_path, result_json()))
    with pytest.raises(OffsetsError) as e:
        write_offsets(rig.drives(), result, log=lambda s: None)
    assert "--relative" in str(e.value) and "--absolute" in str(e.value)
    assert all(f.writes == [] for f in rig.fakes.values())
    write_offsets(rig.drives(), result, base="relative", store=False, log=lambda s: None)
    assert [f.home for f in rig.fakes.values()] == [960 + 2880, 960 - 1920, 960 + 960]
    write_offsets(rig.drives(), result, base="absolute", store=False, log=lambda s: None)
    assert [f.home for f in rig.fakes.values()] == [2880, -1920, 960]


def test_recorded_home_offsets_make_a_second_write_change_nothing(rig: Rig, tmp_path: Path) -> None:
    result = load_result(write_result(tmp_path, result_json(home_offset_inc=[0, 0, 0])))
    write_offsets(rig.drives(), result, log=lambda s: None)
    write_offsets(rig.drives(), result, log=lambda s: None)
    assert [f.home for f in rig.fakes.values()] == [2880, -1920, 960]


def test_a_silent_drive_fails_the_read_and_nothing_is_written(tmp_path: Path) -> None:
    r = Rig()
    try:
        for n in (1, 2):
            r.add(n, Q_TRUE_M[n - 1], PLANT_OFFSETS_M[n - 1])
        result = load_result(write_result(tmp_path, result_json()))
        with pytest.raises(OffsetsBusError) as e:
            write_offsets(r.drives(timeout_s=0.1), result, log=lambda s: None)
        assert str(e.value).startswith("node 3 (z): reading 0x607C home offset: no valid SDO")
        assert isinstance(e.value.__cause__, canopen.SdoCommunicationError)
        assert all(f.writes == [] for f in r.fakes.values())
    finally:
        r.close()


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        ("{", ":1:2: not JSON"),
        ("[1, 2]", "expected a JSON object"),
        (result_json(method=None), "method = null"),
        ({k: v for k, v in result_json().items() if k != "method"}, "missing field 'method'"),
        (
            {k: v for k, v in result_json().items() if k != "offsets_inc"},
            "missing field 'offsets_inc'",
        ),
        (result_json(offsets_m=[0.003, 0.001]), "offsets_m = [0.003, 0.001]: expected a list"),
        (
            '{"method": "x", "offsets_m": [0.003, NaN, 0.001], "offsets_inc": [2880, 0, 960]}',
            "offsets_m[1] (y) = NaN: not a finite number",
        ),
        (result_json(offsets_m=[0.003, "1", 0.001]), 'offsets_m[1] (y) = "1": not a number'),
        (result_json(offsets_m=[0.3, -0.002, 0.001]), "offsets_m[0] (x) = 0.3: implausible"),
        (
            result_json(offsets_inc=[2880, -1920.5, 960]),
            "offsets_inc[1] (y) = -1920.5: not an integer",
        ),
        (result_json(offsets_inc=[2880, True, 960]), "offsets_inc[1] (y) = true: not an integer"),
        (
            result_json(offsets_inc=[2880, -1920, 2**31]),
            "offsets_inc[2] (z) = 2147483648: outside INT32",
        ),
        (
            result_json(offsets_m=[0.049, -0.002, 0.001], offsets_inc=[48001, -1920, 960]),
            "offsets_inc[0] (x) = 48001: implausible",
        ),
        (
            result_json(offsets_inc=[-2880, -1920, 960]),
            "offsets_inc[0] (x) = -2880: disagrees with offsets_m[0] = 0.003 m",
        ),
        (
            result_json(home_offset_inc=[0, 0.5, 0]),
            "home_offset_inc[1] (y) = 0.5: not an integer",
        ),
    ],
)
def test_bad_result_file_is_rejected_naming_the_field_and_nothing_is_written(
    rig: Rig, tmp_path: Path, capsys: pytest.CaptureFixture[str], content: object, expected: str
) -> None:
    path = write_result(tmp_path, content)
    with pytest.raises(ResultFileError) as e:
        load_result(path)
    assert str(e.value).startswith(str(path))
    assert expected in str(e.value)
    rc = main(["offsets", "write", str(path), "--can", rig.channel, "--interface", "virtual"])
    assert rc == 1
    assert expected in capsys.readouterr().err
    assert all(f.writes == [] for f in rig.fakes.values())


def test_missing_result_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ResultFileError) as e:
        load_result(tmp_path / "absent.json")
    assert "absent.json: cannot read" in str(e.value)
