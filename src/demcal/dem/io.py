"""Snapshots for ParaView: spheres as VTK XML UnstructuredGrid (``.vtu``) with a ``.pvd``
collection index, walls as VTK XML PolyData (``.vtp``). Standard library + numpy only.

>>> writer = VTKWriter("out/run1", every=0.01)        # doctest: +SKIP
>>> sim.attach(writer, every=writer.every)            # doctest: +SKIP

Open ``out/run1/spheres.pvd`` (and ``walls.pvd``) in ParaView; draw the spheres with the
"Point Gaussian" representation (or a Glyph filter, Sphere glyph, scale by ``radius``,
scale factor 2 since the glyph has unit diameter).

Files: ``spheres_<k>.vtu`` (points = sphere centres [m]; point data ``radius`` [m],
``velocity`` [m/s], ``body_id``), ``walls_<k>.vtp`` (triangles, cell data ``wall_group``;
written once when no wall moves), ``spheres.pvd`` and ``walls.pvd`` rewritten after every
snapshot so a run that stops early still leaves a valid index.
"""

from __future__ import annotations

import base64
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from demcal.errors import InputError, check_range

__all__ = ["VTKWriter", "write_vtu", "write_vtp", "write_pvd"]

_VTK_TYPES = {
    np.dtype(np.float64): "Float64",
    np.dtype(np.float32): "Float32",
    np.dtype(np.int32): "Int32",
    np.dtype(np.int64): "Int64",
    np.dtype(np.uint8): "UInt8",
}
_VTK_TRIANGLE = 5
_VTK_VERTEX = 1


def _data_array(name, values, binary, components=None):
    a = np.ascontiguousarray(values)
    if a.dtype not in _VTK_TYPES:
        a = a.astype(np.float64 if a.dtype.kind == "f" else np.int64)
    attrs = f'type="{_VTK_TYPES[a.dtype]}" Name="{name}"'
    if components is not None:
        attrs += f' NumberOfComponents="{components}"'
    if binary:
        raw = a.astype(a.dtype.newbyteorder("<"), copy=False).tobytes()
        payload = base64.b64encode(np.uint64(len(raw)).tobytes() + raw).decode("ascii")
        return f'<DataArray {attrs} format="binary">{payload}</DataArray>'
    if a.dtype.kind == "f":
        text = " ".join(f"{v:.17g}" for v in a.ravel())
    else:
        text = " ".join(str(int(v)) for v in a.ravel())
    return f'<DataArray {attrs} format="ascii">{text}</DataArray>'


def _header(kind, binary):
    extra = ' header_type="UInt64"' if binary else ""
    return (
        '<?xml version="1.0"?>\n'
        f'<VTKFile type="{kind}" version="1.0" byte_order="LittleEndian"{extra}>\n'
    )


def _atomic_write(path, text):
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_vtu(path, points, point_data=None, binary=True):
    """Write points (n, 3) as VTK vertices with point data {name: (n,) or (n, k)}."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(pts)
    parts = [_header("UnstructuredGrid", binary), "<UnstructuredGrid>\n"]
    parts.append(f'<Piece NumberOfPoints="{n}" NumberOfCells="{n}">\n<PointData>\n')
    for name, values in (point_data or {}).items():
        v = np.asarray(values)
        if len(v) != n:
            raise InputError(f"point_data.{name}", f"expected {n} rows, got {len(v)}")
        comp = None if v.ndim == 1 else v.shape[1]
        parts.append(_data_array(name, v, binary, comp) + "\n")
    parts.append("</PointData>\n<Points>\n")
    parts.append(_data_array("Points", pts, binary, 3) + "\n</Points>\n<Cells>\n")
    parts.append(_data_array("connectivity", np.arange(n, dtype=np.int64), binary) + "\n")
    parts.append(_data_array("offsets", np.arange(1, n + 1, dtype=np.int64), binary) + "\n")
    parts.append(_data_array("types", np.full(n, _VTK_VERTEX, np.uint8), binary) + "\n")
    parts.append("</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")
    _atomic_write(path, "".join(parts))


def write_vtp(path, vertices, faces, cell_data=None, binary=True):
    """Write a triangle mesh (vertices (n, 3), faces (m, 3)) as VTK PolyData."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    parts = [_header("PolyData", binary), "<PolyData>\n"]
    parts.append(f'<Piece NumberOfPoints="{len(v)}" NumberOfPolys="{len(f)}">\n<CellData>\n')
    for name, values in (cell_data or {}).items():
        parts.append(_data_array(name, np.asarray(values), binary) + "\n")
    parts.append("</CellData>\n<Points>\n")
    parts.append(_data_array("Points", v, binary, 3) + "\n</Points>\n<Polys>\n")
    parts.append(_data_array("connectivity", f.ravel(), binary) + "\n")
    parts.append(_data_array("offsets", 3 * np.arange(1, len(f) + 1, dtype=np.int64), binary))
    parts.append("\n</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n")
    _atomic_write(path, "".join(parts))


def write_pvd(path, entries):
    """Write a ParaView collection: entries = [(time [s], file name relative to path)]."""
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    coll = ET.SubElement(root, "Collection")
    for t, name in entries:
        ET.SubElement(coll, "DataSet", timestep=f"{t:.9g}", group="", part="0", file=str(name))
    _atomic_write(path, '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n")


def _first_attr(objs, names):
    for o in objs:
        for n in names:
            v = getattr(o, n, None)
            if v is not None:
                return np.asarray(v)
    return None


class VTKWriter:
    """Operation that writes a snapshot of a simulation when called as ``writer(sim)``.

    Parameters
    ----------
    directory : path
        Created if missing.
    every : float [s] or None
        Simulated time between snapshots; calls in between are skipped (so attaching
        the writer to run more often is harmless). None: every call writes.
    binary : bool
        base64-encoded binary arrays (smaller, exact) or ASCII.
    walls : bool
        Also write the walls (``walls_<k>.vtp``; once only if no wall moves).
    resolution : int
        Segments used to draw round walls (discs, cylinders, cones).

    Reads ``sim.t``, ``sim.state.sphere_pos``, the sphere radius (``state.sphere_radius``
    or ``model.sphere_radius``), the sphere velocity (``state.sphere_vel`` or else the
    body velocity ``state.body_vel[state.sphere_body]``), ``state.sphere_body`` and the
    compiled walls ``state.walls`` (live poses; else ``model.walls``).
    """

    def __init__(self, directory, every=None, binary=True, walls=True, resolution=48):
        self.directory = Path(directory)
        self.every = None if every is None else check_range("every", every, 0.0, lo_open=True)
        self.binary = bool(binary)
        self.walls = bool(walls)
        self.resolution = int(check_range("resolution", resolution, 3))
        self.count = 0
        self._last_t = None
        self._sphere_entries = []
        self._wall_entries = []
        self._walls_static_written = False

    def __call__(self, sim):
        t = float(sim.t)
        # the engine fires operations up to half a step early: allow that much
        tol = max(0.5 * float(getattr(sim, "dt", 0.0) or 0.0), 1e-9 * (self.every or 0.0))
        if (
            self.every is not None
            and self._last_t is not None
            and t < self._last_t + self.every - tol
        ):
            return False
        self.write(sim)
        self._last_t = t
        return True

    def write(self, sim):
        """Write one snapshot now (regardless of ``every``)."""
        self.directory.mkdir(parents=True, exist_ok=True)
        state, model = sim.state, sim.model
        t = float(sim.t)
        pos = np.asarray(state.sphere_pos, dtype=np.float64).reshape(-1, 3)
        ns = len(pos)
        radius = _first_attr((state, model), ("sphere_radius",))
        body = _first_attr((state, model), ("sphere_body",))
        vel = _first_attr((state,), ("sphere_vel", "sphere_velocity"))
        if vel is None and body is not None and getattr(state, "body_vel", None) is not None:
            bv = np.asarray(state.body_vel)
            if len(body) >= ns:
                vel = bv[np.asarray(body[:ns], dtype=np.int64)] if len(bv) else None
        data = {}
        if radius is not None:
            data["radius"] = np.asarray(radius, np.float64)[:ns]
        if vel is not None:
            data["velocity"] = np.asarray(vel, np.float64)[:ns].reshape(-1, 3)
        if body is not None:
            data["body_id"] = np.asarray(body, np.int64)[:ns]
        name = f"spheres_{self.count:06d}.vtu"
        write_vtu(self.directory / name, pos, data, self.binary)
        self._sphere_entries.append((t, name))
        write_pvd(self.directory / "spheres.pvd", self._sphere_entries)
        wa = getattr(state, "walls", None)  # the live poses
        if wa is None:
            wa = getattr(model, "walls", None)
        if self.walls and wa is not None and getattr(wa, "n_groups", 0):
            self._write_walls(wa, t)
        self.count += 1

    def _write_walls(self, wa, t):
        moving = bool(np.any(wa.group_motion[:, :6] != 0.0))
        if not moving and self._walls_static_written:
            return
        verts, faces, groups = [], [], []
        offset = 0
        for g in range(wa.n_groups):
            v, f = wa.group_triangles(g, self.resolution)
            verts.append(v)
            faces.append(f + offset)
            groups.append(np.full(len(f), g, np.int32))
            offset += len(v)
        name = f"walls_{self.count:06d}.vtp" if moving else "walls.vtp"
        write_vtp(
            self.directory / name,
            np.vstack(verts),
            np.vstack(faces),
            {"wall_group": np.concatenate(groups)},
            self.binary,
        )
        self._wall_entries.append((t, name))
        write_pvd(self.directory / "walls.pvd", self._wall_entries)
        self._walls_static_written = True


def read_vtk_array(element):
    """Decode one ``<DataArray>`` element (ascii or base64 binary, UInt64 header)."""
    dt = {v: k for k, v in _VTK_TYPES.items()}[element.get("type")]
    text = (element.text or "").strip()
    if element.get("format") == "binary":
        raw = base64.b64decode(text)
        n = int(np.frombuffer(raw[:8], dtype="<u8")[0])
        a = np.frombuffer(raw[8 : 8 + n], dtype=dt.newbyteorder("<"))
    else:
        a = np.array(text.split(), dtype=dt)
    k = int(element.get("NumberOfComponents", "1"))
    return a.reshape(-1, k) if k > 1 else a
