"""Typed errors. Every user-facing failure is one of these, with a one-line message.

Exit statuses, one meaning each across every command (README, "The command line"): see ``EXIT_CODES``.
"""

from __future__ import annotations

EXIT_OK = 0  # the command did what was asked: problem valid (check), plan found and verified, file verified
EXIT_INVALID_PROBLEM = 1  # the problem loads but its start or goal is invalid (collision, joint limits, IK)
EXIT_BAD_INPUT = 2  # malformed file, unknown robot, bad parameter or option: nothing was run, nothing written
EXIT_FAILED = 3  # a valid problem, no verified result: planning failed (plan) or the trajectory is rejected (verify)
EXIT_INTERRUPTED = 130  # Ctrl-C
EXIT_BROKEN_PIPE = 141  # stdout closed before the output was written (`| head`), as a shell reports SIGPIPE
EXIT_CODES = {EXIT_OK: "ok", EXIT_INVALID_PROBLEM: "invalid problem", EXIT_BAD_INPUT: "bad input",
              EXIT_FAILED: "planning failed or trajectory rejected", EXIT_INTERRUPTED: "interrupted"}


def field_labels(field: object) -> str:
    """'; obstacles[1] is "shelf"' for a field path through named entries (``scene._fields.FieldName``), else ''."""
    import json

    return "".join(f"; {path} is {json.dumps(label)}" for path, label in getattr(field, "labels", ()))


class WorkbenchError(Exception):
    """Base class of every error the command line reports as one line; bad input, exit status 2."""

    exit_code = EXIT_BAD_INPUT


class SceneError(WorkbenchError):
    """A scene or problem file is malformed: names the file, the field and the offending value."""

    def __init__(self, file: object, field: str, message: str, value: object = None, *, show_value: bool = True):
        self.file = str(file)
        self.field = str(field)  # the plain dotted path, list indices 0-based
        self.value = value
        self.detail = message
        text = f"{self.file}: {field}: {message}" if field else f"{self.file}: {message}"
        if show_value and value is not None:
            shown = repr(value)
            if len(shown) > 80:
                shown = shown[:77] + "..."
            text += f" (got {shown})"
        text += field_labels(field)  # a path through named entries names them
        super().__init__(text)


class RobotError(WorkbenchError):
    """An unknown robot name, an unreadable URDF, a frame that does not exist."""


class ParameterError(WorkbenchError):
    """A planner parameter out of range (d_s >= d_i, a negative step, NaN...)."""


class InvalidProblem(WorkbenchError):
    """The start or goal is in collision, outside joint limits, or unreachable by IK (exit status 1, as
    ``check`` reports the same problem)."""

    exit_code = EXIT_INVALID_PROBLEM


class IKFailed(WorkbenchError):
    """Inverse kinematics did not reach the target within tolerance."""


class NoSolutionFound(WorkbenchError):
    """The QP solver found no step, even after relaxation."""


class TrajectoryError(WorkbenchError):
    """A trajectory file is malformed or fails verification."""
