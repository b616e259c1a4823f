"""Typed field access for hand-written and foreign input, raising ``SceneError`` with file, field and value.

Field paths are dotted, list indices 0-based (``obstacles[1]`` is the second obstacle). An entry of a list that
has a name (``name``, or MoveIt's ``id``) is named in the message after the path, e.g.
``scene.toml: obstacles[1].size[0]: must be positive (got -0.1); obstacles[1] is "shelf"``.
"""

from __future__ import annotations

import math
from typing import Any, Iterable

from workbench.errors import SceneError

_MISSING = object()
MAX_LABEL_CHARS = 60


class FieldName(str):
    """A field path (the plain string ``SceneError.field`` holds) that remembers the names of the named list
    entries on it, so that messages can say which obstacle ``obstacles[1]`` is."""

    labels: tuple[tuple[str, str], ...]

    def __new__(cls, path: str, labels: tuple[tuple[str, str], ...] = ()) -> "FieldName":
        obj = super().__new__(cls, path)
        obj.labels = tuple(labels)
        return obj

    def sub(self, suffix: str, label: str | None = None) -> "FieldName":
        """``self + suffix`` (".key" or "[i]"), naming the new entry ``label`` when it has one."""
        path = str(self) + suffix
        return FieldName(path, self.labels + (((path, label),) if label else ()))


def sub_field(field: str, suffix: str) -> str:
    return field.sub(suffix) if isinstance(field, FieldName) else field + suffix


def _label(entry: Any) -> str | None:
    if isinstance(entry, dict):
        for key in ("name", "id"):
            v = entry.get(key)
            if isinstance(v, str) and v.strip() and len(v) <= MAX_LABEL_CHARS and v.isprintable():
                return v
    return None
MAX_ABS_COORD_M = 1e3  # a scene coordinate beyond a kilometre is a typo, not a work cell
MAX_SIZE_M = 1e2


class Fields:
    """A view on one table of an input file. ``path`` is the dotted field name shown in errors."""

    def __init__(self, data: Any, *, file: str, path: str = ""):
        if not isinstance(data, dict):
            raise SceneError(file, path or "<root>", "expected a table", type(data).__name__)
        self.data = data
        self.file = file
        self.path = path if isinstance(path, FieldName) else FieldName(path)

    def name(self, key: str) -> FieldName:
        return self.path.sub(f".{key}") if self.path else FieldName(key)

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
        base = self.name(key)
        return [Fields(v, file=self.file, path=base.sub(f"[{i}]", _label(v))) for i, v in enumerate(value)]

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
        x = check_number(v, file, sub_field(field, f"[{i}]"), positive=positive)
        if abs(x) > bound:
            raise SceneError(file, sub_field(field, f"[{i}]"), f"magnitude above {bound:g}", x)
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


def parameter_names_text() -> str:
    """Every planner parameter, with its short alias where it has one: 'xi_m (xi), d_i_m (d_i), ..., zeta'."""
    from workbench.planner.params import ALIASES, PlannerParams

    short = {long: alias for alias, long in ALIASES.items()}
    return ", ".join(f"{n} ({short[n]})" if n in short else n for n in PlannerParams.names())


def in_user_names(message: str, used: Iterable[str]) -> str:
    """A ``PlannerParams`` message in the naming the input used: when it wrote a short alias (``d_s``), every
    aliased parameter is named by its alias (``d_s_m`` -> ``d_s``, ``d_i_m`` -> ``d_i``), so one message never
    mixes the two namings."""
    import re

    from workbench.planner.params import ALIASES

    if not any(k in ALIASES for k in used):
        return message
    for alias, long in sorted(ALIASES.items(), key=lambda kv: -len(kv[1])):
        message = re.sub(rf"\b{re.escape(long)}\b", alias, message)
    return message


def resolve_parameter(name: str, where: str) -> str:
    """The long parameter name of ``name`` (long or alias); a ParameterError listing both namings if unknown."""
    from workbench.errors import ParameterError
    from workbench.planner.params import ALIASES, PlannerParams

    long = ALIASES.get(name, name)
    if long == "preset":  # a named group of values (params.PRESETS), validated where it is applied
        return long
    if long not in PlannerParams.names():
        raise ParameterError(f"{where}: unknown parameter {name!r} (known: {parameter_names_text()})")
    return long
