"""Hand-written VTK XML writers/readers for particle snapshots (ParaView).

No dependency beyond numpy + stdlib.  Files are VTK XML ``UnstructuredGrid``
(``.vtu``) with one ``VTK_VERTEX`` cell per particle and inline
``format="binary"`` DataArrays: each array is base64(UInt64 byte count) followed
by base64(raw little-endian bytes), encoded separately, as VTK itself writes
uncompressed binary data.  Time series are listed in a ``.pvd`` collection.

Units are whatever the caller stores (the simulator uses SI: m, m/s, kg/m^3, Pa).
All files are written atomically (``path + ".tmp"`` then ``os.replace``).
"""

from __future__ import annotations

import base64
import os
import xml.etree.ElementTree as ET

import numpy as np

__all__ = ["write_vtu", "read_vtu", "PvdWriter", "write_text_atomic"]

_VTK_VERTEX = 1
_HEADER = np.dtype("<u8")
_HEADER_B64_LEN = 12  # base64 length of one 8-byte header
_NP_TO_VTK = {
    "float32": "Float32", "float64": "Float64",
    "int8": "Int8", "uint8": "UInt8", "int16": "Int16", "uint16": "UInt16",
    "int32": "Int32", "uint32": "UInt32", "int64": "Int64", "uint64": "UInt64",
}
_VTK_TO_NP = {v: np.dtype(k).newbyteorder("<") for k, v in _NP_TO_VTK.items()}


def write_text_atomic(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` via ``path + ".tmp"``, fsync, ``os.replace``."""
    path = os.fspath(path)
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _as_vtk_array(name: str, a, n: int, allow_nonfinite: bool) -> np.ndarray:
    """Validate one point-data array: (n,) scalar or (n,2)/(n,3) vector -> C-contiguous LE array."""
    a = np.asarray(a)
    if a.dtype == np.bool_:
        a = a.astype(np.uint8)
    if a.dtype.name not in _NP_TO_VTK:
        raise ValueError(f"array {name!r}: unsupported dtype {a.dtype}")
    if a.ndim == 2 and a.shape[1] == 2:  # pad 2-vectors so ParaView shows vectors
        a = np.concatenate([a, np.zeros((a.shape[0], 1), a.dtype)], axis=1)
    if not (a.ndim == 1 or (a.ndim == 2 and a.shape[1] == 3)) or a.shape[0] != n:
        raise ValueError(f"array {name!r}: shape {a.shape}, expected ({n},), ({n},2) or ({n},3)")
    if a.dtype.kind == "f" and not allow_nonfinite and not np.all(np.isfinite(a)):
        bad = int(np.count_nonzero(~np.isfinite(a)))
        raise ValueError(f"array {name!r} has {bad} non-finite values (NaN/inf); "
                         "pass allow_nonfinite=True to write anyway")
    return np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("<"))


def _data_array(parent: ET.Element, name: str | None, a: np.ndarray) -> None:
    attrs = {"type": _NP_TO_VTK[a.dtype.name]}
    if name is not None:
        attrs["Name"] = name
    if a.ndim == 2:
        attrs["NumberOfComponents"] = str(a.shape[1])
    attrs["format"] = "binary"
    el = ET.SubElement(parent, "DataArray", attrs)
    raw = a.tobytes()
    el.text = (base64.b64encode(np.array(len(raw), _HEADER).tobytes())
               + base64.b64encode(raw)).decode("ascii")


def write_vtu(path, points, point_data: dict | None = None, *, allow_nonfinite: bool = False) -> None:
    """Write particles as a VTK XML UnstructuredGrid (one VTK_VERTEX cell per point).

    points: (n, 2) or (n, 3) float32/float64 positions [m]; 2D points get z = 0.
    point_data: name -> (n,) scalar (float32/float64/int8/uint8/int32/...; bool is
        stored as UInt8) or (n, 2)/(n, 3) vector (2-vectors are padded with a zero
        third component).
    Raises ValueError on bad shapes/dtypes or on NaN/inf in points or float arrays
    unless ``allow_nonfinite=True``.  Written atomically.
    """
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3):
        raise ValueError(f"points: shape {pts.shape}, expected (n, 2) or (n, 3)")
    if pts.dtype not in (np.float32, np.float64):
        pts = pts.astype(np.float64)
    n = pts.shape[0]
    pts = _as_vtk_array("points", pts, n, allow_nonfinite)
    arrays = {str(k): _as_vtk_array(str(k), v, n, allow_nonfinite)
              for k, v in (point_data or {}).items()}

    root = ET.Element("VTKFile", {"type": "UnstructuredGrid", "version": "1.0",
                                  "byte_order": "LittleEndian", "header_type": "UInt64"})
    piece = ET.SubElement(ET.SubElement(root, "UnstructuredGrid"), "Piece",
                          {"NumberOfPoints": str(n), "NumberOfCells": str(n)})
    pd = ET.SubElement(piece, "PointData")
    for name, a in arrays.items():
        _data_array(pd, name, a)
    _data_array(ET.SubElement(piece, "Points"), None, pts)
    cells = ET.SubElement(piece, "Cells")
    _data_array(cells, "connectivity", np.arange(n, dtype="<i8"))
    _data_array(cells, "offsets", np.arange(1, n + 1, dtype="<i8"))
    _data_array(cells, "types", np.full(n, _VTK_VERTEX, dtype="<u1"))
    write_text_atomic(path, '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n")


def _decode(el: ET.Element) -> np.ndarray:
    """Decode one binary inline DataArray written by :func:`write_vtu`."""
    if el.get("format") != "binary":
        raise ValueError(f"DataArray {el.get('Name')!r}: only format='binary' is supported")
    text = "".join((el.text or "").split())
    nbytes = int(np.frombuffer(base64.b64decode(text[:_HEADER_B64_LEN]), _HEADER)[0]) if text else 0
    raw = base64.b64decode(text[_HEADER_B64_LEN:])[:nbytes]
    a = np.frombuffer(raw, _VTK_TO_NP[el.get("type")]).copy()
    ncomp = int(el.get("NumberOfComponents", "1"))
    return a.reshape(-1, ncomp) if ncomp > 1 else a


def read_vtu(path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Read a file written by :func:`write_vtu`.

    Returns (points (n, 3), {name: (n,) or (n, 3) array}); dtypes are as written
    (native byte order).  Only our own layout (uncompressed binary, UInt64 header).
    """
    root = ET.parse(os.fspath(path)).getroot()
    if root.get("header_type", "UInt32") != "UInt64" or root.get("byte_order") != "LittleEndian":
        raise ValueError("read_vtu supports only LittleEndian files with header_type='UInt64'")
    piece = root.find("UnstructuredGrid/Piece")
    n = int(piece.get("NumberOfPoints"))
    points = _decode(piece.find("Points/DataArray")).reshape(n, 3)
    data = {el.get("Name"): _decode(el) for el in piece.findall("PointData/DataArray")}
    return points.astype(points.dtype.newbyteorder("=")), {
        k: v.astype(v.dtype.newbyteorder("=")) for k, v in data.items()}


class PvdWriter:
    """A ``.pvd`` collection listing (time, part, file) entries, rewritten atomically on each add.

    The file is always a valid PVD listing exactly the datasets added so far.
    ``resume_time``: if given and ``path`` exists, keep its entries with
    timestep <= resume_time (for restarts) instead of starting empty.
    """

    def __init__(self, path, resume_time: float | None = None):
        self.path = os.fspath(path)
        self.entries: list[dict[str, str]] = []  # attribute dicts, in file order
        if resume_time is not None and os.path.exists(self.path):
            for ds in ET.parse(self.path).getroot().iter("DataSet"):
                if float(ds.get("timestep")) <= resume_time:
                    self.entries.append(dict(ds.attrib))
        self._write()

    def add(self, time: float, vtu_relative_path: str, part: int = 0, group: str = "") -> None:
        """Append a DataSet (time [s], file path relative to the .pvd's folder) and rewrite.

        Adding a file already listed replaces its entry instead of duplicating it.
        """
        entry = {"timestep": repr(float(time)), "group": group, "part": str(int(part)),
                 "file": str(vtu_relative_path).replace(os.sep, "/")}
        self.entries = [e for e in self.entries if e["file"] != entry["file"]] + [entry]
        self._write()

    def _write(self) -> None:
        root = ET.Element("VTKFile", {"type": "Collection", "version": "0.1",
                                      "byte_order": "LittleEndian"})
        coll = ET.SubElement(root, "Collection")
        for e in self.entries:
            ET.SubElement(coll, "DataSet", e)
        ET.indent(root)
        write_text_atomic(self.path, '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n")
