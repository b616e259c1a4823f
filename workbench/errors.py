"""Typed errors. Every user-facing failure is one of these, with a one-line message."""

from __future__ import annotations


class WorkbenchError(Exception):
    """Base class of every error the command line reports as one line with exit status 2."""

    exit_code = 2


class SceneError(WorkbenchError):
    """A scene or problem file is malformed: names the file, the field and the offending value."""

    def __init__(self, file: object, field: str, message: str, value: object = None, *, show_value: bool = True):
        self.file = str(file)
        self.field = field
        self.value = value
        self.detail = message
        text = f"{self.file}: {field}: {message}" if field else f"{self.file}: {message}"
        if show_value and value is not None:
            shown = repr(value)
            if len(shown) > 80:
                shown = shown[:77] + "..."
            text += f" (got {shown})"
        super().__init__(text)


class RobotError(WorkbenchError):
    """An unknown robot name, an unreadable URDF, a frame that does not exist."""


class ParameterError(WorkbenchError):
    """A planner parameter out of range (d_s >= d_i, a negative step, NaN...)."""


class InvalidProblem(WorkbenchError):
    """The start or goal is in collision, outside joint limits, or unreachable by IK."""


class IKFailed(WorkbenchError):
    """Inverse kinematics did not reach the target within tolerance."""


class NoSolutionFound(WorkbenchError):
    """The QP solver found no step, even after relaxation."""


class TrajectoryError(WorkbenchError):
    """A trajectory file is malformed or fails verification."""
