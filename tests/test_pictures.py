"""Pictures of the grains: the side view (what is drawn, where, how big, in which
colour), the PNG a run leaves, and the movie (read back with ffprobe)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import matplotlib.image
import matplotlib.pyplot as plt
import numpy as np
import pytest

from sedtrans.pictures import CMAP, grain_movie, grain_picture, side_view
from sedtrans.results import read_result
from sedtrans.run import run_scene

from conftest import QUICK, TINY  # the tests' tiny scene and short run control


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny-pictures")
    path = run_scene(TINY, QUICK, out, progress=False, cache=tmp_path_factory.getbasetemp() / "issue12-beds")
    return read_result(path)


def test_side_view_draws_every_grain_of_the_window_at_its_true_size(tiny):
    snaps = tiny.snapshots()
    x0, window, length = 2.0, 8.0, TINY.length
    fig, ax, coll = side_view(tiny, frame=-1, window=window, x0=x0)
    zmin = ax.get_ylim()[0]
    # by hand: every grain and its periodic images in x that reach into the window
    x, z, r = snaps["x"][-1], snaps["z"][-1], snaps["radius"]
    want = sorted((float(xi + k * length), float(zi), float(2 * ri)) for xi, zi, ri in zip(x, z, r)
                  for k in (-1, 0, 1) if xi + k * length + ri > x0 and xi + k * length - ri < x0 + window
                  and zi + ri > zmin)
    got = sorted((float(a), float(b), float(w)) for (a, b), w in zip(coll.get_offsets(), coll.get_widths()))
    assert len(got) == len(want) > 10
    np.testing.assert_allclose(np.array(got), np.array(want), rtol=1e-6)
    assert ax.get_xlim() == (x0, x0 + window)
    # equal scales: one d is as many pixels across as up
    fig.canvas.draw()
    (px0, py0), (px1, py1) = ax.transData.transform([(0.0, 0.0), (1.0, 1.0)])
    assert px1 - px0 == pytest.approx(py1 - py0, rel=1e-3)
    plt.close(fig)


def test_grains_are_coloured_by_their_horizontal_velocity(tiny):
    snaps = tiny.snapshots()
    fig, ax, coll = side_view(tiny, frame=-1, window=TINY.length)
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba()) / 255.0
    height = rgba.shape[0]
    offsets, colours = coll.get_offsets(), coll.get_array()
    norm, cmap = coll.norm, plt.get_cmap(CMAP)
    # grains whose centre is drawn (a grain reaching into the view from below is drawn
    # with its centre under the axes)
    (zlo, zhi) = ax.get_ylim()
    inside = ((offsets[:, 0] > 0.6) & (offsets[:, 0] < TINY.length - 0.6)
              & (offsets[:, 1] > zlo + 0.6) & (offsets[:, 1] < zhi - 0.6))
    fast = np.flatnonzero(inside)[np.argmax(colours[inside])]
    still = np.flatnonzero(inside)[np.argmin(np.abs(colours[inside]))]
    assert colours[fast] > 1.0 and abs(colours[still]) < 0.05     # a moving grain and a grain at rest
    for i in (fast, still):
        px, py = ax.transData.transform(offsets[i])
        pixel = rgba[int(round(height - py)), int(round(px)), :3]
        np.testing.assert_allclose(pixel, cmap(norm(colours[i]))[:3], atol=0.03)
    # the snapshot's own u_x is what is shown
    match = np.isclose(offsets[fast, 0], snaps["x"][-1]) & np.isclose(offsets[fast, 1], snaps["z"][-1])
    assert snaps["vx"][-1][match][0] == pytest.approx(colours[fast], rel=1e-6)
    plt.close(fig)


def test_grain_picture_is_a_png_of_the_figure(tiny, tmp_path):
    path = grain_picture(tiny, tmp_path / "grains.png", dpi=100)
    img = matplotlib.image.imread(path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert img.shape[1] > 800 and 200 < img.shape[0] < img.shape[1]
    assert img[..., :3].std() > 0.1          # not blank


def _probe(path):
    res = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
                          "stream=codec_name,pix_fmt,nb_read_frames,width,height:format=duration", "-of", "json",
                          str(path)], capture_output=True, text=True, check=True)
    return json.loads(res.stdout)


def test_movie_has_one_h264_frame_per_snapshot(tiny, tmp_path):
    assert shutil.which("ffmpeg"), "ffmpeg is installed by liggghts-src-patch/sysdeps.sh"
    res = subprocess.run([sys.executable, "-m", "sedtrans.cli", "movie", str(tiny.path.parent), "--fps", "5",
                          "--output", str(tmp_path / "grains.mp4")], capture_output=True, text=True, timeout=120,
                         env=os.environ)
    assert res.returncode == 0, res.stderr
    info = _probe(tmp_path / "grains.mp4")
    stream = info["streams"][0]
    n = len(tiny.snapshots()["t"])
    assert stream["codec_name"] == "h264" and stream["pix_fmt"] == "yuv420p"
    assert int(stream["nb_read_frames"]) == n
    assert stream["width"] % 2 == 0 and stream["height"] % 2 == 0
    assert float(info["format"]["duration"]) == pytest.approx(n / 5.0, abs=0.25)


@pytest.mark.parametrize("call,message", [
    (lambda r, p: grain_picture(r, p, frame=999), "frame = 999 is out of range: the result has"),
    (lambda r, p: grain_picture(r, p, window=-1.0), "window = -1.0 must be a length > 0"),
    (lambda r, p: grain_movie(r, p, fps=0.0), "fps = 0.0 must be > 0"),
])
def test_bad_picture_requests_are_refused_naming_the_value(tiny, tmp_path, call, message):
    with pytest.raises(ValueError, match=message):
        call(tiny, tmp_path / "x.png")
