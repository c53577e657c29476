"""ogtool: host-side tools of the Orthoglide controller (plots, CAN, calibration)."""

from ogtool.errors import OgCanError, OgToolError

__all__ = ["OgCanError", "OgToolError"]
__version__ = "0.1.0"
