"""The foundation: the patched engine is built, registers fix rans/column, runs
serially and under MPI, and the build scripts reject bad input clearly."""
from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest

from sedtrans import engine

EXPECTED_SHA = "c18721d9a870c5170f03b91e4f1ffe13335c66ed1f0ff2c64ebd3be91c37867a"


def _help(liggghts) -> str:
    # LIGGGHTS exits with status 1 after printing its help
    return subprocess.run([str(liggghts), "-h"], capture_output=True, text=True).stdout


def test_engine_lists_rans_column_among_fix_styles(liggghts):
    out = _help(liggghts)
    fix_section = out.split("* Fix styles")[1].split("* ")[0]
    assert "rans/column" in fix_section.split()


def test_engine_is_the_patched_3_8_0(liggghts):
    out = _help(liggghts)
    assert "LIGGGHTS-PUBLIC 3.8.0" in out.splitlines()[0]


def _profile(path):
    data = np.genfromtxt(path, names=True)
    last = data[data["step"] == data["step"].max()]
    return last


@pytest.mark.parametrize("nprocs", [1, 2])
def test_smoke_deck_with_the_fix_runs(deck_dir, nprocs):
    engine.run_deck("inputs/smoke_bed.in", deck_dir, nprocs=nprocs, variables={"steps": 1000})
    prof = _profile(deck_dir / "smoke_profile.txt")
    # the column is driven: tau_f reaches rho u_*^2 at the top, u grows upwards
    rho, ustar = 0.954929658551372, 0.3
    assert prof["tau_f"][-1] == pytest.approx(rho * ustar**2, rel=1e-12)
    assert prof["u"][-1] > prof["u"][len(prof) // 2] > 0.0


def test_deck_naming_an_unregistered_fix_style_fails(deck_dir):
    deck = deck_dir / "inputs" / "smoke_bed.in"
    deck.write_text(deck.read_text().replace("rans/column", "rans/columnx"))
    with pytest.raises(engine.LiggghtsError, match="Invalid fix style"):
        engine.run_deck(deck, deck_dir, variables={"steps": 10})


def test_second_build_has_nothing_to_compile(repo):
    if not (repo / "build" / "liggghts-cmake" / "build.ninja").exists():
        pytest.skip("engine built elsewhere (SEDTRANS_LIGGGHTS)")
    out = subprocess.run(["ninja", "-C", str(repo / "build" / "liggghts-cmake"), "-n", "liggghts_bin"],
                         capture_output=True, text=True, check=True).stdout
    assert "Building CXX" not in out and "Linking" not in out


def test_fetch_rejects_a_tarball_with_the_wrong_checksum(repo, tmp_path):
    fake = tmp_path / "liggghts_3.8.0+repack1.orig.tar.xz"
    fake.write_bytes(b"not the upstream tarball")
    res = subprocess.run([str(repo / "liggghts-src-patch" / "fetch.sh"), str(tmp_path / "cache")],
                         env={**os.environ, "LIGGGHTS_SOURCE": str(fake)}, capture_output=True, text=True)
    assert res.returncode != 0
    assert "checksum mismatch" in res.stderr and EXPECTED_SHA in res.stderr
    assert not (tmp_path / "cache" / fake.name).exists()


def test_fetch_accepts_a_verified_user_tarball_without_download(repo, tmp_path):
    cached = repo / "downloads" / "liggghts_3.8.0+repack1.orig.tar.xz"
    if not cached.exists():
        pytest.skip("no cached tarball (LIGGGHTS_SOURCE build)")
    res = subprocess.run([str(repo / "liggghts-src-patch" / "fetch.sh"), str(tmp_path / "cache")],
                         env={**os.environ, "LIGGGHTS_SOURCE": str(cached)}, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "cache" / cached.name).stat().st_size == cached.stat().st_size


def test_missing_tool_is_named(repo, tmp_path):
    """With cmake absent from PATH and installation disabled, sysdeps.sh names it."""
    bindir = tmp_path / "bin"
    bindir.mkdir()
    for tool in ("mpicxx", "mpicc", "mpirun", "ninja", "g++", "gcc", "make", "xz", "patch", "sha256sum",
                 "python3", "bash", "id", "sort", "tr", "cat"):
        found = shutil.which(tool)
        if found:
            (bindir / tool).symlink_to(found)
    res = subprocess.run(["bash", str(repo / "liggghts-src-patch" / "sysdeps.sh")],
                         env={"PATH": str(bindir), "SEDTRANS_NO_INSTALL": "1"}, capture_output=True, text=True)
    assert res.returncode != 0
    assert "cmake" in res.stdout + res.stderr
