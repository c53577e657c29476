"""Exception types of ogtool: every failure the user can cause is one of these."""

from __future__ import annotations


class OgToolError(Exception):
    """A user-facing error: bad input file, bad argument, failed operation.

    The message names what and where (file, line, column, field, value).
    """


class OgCanError(OgToolError):
    """A CAN bus or CANopen failure, wrapping the underlying ``can.CanError``."""
