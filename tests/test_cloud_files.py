"""Point cloud files (workbench/geometry/cloud_files.py): every format round-trips a known (N, 3) array, and every
bad file is refused with one SceneError naming the file, the field and the problem."""

from __future__ import annotations

import os
import struct
from pathlib import Path

import numpy as np
import pytest

from workbench.errors import SceneError
from workbench.geometry import cloud_files
from workbench.geometry.cloud_files import read_cloud
from workbench.scene._fields import FieldName

FIELD = "obstacles[2].file"
RNG = np.random.default_rng(7)
N = 50
# Multiples of 1/8 m within +-100 m: exact in float32, so every PLY/PCD scalar type round-trips them exactly.
POINTS_M = RNG.integers(-800, 800, size=(N, 3)) / 8.0

PLY_STRUCT = {"char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h", "ushort": "H",
              "uint16": "H", "int": "i", "int32": "i", "uint": "I", "uint32": "I", "float": "f", "float32": "f",
              "double": "d", "float64": "d"}
PLY_FORMATS = ["ascii", "binary_little_endian", "binary_big_endian"]


# ---- writers (small files, written here so the tests need no data files) ---------------------------------------

def ply_bytes(fmt: str, elements: list[tuple[str, list[tuple[str, str]], list[tuple]]]) -> bytes:
    """A PLY file: ``elements`` are (name, [(type, property name)], rows); a list type is 'list <count> <item>'
    and its row value a tuple."""
    header = ["ply", f"format {fmt} 1.0", "comment written by test_cloud_files", "obj_info nothing to see"]
    for name, props, rows in elements:
        header.append(f"element {name} {len(rows)}")
        header += [f"property {kind} {prop}" for kind, prop in props]
    header.append("end_header")
    out = bytearray(("\n".join(header) + "\n").encode())
    order = ">" if fmt == "binary_big_endian" else "<"
    for _, props, rows in elements:
        for row in rows:
            if fmt == "ascii":
                words = []
                for (kind, _), value in zip(props, row):
                    words += [str(len(value)), *map(repr, value)] if kind.startswith("list") else [repr(value)]
                out += (" ".join(words) + "\n").encode()
                continue
            for (kind, _), value in zip(props, row):
                if kind.startswith("list"):
                    _, count_type, item_type = kind.split()
                    out += struct.pack(order + PLY_STRUCT[count_type], len(value))
                    out += struct.pack(order + PLY_STRUCT[item_type] * len(value), *value)
                else:
                    out += struct.pack(order + PLY_STRUCT[kind], value)
    return bytes(out)


MIXED_VERTEX = [("uchar", "red"), ("float", "x"), ("float32", "nx"), ("char", "s"), ("double", "y"),
                ("uint16", "intensity"), ("short", "z"), ("uint", "label"), ("int8", "t"), ("float64", "quality"),
                ("uint8", "alpha"), ("int", "ring"), ("ushort", "u"), ("int16", "v"), ("int32", "w"),
                ("uint32", "k")]


def mixed_vertex_rows(points: np.ndarray) -> list[tuple]:
    rows = []
    for i, (x, y, z) in enumerate(points.tolist()):
        rows.append((i % 256, x, 0.5, -(i % 100), y, 60000, int(z), 4_000_000_000, -3, 0.25, 255, -100_000, 7, -7,
                     123, 9))
    return rows


def vertex_rows_xyz(points: np.ndarray) -> list[tuple]:
    return [tuple(p) for p in points.tolist()]


XYZ_DOUBLE = [("double", "x"), ("double", "y"), ("double", "z")]
FACE = ("face", [("list uchar int", "vertex_indices")], [((0, 1, 2),), ((2, 3, 4),), ((4, 5, 0),)])
MIXED_FACE = ("face", [("list uchar int", "vertex_indices"), ("uchar", "flag")], [((0, 1, 2), 1), ((2, 3, 4, 5), 0),
                                                                                     ((), 3), ((1, 2, 3), 1)])
CAMERA = ("camera", [("float", "view_px"), ("float", "view_py"), ("int", "width")], [(0.5, 1.5, 640)])


def pcd_bytes(fields: list[tuple[str, int, str, int]], columns: dict[str, np.ndarray], *, data: str,
              width: int | None = None, height: int = 1, extra_header: str = "") -> bytes:
    """A PCD file: ``fields`` are (name, SIZE, TYPE, COUNT); ``columns`` gives the named fields' values ((n,) or
    (n, COUNT)); others ('_' padding) are zeros."""
    n = len(columns["x"])
    width = n // height if width is None else width
    header = ["# .PCD v0.7 - Point Cloud Data file format", "VERSION 0.7",
              "FIELDS " + " ".join(f[0] for f in fields), "SIZE " + " ".join(str(f[1]) for f in fields),
              "TYPE " + " ".join(f[2] for f in fields), "COUNT " + " ".join(str(f[3]) for f in fields),
              f"WIDTH {width}", f"HEIGHT {height}", "VIEWPOINT 0 0 0 1 0 0 0", f"POINTS {width * height}"]
    header += [extra_header] if extra_header else []
    header.append(f"DATA {data}")
    dtype = np.dtype([(f"f{i}", f"<{kind.lower()}{size}", (count,)) for i, (_, size, kind, count) in
                      enumerate(fields)])
    records = np.zeros(n, dtype=dtype)
    for i, (name, _, _, count) in enumerate(fields):
        if name in columns:
            records[f"f{i}"] = np.asarray(columns[name]).reshape(n, count)
    out = ("\n".join(header) + "\n").encode()
    if data != "ascii":
        return out + records.tobytes()
    lines = []
    for record in records:
        words = []
        for i, (_, _, kind, _) in enumerate(fields):
            words += [repr(float(v)) if kind == "F" else str(int(v)) for v in record[f"f{i}"]]
        lines.append(" ".join(words))
    return out + ("\n".join(lines) + "\n").encode()


PCD_FIELDS = [("intensity", 4, "F", 1), ("x", 8, "F", 1), ("y", 4, "I", 1), ("_", 1, "U", 3), ("z", 4, "F", 1),
              ("rgb", 4, "U", 1), ("histogram", 4, "F", 4), ("normal_x", 2, "I", 1), ("_", 4, "F", 1)]


def pcd_columns(points: np.ndarray) -> dict[str, np.ndarray]:
    n = len(points)
    return {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2], "intensity": np.linspace(0, 1, n),
            "rgb": np.full(n, 0xFF8040), "histogram": np.arange(4 * n).reshape(n, 4) * 0.5,
            "normal_x": np.arange(n) % 7 - 3}


def integral_y(points: np.ndarray) -> np.ndarray:
    out = points.copy()
    out[:, 1] = np.round(out[:, 1])
    return out


def write(tmp_path: Path, name: str, content: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(content)
    return path


def assert_cloud(got: np.ndarray, expected: np.ndarray) -> None:
    assert got.dtype == np.float64 and got.flags.c_contiguous and got.shape == expected.shape
    np.testing.assert_array_equal(got, expected)


def refused(path: Path, *needles: str, field: str = FIELD) -> SceneError:
    """read_cloud(path) raises one SceneError naming the file, the field and every needle."""
    with pytest.raises(SceneError) as info:
        read_cloud(path, field=field)
    message = str(info.value)
    assert "\n" not in message, message
    assert message.startswith(f"{path}: {field}: "), message
    assert info.value.file == str(path) and info.value.field == field
    for needle in needles:
        assert needle in message, f"{needle!r} not in {message!r}"
    return info.value


# ---- PLY round trips ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("fmt", PLY_FORMATS)
def test_ply_mixed_types_round_trip(tmp_path, fmt):
    expected = POINTS_M.copy()
    expected[:, 2] = np.round(expected[:, 2])  # z is a short
    path = write(tmp_path, "cloud.ply", ply_bytes(fmt, [("vertex", MIXED_VERTEX, mixed_vertex_rows(expected))]))
    assert_cloud(read_cloud(path, field=FIELD), expected)


@pytest.mark.parametrize("fmt", PLY_FORMATS)
def test_ply_double_round_trip_is_exact(tmp_path, fmt):
    points = RNG.normal(size=(N, 3))
    path = write(tmp_path, "cloud.ply", ply_bytes(fmt, [("vertex", XYZ_DOUBLE, vertex_rows_xyz(points))]))
    assert_cloud(read_cloud(path), points)


@pytest.mark.parametrize("fmt", PLY_FORMATS)
@pytest.mark.parametrize("before, after", [([FACE], []), ([], [FACE]), ([MIXED_FACE], [FACE]),
                                           ([CAMERA, MIXED_FACE, FACE], [MIXED_FACE]), ([CAMERA], [])],
                         ids=["face-first", "face-after", "varying-lists-first", "three-before", "scalar-before"])
def test_ply_other_elements_are_skipped(tmp_path, fmt, before, after):
    vertex = ("vertex", [("float", "z"), ("uchar", "red"), ("float", "y"), ("float", "x")],
              [(z, 1, y, x) for x, y, z in POINTS_M.tolist()])
    path = write(tmp_path, "mesh.ply", ply_bytes(fmt, before + [vertex] + after))
    assert_cloud(read_cloud(path), POINTS_M)


def test_ply_uppercase_suffix_and_crlf_header(tmp_path):
    content = ply_bytes("binary_little_endian", [("vertex", XYZ_DOUBLE, vertex_rows_xyz(POINTS_M))])
    header, body = content.split(b"end_header\n", 1)
    path = write(tmp_path, "CLOUD.PLY", header.replace(b"\n", b"\r\n") + b"end_header\r\n" + body)
    assert_cloud(read_cloud(path), POINTS_M)


# ---- PCD round trips ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("data", ["ascii", "binary"])
def test_pcd_extra_fields_and_counts_round_trip(tmp_path, data):
    expected = integral_y(POINTS_M)  # y is an I4 field
    path = write(tmp_path, "cloud.pcd", pcd_bytes(PCD_FIELDS, pcd_columns(expected), data=data))
    assert_cloud(read_cloud(path, field=FIELD), expected)


@pytest.mark.parametrize("data", ["ascii", "binary"])
def test_pcd_organized_cloud_drops_nan_points(tmp_path, data):
    points = integral_y(POINTS_M[:12]).astype(float)
    fields = [("x", 4, "F", 1), ("y", 4, "F", 1), ("z", 4, "F", 1), ("rgb", 4, "F", 1)]
    points[2, 0] = points[5, 2] = np.nan
    points[7] = np.nan
    columns = {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2], "rgb": np.full(12, 4.2108e6)}
    path = write(tmp_path, "depth.pcd", pcd_bytes(fields, columns, data=data, width=4, height=3))
    keep = np.ones(12, bool)
    keep[[2, 5, 7]] = False
    assert_cloud(read_cloud(path), points[keep])


@pytest.mark.parametrize("data", ["ascii", "binary"])
def test_pcd_organized_cloud_of_only_nan_is_refused(tmp_path, data):
    nan = np.full(6, np.nan)
    fields = [("x", 4, "F", 1), ("y", 4, "F", 1), ("z", 4, "F", 1)]
    path = write(tmp_path, "blind.pcd", pcd_bytes(fields, {"x": nan, "y": nan, "z": nan}, data=data, height=2))
    refused(path, "organized cloud has no valid points", "all 6 points have NaN")


def test_pcd_organized_cloud_with_inf_is_refused(tmp_path):
    points = POINTS_M[:6].copy()
    points[1, 0] = np.nan  # dropped
    points[4, 1] = np.inf  # refused, index in file order
    fields = [("x", 4, "F", 1), ("y", 4, "F", 1), ("z", 4, "F", 1)]
    columns = {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2]}
    refused(write(tmp_path, "d.pcd", pcd_bytes(fields, columns, data="binary", height=2)),
            "1 of 6 points have a NaN or infinite coordinate", "first at point index 4")


# ---- NPY round trips ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("dtype", ["float32", "float64", ">f8", "float16", "int16", "int64", "uint8"])
def test_npy_dtypes_round_trip(tmp_path, dtype):
    points = np.abs(POINTS_M) if dtype == "uint8" else POINTS_M
    expected = points if np.dtype(dtype).kind == "f" else np.round(points)
    path = tmp_path / "cloud.npy"
    np.save(path, expected.astype(dtype))
    assert_cloud(read_cloud(path), expected)


def test_npy_fortran_order_round_trips(tmp_path):
    path = tmp_path / "cloud.npy"
    np.save(path, np.asfortranarray(POINTS_M))
    assert_cloud(read_cloud(path), POINTS_M)


def test_field_labels_are_kept(tmp_path):
    path = tmp_path / "bad.npy"
    np.save(path, np.zeros((4, 2)))
    field = FieldName("obstacles[2]", (("obstacles[2]", "shelf scan"),)).sub(".file")
    error = refused(path, "shape (4, 2)", field=field)
    assert str(error).endswith('; obstacles[2] is "shelf scan"')


# ---- speed ----------------------------------------------------------------------------------------------------

def _big_binary_ply(path: Path, points: np.ndarray) -> None:
    dtype = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("nx", "<f4"), ("red", "u1"), ("i", "<u2")])
    records = np.zeros(len(points), dtype)
    records["x"], records["y"], records["z"] = points.T
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(points)}\nproperty float x\n"
              "property float y\nproperty float z\nproperty float nx\nproperty uchar red\nproperty ushort i\n"
              "end_header\n")
    path.write_bytes(header.encode() + records.tobytes())


def _big_binary_pcd(path: Path, points: np.ndarray) -> None:
    fields = [("x", 4, "F", 1), ("y", 4, "F", 1), ("z", 4, "F", 1), ("rgb", 4, "U", 1)]
    path.write_bytes(pcd_bytes(fields, {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2]}, data="binary"))


def _big_npy(path: Path, points: np.ndarray) -> None:
    np.save(path, points.astype(np.float32))


@pytest.mark.parametrize("name, writer", [("big.ply", _big_binary_ply), ("big.pcd", _big_binary_pcd),
                                          ("big.npy", _big_npy)])
def test_a_million_binary_points_round_trip(tmp_path, name, writer):
    """A sensor-sized cloud reads back whole (its speed is the benchmark's, not a test's)."""
    points = (np.arange(3_000_000, dtype=np.float64).reshape(-1, 3) % 1000) / 8.0
    path = tmp_path / name
    writer(path, points)
    assert_cloud(read_cloud(path), points)


# ---- refusals: the file itself --------------------------------------------------------------------------------

def test_missing_file(tmp_path):
    refused(tmp_path / "nowhere.ply", "file does not exist")


def test_directory(tmp_path):
    (tmp_path / "dir.pcd").mkdir()
    refused(tmp_path / "dir.pcd", "is a directory")


def test_unreadable_file(tmp_path, monkeypatch):
    """A file the process may not read (the OS's refusal, as root would not get it from chmod: simulated)."""
    import builtins

    path = tmp_path / "locked.npy"
    np.save(path, POINTS_M)
    real_open = builtins.open

    def refusing_open(file, *args, **kwargs):
        if str(file) == str(path):
            raise PermissionError(13, "Permission denied", str(file))
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", refusing_open)
    refused(path, "cannot read file", "Permission denied")


@pytest.mark.parametrize("name", ["cloud.xyz", "cloud.stl", "cloud.ply.gz"])
def test_unknown_suffix_names_the_accepted_ones(tmp_path, name):
    path = write(tmp_path, name, b"1 2 3\n")
    error = refused(path, "unknown point cloud file type", ".ply, .pcd, .npy")
    assert error.value == path.suffix


def test_no_suffix(tmp_path):
    refused(write(tmp_path, "cloud", b"1 2 3\n"), "no file suffix", ".ply, .pcd, .npy")


def test_file_over_the_byte_limit_is_refused_before_reading(tmp_path, monkeypatch):
    path = write(tmp_path, "cloud.ply", ply_bytes("ascii", [("vertex", XYZ_DOUBLE, vertex_rows_xyz(POINTS_M))]))
    monkeypatch.setattr(cloud_files, "MAX_CLOUD_FILE_BYTES", 100)
    refused(path, f"file too large ({path.stat().st_size} bytes, at most 100 bytes)")


@pytest.mark.parametrize("name", ["empty.ply", "empty.pcd", "empty.npy"])
def test_zero_byte_file(tmp_path, name):
    refused(write(tmp_path, name, b""), "file is empty (0 bytes)")


# ---- refusals: the points -------------------------------------------------------------------------------------

def _empty_files(tmp_path: Path) -> list[Path]:
    ply = write(tmp_path, "e.ply", ply_bytes("binary_little_endian", [("vertex", XYZ_DOUBLE, []), FACE[:2] + ([],)]))
    ply_ascii = write(tmp_path, "ea.ply", ply_bytes("ascii", [("vertex", XYZ_DOUBLE, [])]))
    fields = [("x", 4, "F", 1), ("y", 4, "F", 1), ("z", 4, "F", 1)]
    nothing = np.zeros(0)
    pcds = [write(tmp_path, f"e_{data}.pcd", pcd_bytes(fields, {"x": nothing, "y": nothing, "z": nothing},
                                                        data=data, width=0)) for data in ("ascii", "binary")]
    np.save(tmp_path / "e.npy", np.zeros((0, 3)))
    return [ply, ply_ascii, *pcds, tmp_path / "e.npy"]


def test_empty_cloud(tmp_path):
    for path in _empty_files(tmp_path):
        refused(path, "empty cloud")


def _with_bad_points(tmp_path: Path, points: np.ndarray) -> list[Path]:
    paths = [write(tmp_path, f"bad_{fmt}.ply", ply_bytes(fmt, [("vertex", XYZ_DOUBLE, vertex_rows_xyz(points))]))
             for fmt in PLY_FORMATS]
    fields = [("x", 8, "F", 1), ("y", 8, "F", 1), ("z", 8, "F", 1)]
    columns = {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2]}
    paths += [write(tmp_path, f"bad_{data}.pcd", pcd_bytes(fields, columns, data=data)) for data in ("ascii", "binary")]
    np.save(tmp_path / "bad.npy", points)
    return paths + [tmp_path / "bad.npy"]


def test_nan_and_inf_coordinates_are_counted_and_located(tmp_path):
    points = POINTS_M[:10].copy()
    points[3, 1] = np.nan
    points[7, 2] = -np.inf
    points[8] = np.nan
    for path in _with_bad_points(tmp_path, points):
        refused(path, "3 of 10 points have a NaN or infinite coordinate", "first at point index 3")


def test_more_points_than_the_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(cloud_files, "MAX_CLOUD_POINTS", 5)
    for path in _with_bad_points(tmp_path, POINTS_M[:6]):
        refused(path, "too many points: 6, more than the limit of 5")


def test_point_limit_is_checked_from_the_header(tmp_path, monkeypatch):
    """A header declaring too many points is refused before its (here absent) body is read."""
    monkeypatch.setattr(cloud_files, "MAX_CLOUD_POINTS", 1000)
    ply = write(tmp_path, "huge.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 99999999\n"
                                      b"property float x\nproperty float y\nproperty float z\nend_header\n")
    pcd = write(tmp_path, "huge.pcd", b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 99999999\nDATA binary\n")
    for path in (ply, pcd):
        refused(path, "too many points: 99999999, more than the limit of 1000")


# ---- refusals: .npy -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("shape", [(10, 2), (10, 4), (30,), (3,), (2, 5, 3), (3, 10), ()])
def test_npy_wrong_shape(tmp_path, shape):
    path = tmp_path / "cloud.npy"
    np.save(path, np.zeros(shape))
    refused(path, f"array of shape {shape}, expected (N, 3)")


@pytest.mark.parametrize("array, needle", [
    (np.array([[1, 2, 3], [4, 5, None]], dtype=object), "non-numeric dtype object"),
    (np.array([["1", "2", "3"]]), "non-numeric dtype <U1"),
    (np.array([[b"1", b"2", b"3"]]), "non-numeric dtype |S1"),
    (np.zeros(3, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")]), "non-numeric dtype"),
    (np.zeros((4, 3), dtype=bool), "dtype bool is not a coordinate type"),
    (np.zeros((4, 3), dtype=complex), "dtype complex128 is not a coordinate type"),
])
def test_npy_non_numeric_dtype(tmp_path, array, needle):
    path = tmp_path / "cloud.npy"
    np.save(path, array)  # np.save pickles the object array; read_cloud never unpickles
    refused(path, needle, "need an integer or floating-point array")


@pytest.mark.parametrize("content", [b"\x93NUMPY garbage", b"PK\x03\x04 a zip, not an array",
                                     b"1 2 3\n4 5 6\n", b"\x80\x04\x95pickle"], ids=["magic", "npz", "text", "pickle"])
def test_npy_not_a_valid_npy(tmp_path, content):
    refused(write(tmp_path, "cloud.npy", content), "not a valid .npy file")


def test_npz_renamed_npy(tmp_path):
    np.savez(tmp_path / "cloud.npz", points=POINTS_M)
    os.replace(tmp_path / "cloud.npz", tmp_path / "cloud.npy")
    refused(tmp_path / "cloud.npy", "not a valid .npy file")


def test_npy_truncated_data(tmp_path):
    path = tmp_path / "cloud.npy"
    np.save(path, POINTS_M)
    path.write_bytes(path.read_bytes()[:-20])
    refused(path, "not a valid .npy file", "truncated or corrupt data for shape (50, 3)")


# ---- refusals: not a point cloud (PLY) ------------------------------------------------------------------------

def test_ply_without_a_vertex_element(tmp_path):
    path = write(tmp_path, "faces.ply", ply_bytes("ascii", [FACE]))
    error = refused(path, "not a point cloud", "no 'vertex' element")
    assert error.value == ["face"]


@pytest.mark.parametrize("props, needle", [
    ([("float", "x"), ("float", "y")], "the 'vertex' element has no z property"),
    ([("float", "a"), ("float", "b"), ("float", "c")], "has no x, y, z properties"),
    ([("float", "x"), ("float", "y"), ("float", "z"), ("float", "x")], "has 2 x properties"),
])
def test_ply_vertex_without_xyz(tmp_path, props, needle):
    rows = [tuple(range(len(props)))] * 3
    refused(write(tmp_path, "v.ply", ply_bytes("binary_little_endian", [("vertex", props, rows)])),
            "not a point cloud", needle)


def test_ply_vertex_list_property_is_refused(tmp_path):
    props = XYZ_DOUBLE + [("list uchar float", "weights")]
    rows = [(1.0, 2.0, 3.0, (0.5,))]
    refused(write(tmp_path, "v.ply", ply_bytes("ascii", [("vertex", props, rows)])),
            "list property 'weights'", "not supported")


def _header(*lines: str) -> bytes:
    return ("\n".join(lines) + "\n").encode()


GOOD_VERTEX = ("element vertex 1", "property float x", "property float y", "property float z")


@pytest.mark.parametrize("content, needle", [
    (b"solid cube\nfacet normal 0 0 1\n", "not a PLY file: it does not start with a 'ply' line"),
    (_header("ply", "format ascii 1.0", *GOOD_VERTEX, "end_header") + b"1 2 3\n",
     None),  # control: valid
    (_header("ply", "format ascii 2.0", *GOOD_VERTEX, "end_header", "1 2 3"), "unsupported PLY version 2.0"),
    (_header("ply", "format binary 1.0", *GOOD_VERTEX, "end_header"), "malformed header line 2"),
    (_header("ply", *GOOD_VERTEX, "end_header", "1 2 3"), "the header has no 'format' line"),
    (_header("ply", "format ascii 1.0", "element vertex many", "end_header"), "malformed header line 3"),
    (_header("ply", "format ascii 1.0", "element vertex -1", "end_header"), "count of 0 or more"),
    (_header("ply", "format ascii 1.0", "property float x", "end_header"), "property before any element"),
    (_header("ply", "format ascii 1.0", "element vertex 1", "property float128 x", "end_header"),
     "unknown property type 'float128'"),
    (_header("ply", "format ascii 1.0", "element face 1", "property list float int idx", "end_header"),
     "integer count type"),
    (_header("ply", "format ascii 1.0", *GOOD_VERTEX, "texture foo", "end_header"), "unknown keyword 'texture'"),
    (_header("ply", "format ascii 1.0", *GOOD_VERTEX), "the header ends without a end_header line"),
    (b"ply\n" + b"comment " + b"x" * (1 << 20) + b"\n", "no end_header line in the first 1048576 bytes"),
])
def test_ply_malformed_header(tmp_path, content, needle):
    path = write(tmp_path, "h.ply", content)
    if needle is None:
        assert_cloud(read_cloud(path), np.array([[1.0, 2.0, 3.0]]))
        return
    refused(path, needle)


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian"])
@pytest.mark.parametrize("before", [[], [FACE], [MIXED_FACE]], ids=["vertex-only", "face-first", "varying-first"])
def test_ply_truncated_binary_body(tmp_path, fmt, before):
    content = ply_bytes(fmt, before + [("vertex", XYZ_DOUBLE, vertex_rows_xyz(POINTS_M))])
    path = write(tmp_path, "t.ply", content[:-5])
    refused(path, "not a PLY cloud: truncated binary body", "50 vertices of 24 bytes need 1200 bytes, 1195 remain")


def test_ply_truncated_inside_a_list_element(tmp_path):
    content = ply_bytes("binary_little_endian", [MIXED_FACE, ("vertex", XYZ_DOUBLE, vertex_rows_xyz(POINTS_M))])
    header_bytes = content.index(b"end_header\n") + len(b"end_header\n")
    refused(write(tmp_path, "t.ply", content[:header_bytes + 20]), "truncated binary body inside element 'face'")


def test_ply_truncated_ascii_body(tmp_path):
    content = ply_bytes("ascii", [FACE, ("vertex", XYZ_DOUBLE, vertex_rows_xyz(POINTS_M))])
    path = write(tmp_path, "t.ply", b"\n".join(content.split(b"\n")[:-11]) + b"\n")
    refused(path, "truncated ascii body: 50 vertex lines declared after 3 lines of earlier elements, 40 found")


@pytest.mark.parametrize("row, needle", [("1 2 abc", "vertex 1 has 'abc', not a number"),
                                         ("1 2", "vertex 1 has 2 values, the header declares 3 properties"),
                                         ("1 2 3 4", "vertex 1 has 4 values")])
def test_ply_malformed_ascii_body(tmp_path, row, needle):
    content = _header("ply", "format ascii 1.0", "element vertex 3", "property float x", "property float y",
                      "property float z", "end_header", "1 2 3", row, "7 8 9")
    refused(write(tmp_path, "m.ply", content), "malformed ascii body", needle)


def test_ply_ascii_body_with_one_value_too_many_everywhere(tmp_path):
    content = _header("ply", "format ascii 1.0", *GOOD_VERTEX, "end_header", "1 2 3 4")
    refused(write(tmp_path, "m.ply", content), "vertex 0 has 4 values, the header declares 3 properties")


def test_ply_varying_lists_before_vertex_are_walked_only_up_to_the_point_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(cloud_files, "MAX_CLOUD_POINTS", 3)
    path = write(tmp_path, "m.ply", ply_bytes("binary_little_endian", [MIXED_FACE, ("vertex", XYZ_DOUBLE,
                                                                                       [(1.0, 2.0, 3.0)])]))
    refused(path, "element 'face' before 'vertex' has lists of varying lengths and 4 entries",
            "write the 'vertex' element first")


def test_ply_elements_without_properties_are_skipped(tmp_path):
    content = _header("ply", "format binary_little_endian 1.0", "element nothing 1000000000000", *GOOD_VERTEX,
                      "end_header") + struct.pack("<3f", 1, 2, 3)
    assert_cloud(read_cloud(write(tmp_path, "e.ply", content)), np.array([[1.0, 2.0, 3.0]]))


# ---- refusals: not a point cloud (PCD) ------------------------------------------------------------------------

XYZ_PCD = [("x", 4, "F", 1), ("y", 4, "F", 1), ("z", 4, "F", 1)]


def _pcd(header_lines: list[str], body: bytes = b"") -> bytes:
    return ("\n".join(header_lines) + "\n").encode() + body


PCD_OK = ["VERSION 0.7", "FIELDS x y z", "SIZE 4 4 4", "TYPE F F F", "COUNT 1 1 1", "WIDTH 2", "HEIGHT 1",
          "VIEWPOINT 0 0 0 1 0 0 0", "POINTS 2"]


@pytest.mark.parametrize("lines, needle", [
    (PCD_OK + ["DATA ascii"], None),  # control: valid
    (["VERSION 0.7", "SIZE 4 4 4", "TYPE F F F", "WIDTH 2", "POINTS 2", "DATA ascii"], "has no FIELDS line"),
    ([l.replace("FIELDS x y z", "FIELDS x y intensity") for l in PCD_OK] + ["DATA ascii"],
     "the PCD FIELDS have no z (need x y z)"),
    ([l.replace("FIELDS x y z", "FIELDS a b c") for l in PCD_OK] + ["DATA ascii"], "have no x, y, z"),
    ([l.replace("COUNT 1 1 1", "COUNT 1 2 1") for l in PCD_OK] + ["DATA ascii"], "field y has COUNT 2"),
    ([l.replace("COUNT 1 1 1", "COUNT 1 1") for l in PCD_OK] + ["DATA ascii"], "COUNT has 2 values for 3 FIELDS"),
    ([l.replace("SIZE 4 4 4", "SIZE 4 4 3") for l in PCD_OK] + ["DATA binary"], "TYPE F with SIZE 3"),
    ([l.replace("TYPE F F F", "TYPE F F Q") for l in PCD_OK] + ["DATA binary"], "TYPE Q with SIZE 4"),
    ([l.replace("POINTS 2", "POINTS 3") for l in PCD_OK] + ["DATA ascii"], "WIDTH 2 x HEIGHT 1 is not POINTS 3"),
    ([l.replace("WIDTH 2", "WIDTH two") for l in PCD_OK] + ["DATA ascii"], "WIDTH needs integers"),
    (PCD_OK + ["COLOR red", "DATA ascii"], "unknown keyword 'COLOR'"),
    (PCD_OK + ["WIDTH 2", "DATA ascii"], "second WIDTH line"),
    (PCD_OK + ["DATA xml"], "DATA must be ascii or binary"),
    ([l for l in PCD_OK if not l.startswith(("SIZE", "TYPE"))] + ["DATA binary"], "needs SIZE and TYPE"),
    (["ply", "format ascii 1.0"], "not a PCD cloud: malformed header line 1: unknown keyword 'PLY'"),
])
def test_pcd_malformed_header(tmp_path, lines, needle):
    path = write(tmp_path, "h.pcd", _pcd(lines, b"1 2 3\n4 5 6\n"))
    if needle is None:
        assert_cloud(read_cloud(path), np.array([[1.0, 2, 3], [4, 5, 6]]))
        return
    refused(path, needle)


def test_pcd_header_without_data_line(tmp_path):
    refused(write(tmp_path, "h.pcd", _pcd(PCD_OK)), "not a PCD cloud: the header ends without a DATA line")


def test_pcd_binary_compressed_says_how_to_convert(tmp_path):
    path = write(tmp_path, "c.pcd", _pcd(PCD_OK + ["DATA binary_compressed"], b"\x10\x00\x00\x00\x18\x00\x00\x00"))
    refused(path, "binary_compressed is not supported", "pcl_convert_pcd_ascii_binary")


def test_pcd_truncated_binary_body(tmp_path):
    columns = {"x": POINTS_M[:, 0], "y": POINTS_M[:, 1], "z": POINTS_M[:, 2]}
    content = pcd_bytes(XYZ_PCD, columns, data="binary")
    refused(write(tmp_path, "t.pcd", content[:-1]), "truncated binary body: 50 points of 12 bytes need 600 bytes, "
                                                     "599 remain")


def test_pcd_ascii_rows_do_not_match_points(tmp_path):
    columns = {"x": POINTS_M[:, 0], "y": POINTS_M[:, 1], "z": POINTS_M[:, 2]}
    content = pcd_bytes(XYZ_PCD, columns, data="ascii")
    refused(write(tmp_path, "short.pcd", content.rsplit(b"\n", 3)[0] + b"\n"),
            "truncated ascii body: POINTS 50 declared, 48 data rows found")
    refused(write(tmp_path, "long.pcd", content + b"1 2 3\n"), "51 data rows, more than POINTS 50")


@pytest.mark.parametrize("row, needle", [("1 2 x", "point 1 has 'x', not a number"),
                                         ("1 2", "point 1 has 2 values, the header declares 3 values")])
def test_pcd_malformed_ascii_body(tmp_path, row, needle):
    refused(write(tmp_path, "m.pcd", _pcd(PCD_OK + ["DATA ascii"], f"1 2 3\n{row}\n".encode())),
            "malformed ascii body", needle)
