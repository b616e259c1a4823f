"""Typed field access for hand-written and foreign input, raising ``SceneError`` with file, field and value."""

from __future__ import annotations

import math
from typing import Any, Iterable

from workbench.errors import SceneError

_MISSING = object()
MAX_ABS_COORD_M = 1e3  # a scene coordinate beyond a kilometre is a typo, not a work cell
MAX_SIZE_M = 1e2


class Fields:
    """A view on one table of an input file. ``path`` is the dotted field name shown in errors."""

    def __init__(self, data: Any, *, file: str, path: str = ""):
        if not isinstance(data, dict):
            raise SceneError(file, path or "<root>", "expected a table", type(data).__name__)
        self.data = data
        self.file = file
        self.path = path

    def name(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str, message: str, value: Any = None) -> SceneError:
        return SceneError(self.file, self.name(key), message, value)

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        if key not in self.data:
            if default is _MISSING:
                raise SceneError(self.file, self.name(key), "missing required field")
            return default
        return self.data[key]

    def only(self, allowed: Iterable[str]) -> None:
        allowed = set(allowed)
        for key in self.data:
            if key not in allowed:
                raise SceneError(self.file, self.name(str(key)), f"unknown field (expected one of {sorted(allowed)})")

    def table(self, key: str, default: Any = _MISSING) -> "Fields | None":
        value = self.raw(key, default)
        if value is None:
            return None
        return Fields(value, file=self.file, path=self.name(key))

    def tables(self, key: str, *, max_count: int = 10_000) -> list["Fields"]:
        value = self.raw(key, [])
        if not isinstance(value, list):
            raise self.error(key, "expected a list of tables", type(value).__name__)
        if len(value) > max_count:
            raise self.error(key, f"too many entries (at most {max_count})", len(value))
        return [Fields(v, file=self.file, path=f"{self.name(key)}[{i}]") for i, v in enumerate(value)]

    def string(self, key: str, default: Any = _MISSING) -> str:
        if key not in self.data and default is not _MISSING:
            return default
        value = self.raw(key)
        if not isinstance(value, str):
            raise self.error(key, "expected a string", value)
        if len(value) > 10_000:
            raise self.error(key, "string too long", value)
        return value

    def number(self, key: str, default: Any = _MISSING, *, positive: bool = False, nonnegative: bool = False,
               lo: float | None = None, hi: float | None = None) -> float:
        if key not in self.data and default is not _MISSING:
            return default
        value = self.raw(key)
        return check_number(value, self.file, self.name(key), positive=positive, nonnegative=nonnegative, lo=lo, hi=hi)

    def integer(self, key: str, default: Any = _MISSING, *, lo: int = 0, hi: int = 10**9) -> int:
        if key not in self.data and default is not _MISSING:
            return default
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, "expected an integer", value)
        if not lo <= value <= hi:
            raise self.error(key, f"must be between {lo} and {hi}", value)
        return value

    def vector(self, key: str, n: int | None, default: Any = _MISSING, *, positive: bool = False,
               bound: float = MAX_ABS_COORD_M) -> tuple[float, ...]:
        if key not in self.data and default is not _MISSING:
            return default
        value = self.raw(key)
        return check_vector(value, self.file, self.name(key), n, positive=positive, bound=bound)

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        if key not in self.data and default is not _MISSING:
            return default
        value = self.raw(key)
        if not isinstance(value, bool):
            raise self.error(key, "expected true or false", value)
        return value


def check_number(value: Any, file: str, field: str, *, positive: bool = False, nonnegative: bool = False,
                 lo: float | None = None, hi: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(file, field, "expected a number", value)
    value = float(value)
    if not math.isfinite(value):
        raise SceneError(file, field, "must be finite", value)
    if positive and value <= 0:
        raise SceneError(file, field, "must be positive", value)
    if nonnegative and value < 0:
        raise SceneError(file, field, "must not be negative", value)
    if lo is not None and value < lo:
        raise SceneError(file, field, f"must be at least {lo}", value)
    if hi is not None and value > hi:
        raise SceneError(file, field, f"must be at most {hi}", value)
    return value


def check_vector(value: Any, file: str, field: str, n: int | None, *, positive: bool = False,
                 bound: float = MAX_ABS_COORD_M) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)):
        raise SceneError(file, field, "expected a list of numbers", value)
    if n is not None and len(value) != n:
        raise SceneError(file, field, f"expected {n} numbers, got {len(value)}", value)
    if len(value) > 64:
        raise SceneError(file, field, "too many numbers (at most 64)", len(value))
    out = []
    for i, v in enumerate(value):
        x = check_number(v, file, f"{field}[{i}]", positive=positive)
        if abs(x) > bound:
            raise SceneError(file, f"{field}[{i}]", f"magnitude above {bound:g}", x)
        out.append(x)
    return tuple(out)


def quat_from_rpy(rpy: tuple[float, float, float]) -> tuple[float, float, float, float]:
    """Roll-pitch-yaw (rad, fixed axes x then y then z, as URDF) to a quaternion (x, y, z, w)."""
    r, p, y = (0.5 * a for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def normalized_quat(q: tuple[float, ...], file: str, field: str) -> tuple[float, float, float, float]:
    norm = math.sqrt(sum(c * c for c in q))
    if norm < 1e-9:
        raise SceneError(file, field, "quaternion has zero length", q)
    if abs(norm - 1.0) > 1e-3:
        raise SceneError(file, field, f"quaternion is not unit length (norm {norm:.6g})", q)
    return tuple(c / norm for c in q)  # type: ignore[return-value]
