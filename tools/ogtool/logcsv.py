"""Reading the controller's CSV logs (og-sim, og-firmware) into named float columns."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ogtool.errors import OgToolError

Columns = dict[str, npt.NDArray[np.float64]]


def read_log(path: Path, required: Sequence[str]) -> Columns:
    """Read a CSV log with a header row; every cell must be a finite number.

    Raises OgToolError naming the file, the row and the column of the first problem, or the
    required columns that are missing.
    """
    try:
        with path.open(newline="") as f:
            reader = csv.reader(f)
            try:
                header = next(reader)
            except StopIteration:
                raise OgToolError(f"{path}: empty file, expected a CSV header") from None
            header = [h.strip() for h in header]
            missing = [c for c in required if c not in header]
            if missing:
                raise OgToolError(f"{path}:1: missing column(s) {', '.join(missing)}")
            rows: list[list[float]] = []
            for lineno, row in enumerate(reader, start=2):
                if not row:
                    continue
                if len(row) != len(header):
                    raise OgToolError(
                        f"{path}:{lineno}: {len(row)} fields, the header has {len(header)}"
                    )
                values = []
                for name, cell in zip(header, row):
                    try:
                        v = float(cell)
                    except ValueError:
                        raise OgToolError(
                            f"{path}:{lineno}: column {name}: '{cell}' is not a number"
                        ) from None
                    if not math.isfinite(v):
                        raise OgToolError(f"{path}:{lineno}: column {name}: '{cell}' not finite")
                    values.append(v)
                rows.append(values)
    except OSError as e:
        raise OgToolError(f"{path}: cannot read: {e.strerror}") from e
    if not rows:
        raise OgToolError(f"{path}: no data rows")
    data = np.array(rows, dtype=np.float64)
    return {name: data[:, i] for i, name in enumerate(header)}
