"""Reading, validating and writing calibration measurement files (DESIGN §7 CSV).

One reading a row: ``axis,lateral,pose,reading_mm,repeat`` (header required, columns in any
order, extra columns such as ``q_x_inc,q_y_inc,q_z_inc`` ignored). axis and lateral in {x,y,z},
lateral != axis, pose in {min,iso,max}, reading_mm the indicator's value in mm (positive along
+lateral), repeat a whole number >= 0. Within one (axis, lateral, repeat) the iso reading is the
zero of the max and min readings. Every one of the six configurations must be present, and every
(axis, lateral, repeat) must have its three poses.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ogtool.calib.geometry import AXES, CONFIGURATIONS, POSES, config_label
from ogtool.errors import MeasurementFileError

REQUIRED_COLUMNS = ("axis", "lateral", "pose", "reading_mm", "repeat")

# A dial-indicator reading beyond this (mm) is refused: the travel of a common indicator, and
# far beyond what a few mm of encoder offsets give (DESIGN §7: 3.67 mm at most in Table 7.4).
READING_LIMIT_MM = 20.0


@dataclass(frozen=True)
class Reading:
    """One row of a measurement file; line is its line number in the file (header = 1)."""

    axis: int
    lateral: int
    pose: str
    reading_mm: float
    repeat: int
    line: int


@dataclass(frozen=True)
class Difference:
    """A max or min reading minus the iso reading of its (axis, lateral, repeat)."""

    axis: int
    lateral: int
    pose: str  # "max" or "min"
    repeat: int
    value_mm: float
    line: int


@dataclass(frozen=True)
class Measurements:
    """A validated measurement set."""

    source: str
    readings: tuple[Reading, ...]
    # The drives' home offsets 0x607C while measuring (columns home_offset_{x,y,z}_inc, written by
    # ogtool measure), None when the file has no such columns.
    home_offset_inc: tuple[int, int, int] | None = None

    def repeats(self, axis: int, lateral: int) -> list[int]:
        """Sorted repeat numbers of a configuration."""
        return sorted({r.repeat for r in self.readings if r.axis == axis and r.lateral == lateral})

    def differences(self) -> list[Difference]:
        """Max and min readings relative to their iso zero, in CONFIGURATIONS order."""
        by_key = {(r.axis, r.lateral, r.pose, r.repeat): r for r in self.readings}
        out: list[Difference] = []
        for axis, lateral in CONFIGURATIONS:
            for rep in self.repeats(axis, lateral):
                zero = by_key[(axis, lateral, "iso", rep)].reading_mm
                for pose in ("max", "min"):
                    r = by_key[(axis, lateral, pose, rep)]
                    out.append(Difference(axis, lateral, pose, rep, r.reading_mm - zero, r.line))
        return out

    def mean_difference_mm(self, axis: int, lateral: int, pose: str) -> float:
        """Reading at pose minus iso, averaged over the repeats of a configuration."""
        vals = [
            d.value_mm
            for d in self.differences()
            if d.axis == axis and d.lateral == lateral and d.pose == pose
        ]
        return sum(vals) / len(vals)


def _fail(path: str, line: int | None, what: str) -> MeasurementFileError:
    where = f"{path}:{line}" if line is not None else path
    return MeasurementFileError(f"{where}: {what}")


def _axis(path: str, line: int, field: str, cell: str) -> int:
    v = cell.strip().lower()
    if v not in AXES:
        raise _fail(path, line, f"field {field}: unknown axis label '{cell}' (expected x, y or z)")
    return AXES.index(v)


def parse_rows(path: str, rows: Iterable[Sequence[str]]) -> Measurements:
    """Validate the CSV rows (header first, blank rows skipped); raises MeasurementFileError."""
    numbered = [(n, row) for n, row in enumerate(rows, start=1) if any(c.strip() for c in row)]
    if not numbered:
        raise _fail(path, None, "empty file, expected the header " + ",".join(REQUIRED_COLUMNS))
    head_line, head_row = numbered[0]
    header = [h.strip().lower() for h in head_row]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise _fail(
            path,
            head_line,
            f"header lacks column(s) {', '.join(missing)} (a header "
            f"{','.join(REQUIRED_COLUMNS)} is required, got '{','.join(head_row)}')",
        )
    dup = sorted({h for h in header if header.count(h) > 1 and h in REQUIRED_COLUMNS})
    if dup:
        raise _fail(path, head_line, f"duplicate column(s) {', '.join(dup)} in the header")
    col = {c: header.index(c) for c in REQUIRED_COLUMNS}
    home_cols = [f"home_offset_{a}_inc" for a in AXES]
    has_home = all(c in header for c in home_cols)
    home: tuple[int, int, int] | None = None

    readings: list[Reading] = []
    seen: dict[tuple[int, int, str, int], int] = {}
    for line, row in numbered[1:]:
        if len(row) != len(header):
            raise _fail(path, line, f"{len(row)} fields, the header has {len(header)}")
        axis = _axis(path, line, "axis", row[col["axis"]])
        lateral = _axis(path, line, "lateral", row[col["lateral"]])
        if lateral == axis:
            raise _fail(
                path, line, f"field lateral: '{row[col['lateral']]}' equals the axis (must differ)"
            )
        if has_home:
            cells = [row[header.index(c)].strip() for c in home_cols]
            try:
                values = (int(cells[0]), int(cells[1]), int(cells[2]))
            except ValueError:
                raise _fail(
                    path, line, f"fields home_offset_*_inc: {cells} are not whole numbers"
                ) from None
            if home is None:
                home = values
            elif values != home:
                raise _fail(
                    path,
                    line,
                    f"fields home_offset_*_inc: {list(values)} differ from the first row's "
                    f"{list(home)} (the drives' 0x607C changed while measuring)",
                )
        pose_cell = row[col["pose"]]
        pose = pose_cell.strip().lower()
        if pose not in POSES:
            raise _fail(
                path, line, f"field pose: unknown pose label '{pose_cell}' (expected min, iso, max)"
            )
        cell = row[col["reading_mm"]]
        try:
            value = float(cell)
        except ValueError:
            raise _fail(path, line, f"field reading_mm: '{cell}' is not a number") from None
        if not math.isfinite(value):
            raise _fail(path, line, f"field reading_mm: '{cell}' is not finite")
        if abs(value) > READING_LIMIT_MM:
            raise _fail(
                path,
                line,
                f"field reading_mm: {cell.strip()} mm is out of range (|reading| <= "
                f"{READING_LIMIT_MM:g} mm)",
            )
        rep_cell = row[col["repeat"]].strip()
        if not rep_cell.isdigit():
            raise _fail(
                path, line, f"field repeat: '{row[col['repeat']]}' is not a whole number >= 0"
            )
        repeat = int(rep_cell)
        key = (axis, lateral, pose, repeat)
        if key in seen:
            raise _fail(
                path,
                line,
                f"duplicate reading axis={AXES[axis]} lateral={AXES[lateral]} pose={pose} "
                f"repeat={repeat} (first at line {seen[key]})",
            )
        seen[key] = line
        readings.append(Reading(axis, lateral, pose, value, repeat, line))

    if not readings:
        raise _fail(path, None, "no data rows")
    for axis, lateral in CONFIGURATIONS:
        reps = sorted({r for (a, b, _, r) in seen if a == axis and b == lateral})
        if not reps:
            raise _fail(
                path,
                None,
                f"missing configuration {config_label(axis, lateral)} (axis={AXES[axis]} "
                f"lateral={AXES[lateral]}): each of the six needs min, iso and max readings",
            )
        for rep in reps:
            first = min(
                line for (a, b, _, r), line in seen.items() if (a, b, r) == (axis, lateral, rep)
            )
            for pose in POSES:
                if (axis, lateral, pose, rep) not in seen:
                    zero = " (the zero of that repeat)" if pose == "iso" else ""
                    raise _fail(
                        path,
                        first,
                        f"missing {pose} reading{zero} of axis={AXES[axis]} "
                        f"lateral={AXES[lateral]} repeat={rep}",
                    )
    return Measurements(source=path, readings=tuple(readings), home_offset_inc=home)


def read_measurements(path: Path) -> Measurements:
    """Read and validate a measurement file; raises MeasurementFileError naming row and field."""
    try:
        with path.open(newline="") as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise MeasurementFileError(f"{path}: cannot read: {e.strerror}") from e
    except (UnicodeDecodeError, csv.Error) as e:
        raise MeasurementFileError(f"{path}: not a CSV text file: {e}") from e
    return parse_rows(str(path), rows)


def format_csv(
    readings: Iterable[Reading], extra: Mapping[str, Sequence[str]] | None = None
) -> str:
    """The CSV text of readings (header + rows); extra columns are appended in order given."""
    extra = extra or {}
    lines = [",".join([*REQUIRED_COLUMNS, *extra.keys()])]
    for k, r in enumerate(readings):
        cells = [AXES[r.axis], AXES[r.lateral], r.pose, f"{r.reading_mm:.9f}", str(r.repeat)]
        cells += [values[k] for values in extra.values()]
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"
