"""Point cloud files: read a .ply, .pcd or .npy file into an (N, 3) float64 array of points in metres.

None of these formats records units: coordinates are taken as metres, as written.

Formats, read with numpy only (no trimesh, no open3d):

- PLY (``format ascii 1.0``, ``binary_little_endian 1.0``, ``binary_big_endian 1.0``): the x, y, z properties of
  the ``vertex`` element, of any PLY scalar type; its other properties (normals, colours, intensity...) and every
  other element are ignored. Elements before ``vertex`` are skipped, list properties (faces) included. A list
  property on the ``vertex`` element itself is refused.
- PCD (PCL's format, ``DATA ascii`` or ``DATA binary``): the x, y, z fields, each of COUNT 1; other fields
  (rgb, intensity, normal_x, ``_`` padding...) of any COUNT are ignored, and so is VIEWPOINT (points are returned
  as stored). ``DATA binary_compressed`` is refused: convert the file with
  ``pcl_convert_pcd_ascii_binary in.pcd out.pcd 1``.
- NPY: an array of shape (N, 3) of any integer or floating-point dtype, loaded with ``allow_pickle=False``.

NaN: an *organized* PCD cloud (HEIGHT > 1, a depth image) marks pixels with no return by NaN coordinates; those
points are dropped silently (and the cloud is refused if none remain). Anywhere else a NaN or infinite coordinate
is refused, naming how many points have one and the first point's index.

Limits: a file over ``MAX_CLOUD_FILE_BYTES`` is refused before it is read, a header declaring over
``MAX_CLOUD_POINTS`` points before the body is read. Every refusal is a ``SceneError`` naming the file, the
caller's field and the problem, on one line.
"""

from __future__ import annotations

import os
import stat
import struct
from dataclasses import dataclass, field as dataclass_field
from itertools import islice
from pathlib import Path
from typing import BinaryIO, Iterator

import numpy as np
from numpy.lib import format as npy_format

from workbench.errors import SceneError

MAX_CLOUD_POINTS: int = 10_000_000  # documented limit; more points is refused
MAX_CLOUD_FILE_BYTES: int = 1 << 30  # 1 GiB; a larger file is refused before reading it
SUFFIXES = (".ply", ".pcd", ".npy")

_MAX_HEADER_BYTES = 1 << 20  # 1 MiB: a PLY or PCD header is a few hundred bytes; past this it is not a header
_PCD_CONVERT_HINT = "convert it with `pcl_convert_pcd_ascii_binary in.pcd out.pcd 1` (binary) first"


class _Refused(Exception):
    """Why a file is refused, raised by the format readers; ``read_cloud`` adds the file and the field."""

    def __init__(self, message: str, value: object = None):
        super().__init__(message)
        self.message = message
        self.value = value


def read_cloud(path: str | Path, *, field: str = "file") -> np.ndarray:
    """(N, 3) float64 C-contiguous points in metres, N >= 1, all finite.

    Reads a .ply, .pcd or .npy file (see the module docstring for what each may hold). NaN points of an organized
    PCD cloud (HEIGHT > 1) are dropped; any other NaN or infinite coordinate is refused. Raises ``SceneError``
    naming ``path``, ``field`` (the caller's field, e.g. ``obstacles[2].file``, passed through as given) and the
    problem: missing or unreadable file, unknown suffix, file over ``MAX_CLOUD_FILE_BYTES``, no points, more than
    ``MAX_CLOUD_POINTS`` points, NaN or infinite coordinates, wrong shape or dtype (.npy), or not a point cloud
    (no x, y, z; malformed or truncated header or body).
    """
    path = Path(path)
    try:
        return _read(path)
    except _Refused as refused:
        raise SceneError(path, field, refused.message, refused.value) from None


def _read(path: Path) -> np.ndarray:
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        accepted = ", ".join(SUFFIXES)
        if not path.suffix:
            raise _Refused(f"no file suffix, cannot tell the point cloud format (accepted: {accepted})")
        raise _Refused(f"unknown point cloud file type (accepted: {accepted})", path.suffix)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise _Refused("file does not exist") from None
    except OSError as exc:
        raise _Refused(f"cannot read file: {exc.strerror or exc}") from None
    if stat.S_ISDIR(info.st_mode):
        raise _Refused("is a directory, not a point cloud file")
    if not stat.S_ISREG(info.st_mode):
        raise _Refused("not a regular file")
    size_bytes = info.st_size
    if size_bytes > MAX_CLOUD_FILE_BYTES:
        raise _Refused(f"file too large ({size_bytes} bytes, at most {MAX_CLOUD_FILE_BYTES} bytes)")
    if size_bytes == 0:
        raise _Refused("file is empty (0 bytes), not a point cloud")
    reader = {".ply": _read_ply, ".pcd": _read_pcd, ".npy": _read_npy}[suffix]
    try:
        with open(path, "rb") as f:
            points, organized = reader(f)
    except OSError as exc:
        raise _Refused(f"cannot read file: {exc.strerror or exc}") from None
    return _checked(points, drop_nan_points=organized)


# ---- shared checks and helpers ---------------------------------------------------------------------------------

def _check_count(n_points: int) -> None:
    if n_points > MAX_CLOUD_POINTS:
        raise _Refused(f"too many points: {n_points}, more than the limit of {MAX_CLOUD_POINTS} (MAX_CLOUD_POINTS)")


def _checked(points: np.ndarray, *, drop_nan_points: bool) -> np.ndarray:
    """The (N, 3) points as float64 C-contiguous, after the empty, limit and finiteness checks; NaN points dropped
    first when ``drop_nan_points`` (an organized PCD cloud). Point indices in messages count from 0 in file order."""
    n_points = len(points)
    if n_points == 0:
        raise _Refused("empty cloud: the file holds no points")
    _check_count(n_points)
    finite = np.isfinite(points).all(axis=1)
    keep = ~np.isnan(points).any(axis=1) if drop_nan_points else None
    bad = ~finite if keep is None else ~finite & keep
    if bad.any():
        where = np.flatnonzero(bad)
        raise _Refused(f"{where.size} of {n_points} points have a NaN or infinite coordinate "
                       f"(first at point index {where[0]})", points[where[0]].tolist())
    if keep is not None and not keep.all():
        points = points[keep]
        if len(points) == 0:
            raise _Refused(f"organized cloud has no valid points: all {n_points} points have NaN coordinates")
    return np.ascontiguousarray(points, dtype=np.float64)


def _header_lines(f: BinaryIO, what: str, last: str) -> Iterator[str]:
    """The header's lines, decoded and stripped, one at a time (the file stays just past the last line taken);
    refuses a header that ends, or runs past ``_MAX_HEADER_BYTES``, before the caller has seen ``last``."""
    used_bytes = 0
    while True:
        raw = f.readline(_MAX_HEADER_BYTES - used_bytes + 1)
        used_bytes += len(raw)
        if used_bytes > _MAX_HEADER_BYTES:
            raise _Refused(f"not a {what} cloud: no {last} line in the first {_MAX_HEADER_BYTES} bytes of the header")
        if not raw:
            raise _Refused(f"not a {what} cloud: the header ends without a {last} line (truncated file?)")
        yield raw.decode("latin-1").strip()


def _ascii_table(lines: list[str], n_columns: int, what: str, row_name: str, columns_name: str) -> np.ndarray:
    """(len(lines), n_columns) float64 values of whitespace-separated ascii rows; a bad row is named by its
    0-based index (``row_name`` 3 has ...)."""
    try:
        table = np.loadtxt(lines, dtype=np.float64, ndmin=2, comments=None)
    except ValueError:
        table = None
    if table is not None and table.shape[1] == n_columns:
        return table
    for row, line in enumerate(lines):  # only on failure: find the first bad row
        words = line.split()
        if len(words) != n_columns:
            raise _Refused(f"not a {what} cloud: malformed ascii body: {row_name} {row} has {len(words)} values, "
                           f"the header declares {n_columns} {columns_name}", line)
        for word in words:
            try:
                float(word)
            except ValueError:
                raise _Refused(f"not a {what} cloud: malformed ascii body: {row_name} {row} has {_shown(word)}, "
                               f"not a number", line) from None
    raise _Refused(f"not a {what} cloud: malformed ascii body: not whitespace-separated numbers")


def _xyz_from_records(records: np.ndarray, names: tuple[str, str, str]) -> np.ndarray:
    points = np.empty((len(records), 3), dtype=np.float64)
    for axis, name in enumerate(names):
        points[:, axis] = records[name]  # converts any integer or float type, either byte order
    return points


# ---- PLY -------------------------------------------------------------------------------------------------------

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}
_PLY_BYTE_ORDERS = {"ascii": "", "binary_little_endian": "<", "binary_big_endian": ">"}
_STRUCT_CODES = {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I"}  # list counts (integers)


@dataclass
class _PlyElement:
    name: str
    count: int
    # (name, numpy type code of the value or list item, numpy type code of the list count or None for a scalar)
    properties: list[tuple[str, str, str | None]] = dataclass_field(default_factory=list)

    @property
    def has_lists(self) -> bool:
        return any(count_code is not None for _, _, count_code in self.properties)

    def scalar_dtype(self, byte_order: str) -> np.dtype:
        """One row's packed record; properties are named p0, p1... (file names may repeat or be odd)."""
        return np.dtype([(f"p{i}", byte_order + code) for i, (_, code, _) in enumerate(self.properties)])


def _read_ply(f: BinaryIO) -> tuple[np.ndarray, bool]:
    if f.read(4) not in (b"ply\n", b"ply\r"):
        raise _Refused("not a PLY file: it does not start with a 'ply' line")
    f.seek(0)
    file_format, elements = _ply_header(f)
    vertex_index = _ply_vertex_index(elements)
    vertex = elements[vertex_index]
    _check_count(vertex.count)
    if file_format == "ascii":
        return _ply_ascii_vertices(f, elements, vertex_index), False
    return _ply_binary_vertices(f, elements, vertex_index, _PLY_BYTE_ORDERS[file_format]), False


def _ply_header(f: BinaryIO) -> tuple[str, list[_PlyElement]]:
    lines = _header_lines(f, "PLY", "end_header")
    next(lines)  # "ply"
    file_format: str | None = None
    elements: list[_PlyElement] = []

    def malformed(reason: str, line: str) -> _Refused:
        return _Refused(f"not a PLY cloud: malformed header line {number}: {reason}", line)

    for number, line in enumerate(lines, start=2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        keyword = words[0]
        if keyword == "end_header":
            break
        if keyword == "format":
            if len(words) != 3 or words[1] not in _PLY_BYTE_ORDERS:
                raise malformed("expected 'format ascii|binary_little_endian|binary_big_endian 1.0'", line)
            if words[2] != "1.0":
                raise malformed(f"unsupported PLY version {words[2]} (only 1.0)", line)
            file_format = words[1]
        elif keyword == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise malformed("expected 'element <name> <count>' with a count of 0 or more", line)
            elements.append(_PlyElement(words[1], int(words[2])))
        elif keyword == "property":
            if not elements:
                raise malformed("property before any element", line)
            if len(words) == 3 and words[1] != "list":
                if words[1] not in _PLY_TYPES:
                    raise malformed(f"unknown property type {_shown(words[1])}", line)
                elements[-1].properties.append((words[2], _PLY_TYPES[words[1]], None))
            elif len(words) == 5 and words[1] == "list":
                count_type, item_type = words[2], words[3]
                if _PLY_TYPES.get(count_type) not in _STRUCT_CODES or item_type not in _PLY_TYPES:
                    raise malformed("expected 'property list <integer count type> <item type> <name>'", line)
                elements[-1].properties.append((words[4], _PLY_TYPES[item_type], _PLY_TYPES[count_type]))
            else:
                raise malformed("expected 'property <type> <name>' or 'property list <type> <type> <name>'", line)
        else:
            raise malformed(f"unknown keyword {_shown(keyword)}", line)
    if file_format is None:
        raise _Refused("not a PLY cloud: the header has no 'format' line")
    return file_format, elements


def _ply_vertex_index(elements: list[_PlyElement]) -> int:
    found = [i for i, element in enumerate(elements) if element.name == "vertex"]
    if not found:
        raise _Refused("not a point cloud: the PLY file has no 'vertex' element",
                       [element.name for element in elements] or None)
    if len(found) > 1:
        raise _Refused(f"not a point cloud: the PLY file has {len(found)} 'vertex' elements")
    vertex = elements[found[0]]
    names = [name for name, _, _ in vertex.properties]
    missing = [axis for axis in "xyz" if axis not in names]
    if missing:
        noun = "property" if len(missing) == 1 else "properties"
        raise _Refused(f"not a point cloud: the 'vertex' element has no {', '.join(missing)} {noun}", names)
    for axis in "xyz":
        if names.count(axis) > 1:
            raise _Refused(f"not a point cloud: the 'vertex' element has {names.count(axis)} {axis} properties")
    for name, _, count_code in vertex.properties:
        if count_code is not None:
            raise _Refused(f"the 'vertex' element has list property {_shown(name)}: vertex lists are not supported")
    return found[0]


def _ply_xyz_indices(vertex: _PlyElement) -> tuple[int, int, int]:
    names = [name for name, _, _ in vertex.properties]
    return names.index("x"), names.index("y"), names.index("z")


def _ply_ascii_vertices(f: BinaryIO, elements: list[_PlyElement], vertex_index: int) -> np.ndarray:
    """Ascii PLY holds one element entry per line, so earlier elements (lists included) are whole lines."""
    vertex = elements[vertex_index]
    skip_lines = sum(element.count for element in elements[:vertex_index])
    rows = (line for line in f.read().decode("latin-1").splitlines() if line.strip())
    lines = list(islice(rows, skip_lines, skip_lines + vertex.count))
    if len(lines) < vertex.count:
        raise _Refused(f"not a PLY cloud: truncated ascii body: {vertex.count} vertex lines declared"
                       f"{f' after {skip_lines} lines of earlier elements' if skip_lines else ''}, "
                       f"{len(lines)} found")
    if vertex.count == 0:
        return np.empty((0, 3))
    table = _ascii_table(lines, len(vertex.properties), "PLY", "vertex", "properties")
    return table[:, list(_ply_xyz_indices(vertex))]


def _ply_binary_vertices(f: BinaryIO, elements: list[_PlyElement], vertex_index: int,
                         byte_order: str) -> np.ndarray:
    vertex = elements[vertex_index]
    record = vertex.scalar_dtype(byte_order)
    need_bytes = vertex.count * record.itemsize
    before = elements[:vertex_index]
    if any(element.has_lists for element in before):  # entry sizes vary: walk the earlier elements
        body = f.read()
        offset = 0
        for element in before:
            offset = _ply_skip_binary(body, offset, element, byte_order)
    else:  # fixed-size entries: skip straight to the vertices
        f.seek(sum(element.count * element.scalar_dtype(byte_order).itemsize for element in before), os.SEEK_CUR)
        body = f.read(need_bytes)
        offset = 0
    available_bytes = max(len(body) - offset, 0)
    if available_bytes < need_bytes:
        raise _Refused(f"not a PLY cloud: truncated binary body: {vertex.count} vertices of {record.itemsize} "
                       f"bytes need {need_bytes} bytes, {available_bytes} remain")
    records = np.frombuffer(body, dtype=record, count=vertex.count, offset=offset)
    x, y, z = _ply_xyz_indices(vertex)
    return _xyz_from_records(records, (f"p{x}", f"p{y}", f"p{z}"))


def _ply_skip_binary(body: bytes, offset: int, element: _PlyElement, byte_order: str) -> int:
    """The offset just past ``element``'s entries, which start at ``offset`` in ``body``."""
    if element.count == 0 or not element.properties:
        return offset

    def truncated() -> _Refused:
        return _Refused(f"not a PLY cloud: truncated binary body inside element {_shown(element.name)} "
                        f"({element.count} entries declared)")

    def list_length(position: int, count_code: str) -> int:
        if position + int(count_code[1]) > len(body):
            raise truncated()
        (length,) = struct.unpack_from(byte_order + _STRUCT_CODES[count_code], body, position)
        if length < 0:
            raise _Refused(f"not a PLY cloud: negative list length {length} in element {_shown(element.name)}")
        return length

    # Fast path: every entry's lists have the first entry's lengths (a triangle mesh). The first entry whose
    # lengths differ is read at its true offset (all entries before it matched), so the check below is exact.
    fields: list[tuple] = []
    lengths: list[tuple[str, int]] = []
    position = offset
    for i, (_, code, count_code) in enumerate(element.properties):
        if count_code is None:
            fields.append((f"p{i}", byte_order + code))
            position += int(code[1])
            continue
        length = list_length(position, count_code)
        fields.append((f"n{i}", byte_order + count_code))
        if length:
            fields.append((f"p{i}", byte_order + code, (length,)))
        lengths.append((f"n{i}", length))
        position += int(count_code[1]) + length * int(code[1])
    entry = np.dtype(fields)
    end = offset + element.count * entry.itemsize
    if end <= len(body):
        entries = np.frombuffer(body, dtype=entry, count=element.count, offset=offset)
        if all(bool((entries[name] == length).all()) for name, length in lengths):
            return end
    # Slow path: lists of varying lengths, entry by entry (about a microsecond each).
    if element.count > MAX_CLOUD_POINTS:
        raise _Refused(f"PLY element {_shown(element.name)} before 'vertex' has lists of varying lengths and "
                       f"{element.count} entries, too many to walk (at most {MAX_CLOUD_POINTS}); write the "
                       f"'vertex' element first")
    position = offset
    for _ in range(element.count):
        for _, code, count_code in element.properties:
            if count_code is None:
                position += int(code[1])
            else:
                position += int(count_code[1]) + list_length(position, count_code) * int(code[1])
        if position > len(body):
            raise truncated()
    return position


# ---- PCD -------------------------------------------------------------------------------------------------------

_PCD_TYPE_SIZES = {"F": (4, 8), "I": (1, 2, 4, 8), "U": (1, 2, 4, 8)}


@dataclass
class _PcdHeader:
    fields: list[str]
    sizes: list[int] | None  # bytes per value
    types: list[str] | None  # F, I or U
    counts: list[int]  # values per field
    width: int
    height: int
    points: int
    data: str

    def xyz_fields(self) -> tuple[int, int, int]:
        return self.fields.index("x"), self.fields.index("y"), self.fields.index("z")


def _read_pcd(f: BinaryIO) -> tuple[np.ndarray, bool]:
    header = _pcd_header(f)
    _check_count(header.points)
    if header.data == "ascii":
        return _pcd_ascii_points(f, header), header.height > 1
    return _pcd_binary_points(f, header), header.height > 1


def _pcd_header(f: BinaryIO) -> _PcdHeader:
    values: dict[str, list[str]] = {}

    def malformed(reason: str, line: str | None = None) -> _Refused:
        where = f"malformed header line {number}" if line is not None else "malformed header"
        return _Refused(f"not a PCD cloud: {where}: {reason}", line)

    def ints(key: str, line: str | None = None, *, minimum: int = 0) -> list[int]:
        try:
            numbers = [int(word) for word in values[key]]
        except ValueError:
            raise malformed(f"{key} needs integers", line) from None
        if any(n < minimum for n in numbers):
            raise malformed(f"{key} values must be at least {minimum}", line)
        return numbers

    number = 0
    lines = _header_lines(f, "PCD", "DATA")
    for number, line in enumerate(lines, start=1):
        if not line or line.startswith("#"):
            continue
        key, *words = line.split()
        key = key.upper()
        if key == "COLUMNS":  # PCD 0.5's name for FIELDS
            key = "FIELDS"
        if key not in ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS",
                       "DATA"):
            raise malformed(f"unknown keyword {_shown(key)}", line)
        if key in values:
            raise malformed(f"second {key} line", line)
        values[key] = words
        if key in ("WIDTH", "HEIGHT", "POINTS"):
            if len(words) != 1:
                raise malformed(f"{key} needs one integer", line)
            ints(key, line)
        elif key in ("SIZE", "COUNT"):
            ints(key, line, minimum=1)
        elif key == "DATA":
            break

    fields = values.get("FIELDS")
    if not fields:
        raise _Refused("not a point cloud: the PCD header has no FIELDS line", None)
    n_fields = len(fields)
    for key in ("SIZE", "TYPE", "COUNT"):
        if key in values and len(values[key]) != n_fields:
            raise malformed(f"{key} has {len(values[key])} values for {n_fields} FIELDS")
    counts = ints("COUNT", minimum=1) if "COUNT" in values else [1] * n_fields
    sizes = ints("SIZE", minimum=1) if "SIZE" in values else None
    types = [word.upper() for word in values["TYPE"]] if "TYPE" in values else None
    if sizes is not None and types is not None:
        for name, size, kind in zip(fields, sizes, types):
            if size not in _PCD_TYPE_SIZES.get(kind, ()):
                raise malformed(f"field {_shown(name)} has TYPE {kind} with SIZE {size} (F is 4 or 8 bytes, I and U "
                                f"1, 2, 4 or 8)")
    missing = [axis for axis in "xyz" if axis not in fields]
    if missing:
        raise _Refused(f"not a point cloud: the PCD FIELDS have no {', '.join(missing)} (need x y z)", fields)
    for axis in "xyz":
        if fields.count(axis) > 1:
            raise _Refused(f"not a point cloud: the PCD FIELDS name {axis} {fields.count(axis)} times")
        if counts[fields.index(axis)] != 1:
            raise _Refused(f"not a point cloud: PCD field {axis} has COUNT {counts[fields.index(axis)]}, "
                           f"a coordinate needs COUNT 1")

    if "WIDTH" not in values and "POINTS" not in values:
        raise malformed("no WIDTH or POINTS line")
    height = ints("HEIGHT")[0] if "HEIGHT" in values else 1
    width = ints("WIDTH")[0] if "WIDTH" in values else ints("POINTS")[0] // max(height, 1)
    points = ints("POINTS")[0] if "POINTS" in values else width * height
    if width * height != points:
        raise malformed(f"WIDTH {width} x HEIGHT {height} is not POINTS {points}")

    data = values["DATA"][0].lower() if values.get("DATA") else ""
    if data == "binary_compressed":
        raise _Refused(f"PCD DATA binary_compressed is not supported: {_PCD_CONVERT_HINT}")
    if data not in ("ascii", "binary"):
        raise malformed("DATA must be ascii or binary", "DATA " + " ".join(values["DATA"]))
    if data == "binary" and (sizes is None or types is None):
        raise malformed("DATA binary needs SIZE and TYPE lines")
    return _PcdHeader(fields, sizes, types, counts, width, height, points, data)


def _pcd_ascii_points(f: BinaryIO, header: _PcdHeader) -> np.ndarray:
    lines = [line for line in f.read().decode("latin-1").splitlines() if line.strip()]
    if len(lines) < header.points:
        raise _Refused(f"not a PCD cloud: truncated ascii body: POINTS {header.points} declared, "
                       f"{len(lines)} data rows found")
    if len(lines) > header.points:
        raise _Refused(f"not a PCD cloud: {len(lines)} data rows, more than POINTS {header.points}")
    if header.points == 0:
        return np.empty((0, 3))
    table = _ascii_table(lines, sum(header.counts), "PCD", "point", "values (the sum of COUNT)")
    first_column = np.concatenate(([0], np.cumsum(header.counts)[:-1]))
    return table[:, [int(first_column[i]) for i in header.xyz_fields()]]


def _pcd_binary_points(f: BinaryIO, header: _PcdHeader) -> np.ndarray:
    assert header.sizes is not None and header.types is not None
    fields = []
    for i, (size, kind, count) in enumerate(zip(header.sizes, header.types, header.counts)):
        code = f"<{kind.lower()}{size}"  # PCL writes its host's byte order: little-endian in practice
        fields.append((f"f{i}", code) if count == 1 else (f"f{i}", code, (count,)))
    record = np.dtype(fields)  # packed, as PCL writes (padding is declared as '_' fields)
    need_bytes = header.points * record.itemsize
    body = f.read(need_bytes)
    if len(body) < need_bytes:
        raise _Refused(f"not a PCD cloud: truncated binary body: {header.points} points of {record.itemsize} bytes "
                       f"need {need_bytes} bytes, {len(body)} remain")
    records = np.frombuffer(body, dtype=record, count=header.points)
    x, y, z = header.xyz_fields()
    return _xyz_from_records(records, (f"f{x}", f"f{y}", f"f{z}"))


# ---- NPY -------------------------------------------------------------------------------------------------------

def _read_npy(f: BinaryIO) -> tuple[np.ndarray, bool]:
    """The header is checked (shape, dtype, point count) before the data is read."""
    try:
        version = npy_format.read_magic(f)
        if version == (1, 0):
            shape, _, dtype = npy_format.read_array_header_1_0(f)
        elif version == (2, 0):
            shape, _, dtype = npy_format.read_array_header_2_0(f)
        else:
            raise _Refused(f"not a valid .npy file: unknown format version {version[0]}.{version[1]} (1.0 and 2.0 "
                           f"are read)")
    except (ValueError, EOFError, SyntaxError, TypeError) as exc:
        raise _Refused(f"not a valid .npy file: {_one_line(exc)}") from None
    if dtype.kind in "OUSVMm":
        raise _Refused(f"non-numeric dtype {_dtype_name(dtype)}: need an integer or floating-point array")
    if dtype.kind not in "iuf":
        raise _Refused(f"dtype {_dtype_name(dtype)} is not a coordinate type: need an integer or floating-point "
                       f"array")
    if len(shape) != 2 or shape[1] != 3:
        raise _Refused(f"array of shape {shape}, expected (N, 3) points")
    _check_count(shape[0])
    f.seek(0)
    try:
        array = npy_format.read_array(f, allow_pickle=False)
    except (ValueError, EOFError, OSError) as exc:
        raise _Refused(f"not a valid .npy file: truncated or corrupt data for shape {shape} ({_one_line(exc)})") \
            from None
    return np.asarray(array, dtype=np.float64), False


def _dtype_name(dtype: np.dtype) -> str:
    return "object" if dtype.kind == "O" else str(dtype)


def _one_line(exc: BaseException, limit: int = 100) -> str:
    text = str(exc).strip()
    text = text.splitlines()[0] if text else type(exc).__name__
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _shown(text: str, limit: int = 40) -> str:
    """``repr(text)`` (one line, control characters escaped) cut to about ``limit`` characters, for a name or word
    taken from the file into a message."""
    return repr(text) if len(text) <= limit else repr(text[:limit - 3]) + "..."
