"""Viewer files from the snapshots, read back by readers that follow the formats, not
by the writer's code: a parser of the LAMMPS dump format (as OVITO and LIGGGHTS read
it) written here from its documentation, and meshio for legacy VTK (as ParaView reads it)."""
from __future__ import annotations

import os
import subprocess
import sys

import meshio
import numpy as np
import pytest

from sedtrans.results import read_result
from sedtrans.run import run_scene

from conftest import QUICK, TINY  # the tests' tiny scene and short run control


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny-export")
    path = run_scene(TINY, QUICK, out, progress=False, cache=tmp_path_factory.getbasetemp() / "issue12-beds")
    return read_result(path)


def _export(run_dir, fmt):
    res = subprocess.run([sys.executable, "-m", "sedtrans.cli", "export", str(run_dir), "--format", fmt],
                         capture_output=True, text=True, timeout=120, env=os.environ)
    assert res.returncode == 0, res.stderr
    return run_dir / "export"


def read_lammps_dump(path):
    """Frames of a LAMMPS text dump (``dump atom/custom`` layout): each frame is the items
    ``ITEM: TIMESTEP`` (one integer), ``ITEM: NUMBER OF ATOMS`` (one integer), ``ITEM:
    BOX BOUNDS`` with the three boundary flags and three lines ``lo hi``, and ``ITEM:
    ATOMS`` with the column names, followed by one line per atom."""
    lines = path.read_text().splitlines()
    frames, i = [], 0
    while i < len(lines):
        assert lines[i] == "ITEM: TIMESTEP", f"line {i + 1}: {lines[i]!r}"
        step = int(lines[i + 1])
        assert lines[i + 2] == "ITEM: NUMBER OF ATOMS"
        n = int(lines[i + 3])
        head = lines[i + 4].split()
        assert head[:3] == ["ITEM:", "BOX", "BOUNDS"] and len(head) == 6
        bounds = [tuple(float(v) for v in lines[i + 5 + k].split()) for k in range(3)]
        cols = lines[i + 8].split()
        assert cols[:2] == ["ITEM:", "ATOMS"]
        names = cols[2:]
        table = np.array([[float(v) for v in ln.split()] for ln in lines[i + 9:i + 9 + n]])
        assert table.shape == (n, len(names))
        frames.append({"step": step, "flags": head[3:], "bounds": bounds,
                       "atoms": {name: table[:, j] for j, name in enumerate(names)}})
        i += 9 + n
    return frames


def test_lammps_dump_holds_every_snapshot_exactly(tiny):
    frames = read_lammps_dump(_export(tiny.path.parent, "ovito") / "grains.dump")
    snaps = tiny.snapshots()
    assert len(frames) == len(snaps["t"]) > 3
    dt, z_ref = tiny.attrs["timestep"], tiny.attrs["z_reference"]
    for k, fr in enumerate(frames):
        assert fr["step"] == round(snaps["t"][k] / dt)
        assert fr["flags"] == ["pp", "ff", "ff"]    # periodic in x; the planar box is not periodic in y
        assert fr["bounds"][0] == (0.0, TINY.length) and fr["bounds"][1] == (0.0, TINY.width)
        assert fr["bounds"][2] == pytest.approx((-z_ref, TINY.box_height - z_ref), rel=1e-8)
        a = fr["atoms"]
        assert set(a) == {"id", "type", "radius", "x", "y", "z", "vx", "vz"}
        np.testing.assert_array_equal(a["id"], snaps["id"])
        for name in ("x", "y", "z", "vx", "vz"):   # float32 written with 9 digits: exact
            np.testing.assert_array_equal(a[name].astype(np.float32), snaps[name][k])
        np.testing.assert_array_equal(a["radius"].astype(np.float32), snaps["radius"])
        assert (a["z"] > fr["bounds"][2][0]).all() and (a["z"] < fr["bounds"][2][1]).all()


def test_vtk_files_read_back_with_meshio(tiny):
    directory = _export(tiny.path.parent, "vtk")
    snaps = tiny.snapshots()
    files = sorted(directory.glob("grains_*.vtk"))
    assert [f.name for f in files] == [f"grains_{k:04d}.vtk" for k in range(len(snaps["t"]))]
    for k in (0, len(files) - 1):
        mesh = meshio.read(files[k])
        n = len(snaps["id"])
        assert mesh.points.shape == (n, 3)
        np.testing.assert_array_equal(mesh.points.astype(np.float32),
                                      np.column_stack([snaps["x"][k], snaps["y"][k], snaps["z"][k]]))
        assert [c.type for c in mesh.cells] == ["vertex"] and len(mesh.cells[0].data) == n
        np.testing.assert_array_equal(mesh.point_data["radius"].ravel().astype(np.float32), snaps["radius"])
        np.testing.assert_array_equal(mesh.point_data["id"].ravel(), snaps["id"])
        v = mesh.point_data["velocity"].astype(np.float32)
        np.testing.assert_array_equal(v[:, 0], snaps["vx"][k])
        np.testing.assert_array_equal(v[:, 2], snaps["vz"][k])
        assert (v[:, 1] == 0).all()


def test_unknown_export_format_is_refused(tiny):
    res = subprocess.run([sys.executable, "-m", "sedtrans.cli", "export", str(tiny.path.parent), "--format", "xyz"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "invalid choice: 'xyz'" in res.stderr
