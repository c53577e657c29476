"""Exception types of ogtool: every failure the user can cause is one of these."""

from __future__ import annotations


class OgToolError(Exception):
    """A user-facing error: bad input file, bad argument, failed operation.

    The message names what and where (file, line, column, field, value).
    """


class OgCanError(OgToolError):
    """A CAN bus or CANopen failure, wrapping the underlying ``can.CanError``."""


class CalibrationError(OgToolError):
    """A calibration that cannot be computed (unreachable pose, failed fit, bad config)."""


class MeasurementFileError(CalibrationError):
    """A refused calibration measurement file; the message names file, row, field and value."""


class ResultFileError(OgToolError):
    """A refused calibration result (RESULT.json) for ``ogtool offsets write``; the message
    names the file, the field and the value. Nothing was written to the drives."""


class OffsetsError(OgToolError):
    """``ogtool offsets`` refused or failed on the drives. The message names the node, the
    object and the reason (abort code and its text), and what was restored."""


class OffsetsBusError(OffsetsError, OgCanError):
    """An ``ogtool offsets`` failure caused by the bus or an SDO transfer; ``__cause__`` is the
    ``can.CanError``, ``canopen.SdoAbortedError`` or ``canopen.SdoCommunicationError``."""


class IdentificationError(OgToolError):
    """A refused or failed dynamic identification (``ogtool identify``): bad log or config,
    too few usable samples, a poor excitation, a missing program. The message names the file,
    the row, the column or parameter and the value; nothing was written."""
