"""One exception hierarchy for the toolkit.

Every message names what was wrong and where: the file, the column, the row,
the parameter or the client. The CLI prints ``str(error)`` on one line and
exits with status 2, without a traceback.
"""

from __future__ import annotations


class IflHybridError(Exception):
    """Base class of every error the toolkit raises on purpose."""


class DataFormatError(IflHybridError):
    """A trajectory file (or array) does not have the expected layout or values."""


class UnknownJointError(IflHybridError):
    """A joint or frame name is not in the robot model."""


class UnknownRobotError(IflHybridError):
    """A robot name is not in the registry of known arms."""


class MissingDependencyError(IflHybridError):
    """An optional package the requested feature needs is not installed."""


class InvalidCubeError(IflHybridError):
    """A bounding cube is degenerate (zero volume, inverted or not finite)."""


class ConfigError(IflHybridError):
    """A parameter or configuration value is out of range or inconsistent."""
