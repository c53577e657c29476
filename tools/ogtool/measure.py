"""The calibration measurement (DESIGN §7) run through og-firmware's MDI socket.

For each of the six configurations (moving axis i, lateral j): the machine goes to the isotropic
pose, the dial indicator is mounted at the midpoint of leg i probing along j and zeroed; then, per
repeat, the machine visits iso, max (+150 mm along i) and min (-270 mm along i) and the indicator
is read at each. Every reading is one CSV row (``axis,lateral,pose,reading_mm,repeat``) with the
controller's measured joints at that moment (``q_x_m,q_y_m,q_z_m``) and the raw encoder positions
the drives reported (``q_x_inc,q_y_inc,q_z_inc``, 0x6064), so a calibration can be recomputed
without measuring again. The indicator is read over CANopen (og-plant's node 0x20,
or a real CiA 406-style one: ``--gauge canopen:NODE``) or typed in by the operator
(``--gauge prompt``).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Protocol, TextIO

import can
import canopen

from ogtool.calib.geometry import AXES, CONFIGURATIONS, commanded_pose_m
from ogtool.calib.measurements import Reading, format_csv
from ogtool.errors import OgCanError, OgToolError
from ogtool.mdi import MdiClient
from ogtool.offsets import SDO_TIMEOUT_S

DEFAULT_INDICATOR_EDS = Path(__file__).resolve().parents[2] / "config" / "indicator.eds"
PLACEMENT_INDEX = 0x2100  # sub 1: 0x10 * axis + lateral (og-plant's indicator, docs/drive-sim.md)
PRESET_INDEX = 0x6003
VALUE_INDEX = 0x6004
POSE_ORDER = ("iso", "max", "min")

_BUS_ERRORS = (can.CanError, canopen.SdoAbortedError, canopen.SdoCommunicationError, OSError)


class GaugeError(OgCanError):
    """The indicator could not be mounted, zeroed or read; the message says which and why."""


class Gauge(Protocol):
    """A dial indicator: mounted on a leg for a configuration, zeroed, read in mm."""

    def mount(self, axis: int, lateral: int) -> None: ...

    def zero(self) -> None: ...

    def read_mm(self) -> float: ...

    def close(self) -> None: ...


class CanopenGauge:
    """An indicator on CANopen: placement 0x2100:1, preset 0x6003, value 0x6004 (um)."""

    def __init__(self, network: canopen.Network, node_id: int, eds: Path) -> None:
        self.network = network
        self.node_id = node_id
        try:
            self.node = canopen.RemoteNode(node_id, str(eds))
        except (OSError, ValueError, KeyError) as e:
            raise GaugeError(f"{eds}: cannot load the indicator's EDS: {e}") from e
        self.node.sdo.RESPONSE_TIMEOUT = SDO_TIMEOUT_S
        network.add_node(self.node)

    def _do(self, what: str, fn: Callable[[], object]) -> object:
        try:
            return fn()
        except _BUS_ERRORS as e:
            raise GaugeError(f"indicator node 0x{self.node_id:02X}: {what}: {e}") from e

    def mount(self, axis: int, lateral: int) -> None:
        code = 0x10 * axis + lateral
        self._do(
            f"placement 0x2100:1 = 0x{code:02X}",
            lambda: self.node.sdo.download(PLACEMENT_INDEX, 1, bytes([code])),
        )

    def zero(self) -> None:
        self._do(
            "preset 0x6003 = 0",
            lambda: self.node.sdo.download(PRESET_INDEX, 0, (0).to_bytes(4, "little")),
        )

    def read_mm(self) -> float:
        raw = self._do("read 0x6004", lambda: self.node.sdo.upload(VALUE_INDEX, 0))
        assert isinstance(raw, bytes)
        return int.from_bytes(raw[:4], "little", signed=True) / 1000.0

    def close(self) -> None:
        self.network.disconnect()


class PromptGauge:
    """The operator mounts, zeroes and reads the indicator; readings are typed in mm."""

    def __init__(self, inp: TextIO = sys.stdin, out: TextIO = sys.stderr) -> None:
        self.inp = inp
        self.out = out
        self.where = ""

    def _ask(self, text: str) -> str:
        self.out.write(text)
        self.out.flush()
        line = self.inp.readline()
        if not line:
            raise GaugeError("no more input from the operator")
        return line.strip()

    def mount(self, axis: int, lateral: int) -> None:
        self.where = f"leg {AXES[axis]}, along {AXES[lateral]}"
        self._ask(
            f"Mount the indicator at the midpoint of leg {AXES[axis]}, probing along "
            f"+{AXES[lateral]}; press Enter "
        )

    def zero(self) -> None:
        self._ask("Zero the indicator; press Enter ")

    def read_mm(self) -> float:
        for _ in range(5):
            text = self._ask(f"Reading ({self.where}) in mm: ")
            try:
                value = float(text)
            except ValueError:
                self.out.write(f"not a number: {text!r}\n")
                continue
            if value != value or abs(value) == float("inf"):
                self.out.write(f"not a finite number: {text!r}\n")
                continue
            return value
        raise GaugeError("five unreadable readings in a row: measurement abandoned")

    def close(self) -> None:
        pass


def gcode_for(p_m: list[float] | tuple[float, ...]) -> str:
    """The absolute rapid to a pose (m) in program units (mm)."""
    return "G90 G0 " + " ".join(f"{a.upper()}{v * 1000:.4f}" for a, v in zip(AXES, p_m))


def run_procedure(
    mdi: MdiClient,
    gauge: Gauge,
    repeats: int,
    progress: Callable[[int, int, str], None] | None = None,
) -> tuple[list[Reading], list[list[float]]]:
    """The DESIGN §7 procedure: readings and, at each, the measured joints (m) then the raw
    encoder positions (increments; NaN when not reported). Raises
    OgToolError subclasses; what was measured before a failure is in the exception's
    ``partial`` attribute (readings, joints)."""
    if repeats < 1:
        raise OgToolError(f"--repeats must be at least 1, not {repeats}")
    readings: list[Reading] = []
    joints: list[list[float]] = []
    try:
        st = mdi.status()
        if st.get("phase") != "run" or st.get("state") != "idle" or st.get("fault"):
            raise OgToolError(
                f"og-firmware is not ready for MDI moves: phase {st.get('phase')!r}, state "
                f"{st.get('state')!r}, fault {st.get('fault')!r}"
            )
        total = len(CONFIGURATIONS) * repeats * len(POSE_ORDER)
        iso = gcode_for([0.0, 0.0, 0.0])
        for axis, lateral in CONFIGURATIONS:
            mdi.move(iso)
            gauge.mount(axis, lateral)
            gauge.zero()
            for repeat in range(repeats):
                for pose in POSE_ORDER:
                    mdi.move(gcode_for(commanded_pose_m(axis, pose).tolist()))
                    value = gauge.read_mm()
                    st = mdi.status()
                    q = [float(v) for v in st["q_m"]]
                    q += [float(v) for v in st.get("position_inc", [math.nan] * 3)]
                    line = len(readings) + 2
                    readings.append(Reading(axis, lateral, pose, value, repeat, line))
                    joints.append(q)
                    if progress is not None:
                        label = f"{AXES[axis]}/{AXES[lateral]} repeat {repeat} {pose}"
                        progress(len(readings), total, f"{label}: {value:+.3f} mm")
        mdi.move(iso)
    except OgToolError as e:
        e.partial = (readings, joints)  # type: ignore[attr-defined]
        raise
    return readings, joints


DRIVE_NODES = (1, 2, 3)
HOME_OFFSET_INDEX = 0x607C


def read_home_offsets(network: canopen.Network, eds: Path) -> tuple[int, int, int]:
    """The drives' home offsets 0x607C (increments) now, by SDO: they go into the measurement
    file so that ogtool offsets write adds the calibration to what was in effect."""
    values: list[int] = []
    for n in DRIVE_NODES:
        try:
            node = network.add_node(n, str(eds))
            node.sdo.RESPONSE_TIMEOUT = SDO_TIMEOUT_S
            raw = node.sdo.upload(HOME_OFFSET_INDEX, 0)
        except _BUS_ERRORS as e:
            raise OgCanError(f"drive node {n}: cannot read 0x607C: {e}") from e
        values.append(int.from_bytes(raw[:4], "little", signed=True))
    return values[0], values[1], values[2]


def measurement_csv(
    readings: list[Reading],
    joints: list[list[float]],
    home_offset_inc: tuple[int, int, int] | None = None,
) -> str:
    """The measurement file: DESIGN §7 columns plus the measured joints (m), the raw encoder
    positions (increments, empty when og-firmware did not report them) and, when known, the
    drives' home offsets while measuring."""
    extra = {f"q_{a}_m": [f"{q[k]:.9f}" for q in joints] for k, a in enumerate(AXES)}
    for k, a in enumerate(AXES):
        extra[f"q_{a}_inc"] = [
            "" if len(q) <= 3 + k or math.isnan(q[3 + k]) else str(int(q[3 + k])) for q in joints
        ]
    if home_offset_inc is not None:
        for k, a in enumerate(AXES):
            extra[f"home_offset_{a}_inc"] = [str(home_offset_inc[k])] * len(readings)
    return format_csv(readings, extra)


def progress_bar(done: int, total: int, text: str) -> None:
    """A one-line progress bar on stderr."""
    width = 30
    filled = width * done // total
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done:3d}/{total} {text:40s}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()
