"""ogtool offsets: the encoder-offset correction in the drives' home offsets 0x607C.

Usage and conventions: docs/offsets.md.

``read`` prints each drive's 0x607C, 0x6064 and CiA 402 state; ``write RESULT.json`` puts the
offsets of an ``ogtool calibrate`` result into the three drives by SDO, all or nothing.

Sign convention. A drive reports 0x6064 = encoder + 0x607C, and the calibration's offset is
Δρ = true joint - the joint the controller believes (= 0x6064 at the measurement). og-plant's
encoder gives q_true - offset (``[errors] encoder_offset_m``), so with home offset h the
controller believes q_true - offset + h, and the calibration measures Δρ = offset - h. The new
home offset that makes 0x6064 the true joint is h + Δρ: the offsets are *added* to the home
offsets that were in effect when the machine was measured (the base). The base is, in order:
``--absolute`` 0; ``--relative`` the drives' current 0x607C; the result's optional
``home_offset_inc``; 0 when every drive's 0x607C is 0 now; otherwise the write is refused as
ambiguous (a second ``write`` of the same result would otherwise double the correction).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import canopen

from ogtool.errors import OffsetsBusError, OffsetsError, ResultFileError

AXES = ("x", "y", "z")
NODES = (1, 2, 3)
DEFAULT_EDS = Path(__file__).resolve().parents[2] / "config" / "drive.eds"
DEFAULT_INC_PER_MM = 960.0  # DESIGN §3, annex V
MAX_OFFSET_M = 0.050  # beyond this an offset is not a calibration result
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
SAVE_SIGNATURE = 0x65766173  # "save", little-endian ASCII (CiA 301 0x1010)
# After a write, 0x6064 must have moved by the change of 0x607C within this (the machine is at
# rest: no drive is enabled), or the drive does not apply its home offset to position actual.
POSITION_TOLERANCE_INC = 2

HOME_OFFSET = (0x607C, "0x607C home offset")
POSITION = (0x6064, "0x6064 position actual")
STATUSWORD = (0x6041, "0x6041 statusword")
STORE = (0x1010, "0x1010:1 store parameters")

# CiA 402 states by statusword pattern: (mask, value, name, energised). Energised drives (torque
# applied or their own stop loop running) refuse a write.
_STATES = (
    (0x4F, 0x00, "not ready to switch on", False),
    (0x4F, 0x40, "switch on disabled", False),
    (0x6F, 0x21, "ready to switch on", False),
    (0x6F, 0x23, "switched on", False),
    (0x6F, 0x27, "operation enabled", True),
    (0x6F, 0x07, "quick stop active", True),
    (0x4F, 0x0F, "fault reaction active", True),
    (0x4F, 0x08, "fault", False),
)


def node_label(node: int) -> str:
    """``node 2 (y)``."""
    return f"node {node} ({AXES[node - 1]})"


def drive_state(statusword: int) -> tuple[str, bool]:
    """The CiA 402 state name of a statusword and whether the drive is energised."""
    for mask, value, name, energised in _STATES:
        if statusword & mask == value:
            return name, energised
    return f"unknown state (0x{statusword:04X})", True


# ---- RESULT.json ------------------------------------------------------------------------------


@dataclass(frozen=True)
class CalibrationOffsets:
    """The offsets of a validated RESULT.json (ogtool calibrate)."""

    path: Path
    method: str
    offsets_m: tuple[float, float, float]
    offsets_inc: tuple[int, int, int]
    # the drives' 0x607C while the machine was measured, when the result records it
    home_offset_inc: tuple[int, int, int] | None


def _field_error(path: Path, field: str, value: object, reason: str) -> ResultFileError:
    return ResultFileError(f"{path}: {field} = {json.dumps(value)}: {reason}; nothing written")


def _triple(path: Path, data: dict[str, Any], field: str) -> list[Any]:
    if field not in data:
        raise ResultFileError(f"{path}: missing field '{field}'; nothing written")
    v = data[field]
    if not isinstance(v, list) or len(v) != 3:
        raise _field_error(path, field, v, "expected a list of three values (x, y, z)")
    return v


def _int32(path: Path, field: str, v: object) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _field_error(path, field, v, "not an integer")
    if not INT32_MIN <= v <= INT32_MAX:
        raise _field_error(path, field, v, "outside INT32 (0x607C is an INT32)")
    return v


def load_result(path: Path, inc_per_mm: float = DEFAULT_INC_PER_MM) -> CalibrationOffsets:
    """Read and validate RESULT.json: ``method`` (text), ``offsets_m`` (three finite numbers, m,
    each within ±50 mm), ``offsets_inc`` (three INT32 integers within ±50 mm and within 1
    increment of offsets_m * inc_per_mm) and the optional ``home_offset_inc`` (three INT32).
    Raises ResultFileError naming the file, the field and the value."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ResultFileError(f"{path}: cannot read: {e.strerror or e}; nothing written") from e
    try:
        data = json.loads(text)  # NaN and Infinity parse as floats, refused below
    except json.JSONDecodeError as e:
        raise ResultFileError(
            f"{path}:{e.lineno}:{e.colno}: not JSON: {e.msg}; nothing written"
        ) from e
    if not isinstance(data, dict):
        raise ResultFileError(f"{path}: expected a JSON object; nothing written")
    if "method" not in data:
        raise ResultFileError(f"{path}: missing field 'method'; nothing written")
    method = data["method"]
    if not isinstance(method, str) or not method:
        raise _field_error(path, "method", method, "expected the name of the method")

    per_m = inc_per_mm * 1e3
    offsets_m: list[float] = []
    for i, v in enumerate(_triple(path, data, "offsets_m")):
        field = f"offsets_m[{i}] ({AXES[i]})"
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise _field_error(path, field, v, "not a number")
        if not math.isfinite(v):
            raise _field_error(path, field, v, "not a finite number")
        if abs(v) > MAX_OFFSET_M:
            raise _field_error(
                path, field, v, f"implausible offset (beyond ±{MAX_OFFSET_M * 1e3:g} mm)"
            )
        offsets_m.append(float(v))
    offsets_inc: list[int] = []
    for i, v in enumerate(_triple(path, data, "offsets_inc")):
        field = f"offsets_inc[{i}] ({AXES[i]})"
        n = _int32(path, field, v)
        if abs(n) > MAX_OFFSET_M * per_m:
            raise _field_error(
                path, field, v, f"implausible offset (beyond ±{MAX_OFFSET_M * 1e3:g} mm)"
            )
        if abs(n - offsets_m[i] * per_m) > 1.0:
            raise _field_error(
                path,
                field,
                v,
                f"disagrees with offsets_m[{i}] = {offsets_m[i]!r} m at {inc_per_mm:g} inc/mm "
                f"({offsets_m[i] * per_m:.1f} inc)",
            )
        offsets_inc.append(n)
    home: tuple[int, int, int] | None = None
    if "home_offset_inc" in data:
        h = [
            _int32(path, f"home_offset_inc[{i}] ({AXES[i]})", v)
            for i, v in enumerate(_triple(path, data, "home_offset_inc"))
        ]
        home = (h[0], h[1], h[2])
    return CalibrationOffsets(
        path,
        method,
        (offsets_m[0], offsets_m[1], offsets_m[2]),
        (offsets_inc[0], offsets_inc[1], offsets_inc[2]),
        home,
    )


# ---- the drives -------------------------------------------------------------------------------


def _reason(e: BaseException) -> str:
    if isinstance(e, canopen.SdoAbortedError):
        text = canopen.SdoAbortedError.CODES.get(e.code, "unknown abort code")
        return f"SDO abort 0x{e.code:08X} ({text})"
    if isinstance(e, canopen.SdoCommunicationError):
        return f"no valid SDO response ({e})"
    return f"CAN error ({e})"


_BUS_ERRORS = (can.CanError, canopen.SdoAbortedError, canopen.SdoCommunicationError, OSError)


class _StepError(Exception):
    """One SDO step failed: what, and whether the object may have been changed."""

    def __init__(self, message: str, maybe_written: bool, cause: BaseException | None) -> None:
        super().__init__(message)
        self.message = message
        self.maybe_written = maybe_written
        self.cause = cause


@dataclass(frozen=True)
class DriveState:
    """What ``read`` shows of one drive."""

    node: int
    home_offset_inc: int
    position_inc: int
    statusword: int
    store_on_command: bool  # 0x1010:1 bit 0: the drive saves its parameters on command

    @property
    def state(self) -> str:
        return drive_state(self.statusword)[0]

    @property
    def energised(self) -> bool:
        return drive_state(self.statusword)[1]


# The SDO response timeout of ogtool's requests to the drives (python canopen's default, 0.3 s,
# is shorter than the stalls of a loaded HIL guest).
SDO_TIMEOUT_S = 1.0


class Drives:
    """The three drives (nodes 1, 2, 3) as canopen RemoteNodes from the drive EDS on a network."""

    def __init__(
        self, network: canopen.Network, eds: Path = DEFAULT_EDS, timeout_s: float = SDO_TIMEOUT_S
    ) -> None:
        if not eds.is_file():
            raise OffsetsError(f"{eds}: no such EDS file (the drives' object dictionary)")
        self.network = network
        self.nodes: dict[int, canopen.RemoteNode] = {}
        for n in NODES:
            node = canopen.RemoteNode(n, str(eds))
            node.sdo.RESPONSE_TIMEOUT = timeout_s
            network.add_node(node)
            self.nodes[n] = node

    def _get(self, n: int, obj: tuple[int, str], sub: int | None = None) -> int:
        try:
            var = self.nodes[n].sdo[obj[0]]
            return int((var[sub] if sub is not None else var).raw)
        except _BUS_ERRORS as e:
            raise _StepError(f"{node_label(n)}: reading {obj[1]}: {_reason(e)}", False, e) from e

    def _set(
        self, n: int, obj: tuple[int, str], value: int, sub: int | None = None, shown: str = ""
    ) -> None:
        try:
            var = self.nodes[n].sdo[obj[0]]
            (var[sub] if sub is not None else var).raw = value
        except _BUS_ERRORS as e:
            # An abort means the drive refused the value; a lost answer may hide a done write.
            refused = isinstance(e, canopen.SdoAbortedError)
            raise _StepError(
                f"{node_label(n)}: writing {obj[1]} = {shown or value}: {_reason(e)}",
                not refused,
                e,
            ) from e

    def state(self, n: int) -> DriveState:
        return DriveState(
            n,
            self._get(n, HOME_OFFSET),
            self._get(n, POSITION),
            self._get(n, STATUSWORD),
            bool(self._get(n, STORE, 1) & 1),
        )

    def home_offset(self, n: int) -> int:
        return self._get(n, HOME_OFFSET)

    def position(self, n: int) -> int:
        return self._get(n, POSITION)

    def set_home_offset(self, n: int, value: int) -> None:
        self._set(n, HOME_OFFSET, value)

    def store(self, n: int) -> None:
        self._set(n, STORE, SAVE_SIGNATURE, sub=1, shown='0x65766173 ("save")')


# What ogtool listens to: SDO responses (0x580 + node), heartbeats (0x700 + node) and EMCY / SYNC
# (0x080 + node). The cyclic PDOs of a running machine (0x180-0x4FF: thousands of frames a second
# at 1 ms) are filtered out by the CAN controller or the kernel: a Python receive thread that must
# read through them falls behind (seconds, inside User-Mode Linux) and an SDO response behind
# them comes too late.
CAN_FILTERS = [
    {"can_id": 0x580, "can_mask": 0x780, "extended": False},
    {"can_id": 0x700, "can_mask": 0x780, "extended": False},
    {"can_id": 0x080, "can_mask": 0x780, "extended": False},
]


def open_network(channel: str, interface: str = "socketcan") -> canopen.Network:
    """A connected canopen network on a python-can interface, receiving only what ogtool uses
    (CAN_FILTERS); OffsetsBusError when it cannot."""
    network = canopen.Network()
    network.NOTIFIER_CYCLE = 0.1  # the receive thread stops within this at disconnect
    try:
        network.connect(interface=interface, channel=channel, can_filters=CAN_FILTERS)
    except _BUS_ERRORS as e:
        raise OffsetsBusError(f"cannot open CAN interface {channel} ({interface}): {e}") from e
    return network


def _mm(inc: int, inc_per_mm: float) -> str:
    return f"{inc / inc_per_mm:+.4f} mm"


def read_states(drives: Drives) -> list[DriveState]:
    """Every drive's state; OffsetsBusError naming the node and object on a failure."""
    try:
        return [drives.state(n) for n in NODES]
    except _StepError as e:
        raise OffsetsBusError(e.message) from e.cause


def format_states(states: Sequence[DriveState], inc_per_mm: float = DEFAULT_INC_PER_MM) -> str:
    """One line per drive: home offset and position actual (inc and mm), CiA 402 state."""
    lines = []
    for s in states:
        home = f"0x607C {s.home_offset_inc:+9d} inc ({_mm(s.home_offset_inc, inc_per_mm)})"
        pos = f"0x6064 {s.position_inc:+9d} inc ({_mm(s.position_inc, inc_per_mm)})"
        state = f"{s.state} (0x6041 = 0x{s.statusword:04X})"
        lines.append(f"{node_label(s.node)}: {home}, {pos}, {state}")
    return "\n".join(lines)


@dataclass(frozen=True)
class Change:
    """One drive's planned 0x607C change."""

    node: int
    before_inc: int
    after_inc: int


def plan(
    result: CalibrationOffsets, states: Sequence[DriveState], base: str = "auto"
) -> list[Change]:
    """The new home offsets: base + offsets_inc per drive (module docstring). base is "auto",
    "relative" (the drives' 0x607C now) or "absolute" (0). OffsetsError when auto cannot tell
    the base or a target leaves INT32."""
    current = [s.home_offset_inc for s in states]
    if base == "absolute":
        bases = [0, 0, 0]
    elif base == "relative":
        bases = current
    elif base != "auto":
        raise ValueError(f"base must be auto, relative or absolute, not {base!r}")
    elif result.home_offset_inc is not None:
        bases = list(result.home_offset_inc)
    elif all(c == 0 for c in current):
        bases = [0, 0, 0]
    else:
        now = ", ".join(f"{node_label(s.node)} {s.home_offset_inc:+d}" for s in states)
        raise OffsetsError(
            f"refused: the drives already hold home offsets ({now}) and {result.path} does not"
            " record the home offsets in effect when the machine was measured: give --relative"
            " if it was measured with the offsets now in the drives (the correction is added),"
            " --absolute if it was measured with none (the offsets replace them); nothing written"
        )
    changes = []
    for i, s in enumerate(states):
        target = bases[i] + result.offsets_inc[i]
        if not INT32_MIN <= target <= INT32_MAX:
            raise OffsetsError(
                f"refused: {node_label(s.node)}: 0x607C {bases[i]} + {result.offsets_inc[i]} ="
                f" {target} leaves INT32; nothing written"
            )
        changes.append(Change(s.node, s.home_offset_inc, target))
    return changes


def write_offsets(
    drives: Drives,
    result: CalibrationOffsets,
    *,
    store: bool = True,
    dry_run: bool = False,
    base: str = "auto",
    inc_per_mm: float = DEFAULT_INC_PER_MM,
    log: Callable[[str], None] = print,
) -> list[Change]:
    """Write the result's offsets into the three drives' 0x607C, read them back, then (store)
    save with 0x1010:1 "save" and verify; all or nothing. Refused (OffsetsError, nothing
    written) while a drive is energised (operation enabled, quick stop or fault reaction
    active), when a drive cannot save on command (store), or when plan() refuses. On any failure
    the previous 0x607C is written back (and saved again where a save had happened) on every
    drive that may have changed, and OffsetsBusError says what failed and what was restored."""
    states = read_states(drives)
    busy = [s for s in states if s.energised]
    if busy:
        which = ", ".join(
            f"{node_label(s.node)} is in {s.state} (0x6041 = 0x{s.statusword:04X})" for s in busy
        )
        raise OffsetsError(
            f"refused: {which}; disable the drives (stop og-firmware) first; nothing written"
        )
    if store:
        cannot = [s for s in states if not s.store_on_command]
        if cannot:
            which = ", ".join(node_label(s.node) for s in cannot)
            raise OffsetsError(
                f"refused: {which}: 0x1010:1 bit 0 clear, the drive does not save on command;"
                " use --no-store to write without saving; nothing written"
            )
    changes = plan(result, states, base)
    positions = {s.node: s.position_inc for s in states}
    for c in changes:
        delta = c.after_inc - c.before_inc
        log(
            f"{node_label(c.node)}: 0x607C {c.before_inc:+d} -> {c.after_inc:+d} inc"
            f" ({delta:+d} inc, {_mm(delta, inc_per_mm)})"
        )
    if dry_run:
        log(f"dry run ({result.method} result {result.path}): nothing written")
        return changes

    written: list[Change] = []  # drives whose 0x607C may have changed
    saved: list[int] = []
    try:
        for c in changes:
            try:
                drives.set_home_offset(c.node, c.after_inc)
            except _StepError as e:
                if e.maybe_written:
                    written.append(c)
                raise
            written.append(c)
            back = drives.home_offset(c.node)
            if back != c.after_inc:
                raise _StepError(
                    f"{node_label(c.node)}: read back 0x607C = {back}, wrote {c.after_inc}",
                    True,
                    None,
                )
            moved = drives.position(c.node) - positions[c.node]
            if abs(moved - (c.after_inc - c.before_inc)) > POSITION_TOLERANCE_INC:
                raise _StepError(
                    f"{node_label(c.node)}: 0x6064 moved {moved:+d} inc for a 0x607C change of"
                    f" {c.after_inc - c.before_inc:+d} inc: the drive does not apply its home"
                    " offset to position actual",
                    True,
                    None,
                )
        if store:
            for c in changes:
                try:
                    drives.store(c.node)
                except _StepError as e:
                    if e.maybe_written:
                        saved.append(c.node)
                    raise
                saved.append(c.node)
            for c in changes:
                back = drives.home_offset(c.node)
                if back != c.after_inc:
                    raise _StepError(
                        f"{node_label(c.node)}: after the save 0x607C reads {back}, wrote"
                        f" {c.after_inc}",
                        True,
                        None,
                    )
    except _StepError as failure:
        restored = _roll_back(drives, written, saved)
        raise OffsetsBusError(f"failed: {failure.message}; {restored}") from failure.cause
    what = 'written and stored (0x1010:1 "save")' if store else "written, not stored"
    log(f"home offsets {what} on nodes 1 2 3 ({result.method} result {result.path})")
    return changes


def _roll_back(drives: Drives, written: Sequence[Change], saved: Sequence[int]) -> str:
    """Put the previous 0x607C back on every drive that may have changed (and save again where a
    save had happened); the sentence saying what was done and what could not be."""
    if not written:
        return "nothing had been changed"
    done: list[str] = []
    problems: list[str] = []
    for c in reversed(written):
        try:
            drives.set_home_offset(c.node, c.before_inc)
            back = drives.home_offset(c.node)
            if back != c.before_inc:
                problems.append(
                    f"{node_label(c.node)} reads back 0x607C = {back} instead of {c.before_inc}"
                )
                continue
            if c.node in saved:
                drives.store(c.node)
            again = " (saved again)" if c.node in saved else ""
            done.append(f"{node_label(c.node)} to {c.before_inc}{again}")
        except _StepError as e:
            problems.append(e.message)
    text = "restored 0x607C on " + ", ".join(reversed(done)) if done else "restored nothing"
    if problems:
        text += "; RESTORE FAILED: " + "; ".join(problems) + " (check the drives by hand)"
    return text
