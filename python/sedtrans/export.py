"""The snapshots of a result as files that particle viewers open.

- ``ovito``: one LAMMPS/LIGGGHTS text dump holding every snapshot as a frame
  (``ITEM: TIMESTEP`` ... ``ITEM: ATOMS id type radius x y z vx vz``), the format
  LIGGGHTS's ``dump custom`` writes and OVITO's and ParaView's LAMMPS readers load.
- ``vtk``: one legacy VTK file per snapshot (``DATASET UNSTRUCTURED_GRID`` of
  vertex cells, ASCII: OVITO reads only the text form of legacy VTK, ParaView
  both), with point data ``radius``, ``id`` and ``velocity`` (u_x, 0, u_z) and
  the time in the title line (no ``FIELD`` block before ``POINTS``, which OVITO's
  reader refuses); ParaView and OVITO open the numbered files as one time
  series.  Written with numpy alone.

Positions are in d with z from the reference height (z = 0 where φ = φ_b/2),
as in ``/snapshots``; the box runs from x = 0 to the box length (periodic), y
over the box width, and z from the floor to the top of the box.  The vertical
grain velocity ``vy`` is not recorded (it is zero in the planar geometry), so
neither format invents it, except the third component of the VTK ``velocity``
vector, which is 0.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .results import Result
from .scene import RETIRED, Scene

__all__ = ["FORMATS", "scene_of", "box_of", "write_lammps_dump", "write_vtk_series", "export"]

#: Export formats and the function that writes each.
FORMATS = ("ovito", "vtk")


def scene_of(result: Result) -> Scene:
    """The scene of a result, for its box; a result made before a parameter was retired
    still names it, which the box does not depend on."""
    values = {k: (None if isinstance(v, str) and v == "None" else
                  v.item() if hasattr(v, "item") else v) for k, v in result.scene.items() if k not in RETIRED}
    return Scene.from_dict(values)


def box_of(result: Result) -> dict:
    """The box in the coordinates of the snapshots: bounds (d) and LAMMPS boundary flags."""
    scene = scene_of(result)
    z_ref = float(result.attrs["z_reference"])
    return {"x": (0.0, float(scene.length)), "y": (0.0, float(scene.width)),
            "z": (-z_ref, float(scene.box_height) - z_ref),
            "flags": ("pp", "ff" if scene.planar else "pp", "ff")}


def _snapshots(result: Result) -> dict:
    snaps = result.snapshots()
    if len(snaps.get("t", [])) == 0:
        raise ValueError(f"{result.path}: no snapshots to export (/snapshots/t is empty)")
    return snaps


def _steps(result: Result, t) -> np.ndarray:
    return np.rint(np.asarray(t) / float(result.attrs["timestep"])).astype(np.int64)


def write_lammps_dump(result: Result, path: Path) -> Path:
    """All snapshots as one multi-frame LAMMPS text dump (``ITEM:`` sections per frame)."""
    snaps = _snapshots(result)
    box = box_of(result)
    ids = np.asarray(snaps["id"], np.int64)
    radius = np.asarray(snaps["radius"], np.float64)
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as fh:
        for i, step in enumerate(_steps(result, snaps["t"])):
            fh.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{len(ids)}\n")
            fh.write(f"ITEM: BOX BOUNDS {' '.join(box['flags'])}\n")
            for axis in "xyz":
                lo, hi = box[axis]
                fh.write(f"{lo:.9g} {hi:.9g}\n")
            fh.write("ITEM: ATOMS id type radius x y z vx vz\n")
            cols = np.column_stack([radius, snaps["x"][i], snaps["y"][i], snaps["z"][i], snaps["vx"][i],
                                    snaps["vz"][i]]).astype(np.float64)
            for gid, row in zip(ids, cols):
                # float32 data: 9 significant digits reproduce every value exactly
                fh.write(f"{gid} 1 " + " ".join(f"{v:.9g}" for v in row) + "\n")
    tmp.replace(path)
    return path


def _vtk_frame(path: Path, title: str, t: float, ids, radius, x, y, z, vx, vz) -> None:
    n = len(ids)

    def rows(a, fmt):
        return "\n".join(fmt % tuple(r) for r in a)

    with open(path, "w") as fh:
        fh.write("# vtk DataFile Version 3.0\n")
        fh.write(title[:255].replace("\n", " ") + "\n")
        fh.write("ASCII\nDATASET UNSTRUCTURED_GRID\n")
        # float32 data: 9 significant digits reproduce every value exactly
        fh.write(f"POINTS {n} float\n" + rows(np.column_stack([x, y, z]), "%.9g %.9g %.9g") + "\n")
        fh.write(f"CELLS {n} {2 * n}\n" + "\n".join(f"1 {i}" for i in range(n)) + "\n")
        fh.write(f"CELL_TYPES {n}\n" + "\n".join(["1"] * n) + "\n")  # VTK_VERTEX = 1
        fh.write(f"POINT_DATA {n}\n")
        fh.write("SCALARS radius float 1\nLOOKUP_TABLE default\n" + "\n".join(f"{v:.9g}" for v in radius) + "\n")
        fh.write("SCALARS id int 1\nLOOKUP_TABLE default\n" + "\n".join(str(int(v)) for v in ids) + "\n")
        fh.write("VECTORS velocity float\n" + rows(np.column_stack([vx, np.zeros(n), vz]), "%.9g %.9g %.9g")
                 + "\n")


def write_vtk_series(result: Result, directory: Path, stem: str = "grains") -> list[Path]:
    """One legacy VTK file per snapshot, ``STEM_0000.vtk``, ``STEM_0001.vtk``, ..."""
    snaps = _snapshots(result)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    sc = result.scene
    label = f"s = {sc['density_ratio']:g}, Shields = {sc['shields']:g}, R_e = {sc['reynolds']:g}"
    paths = []
    for i, t in enumerate(snaps["t"]):
        p = directory / f"{stem}_{i:04d}.vtk"
        tmp = p.with_name(p.name + ".tmp")
        _vtk_frame(tmp, f"sedtrans grains at t = {t:.6g} sqrt(d/g), {label}; lengths in d, velocities in "
                   "sqrt(g d)", float(t), snaps["id"], snaps["radius"], snaps["x"][i], snaps["y"][i],
                   snaps["z"][i], snaps["vx"][i], snaps["vz"][i])
        tmp.replace(p)
        paths.append(p)
    return paths


def export(result: Result, fmt: str, directory: Path) -> list[Path]:
    """Write the snapshots of ``result`` in format ``fmt`` (one of :data:`FORMATS`) into ``directory``."""
    if fmt not in FORMATS:
        raise ValueError(f"format = {fmt!r} is not known: one of {', '.join(FORMATS)}")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if fmt == "ovito":
        return [write_lammps_dump(result, directory / "grains.dump")]
    return write_vtk_series(result, directory)
