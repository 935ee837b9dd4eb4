"""The committed archive of a campaign (sedtrans.archive): compact copies that give the report
of their store byte for byte, the rules that keep an archive from losing results, the
campaign's resume from it, and the tiny committed store whose report is regenerated bit for bit."""
from __future__ import annotations

import difflib
import json
import os
import shutil

import h5py
import numpy as np
import pytest

from sedtrans import archive, engine, integrity, paper, reproduce, sweep, synthetic
from sedtrans.paths import repo_root
from sedtrans.results import read_result, read_store, read_sweep

TINY = repo_root() / "tests" / "data" / "tiny-store"


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    """A synthetic store with snapshots and its archive."""
    root = tmp_path_factory.mktemp("archive")
    full = synthetic.write_store(root / "full")
    archive.archive_campaign(full, root / "archive")
    return full, root / "archive"


def _store_line(text: str, store) -> str:
    return text.replace(f"`{store}`", "`STORE`")


@pytest.mark.slow
def test_the_archive_of_a_store_gives_its_report_byte_for_byte(stores, tmp_path):
    """The report's numbers from an archive are those of its store: the /derived values are
    computed by the report's own functions (sedtrans.paper.derived); the figures too."""
    full, arc = stores
    a = reproduce.write_report(full, tmp_path / "full" / "REPRODUCTION.md", tmp_path / "full" / "figures")
    b = reproduce.write_report(arc, tmp_path / "arc" / "REPRODUCTION.md", tmp_path / "arc" / "figures")
    assert _store_line(a.read_text(), full) == _store_line(b.read_text(), arc)
    pngs = sorted(p.name for p in (tmp_path / "full" / "figures").glob("*.png"))
    assert len(pngs) == 13
    assert all((tmp_path / "full" / "figures" / p).read_bytes() == (tmp_path / "arc" / "figures" / p).read_bytes()
               for p in pngs)


def test_a_compact_copy_keeps_summary_and_profiles_and_drops_the_bulk(stores):
    full, arc = stores
    for name in ("exchange", "air"):
        t, c = read_sweep(full / name), read_sweep(arc / name)
        assert t["directory"].tolist() == c["directory"].tolist()
        r, k = t.result(0), c.result(0)
        assert k.compact and not r.compact and k.attrs["git_commit"] == r.attrs["git_commit"]
        assert all(np.array_equal(r.profiles[x], k.profiles[x], equal_nan=True) for x in r.profiles)
        assert all(np.array_equal(r.grain_profiles[x], k.grain_profiles[x], equal_nan=True) for x in r.grain_profiles)
        assert {x: float(v) for x, v in r.summary.items()} == pytest.approx(
            {x: float(v) for x, v in k.summary.items()}, nan_ok=True, rel=0, abs=0)
        assert paper.run_vertical_energy(r) == paper.run_vertical_energy(k)
        with h5py.File(k.path) as f:
            assert "snapshots" not in f and "timeseries" not in f and "derived" in f
        with pytest.raises(ValueError, match="compact copy"):
            k.snapshots()
        with pytest.raises(ValueError, match="compact copy"):
            k.timeseries
    ex_full = paper.exchange(full)["runs"][0]["fit"]
    ex_arc = paper.exchange(arc)["runs"][0]["fit"]
    assert ex_full.values == ex_arc.values and ex_full.reason == ex_arc.reason


def test_a_compact_copy_without_derived_values_is_refused(stores, tmp_path):
    _, arc = stores
    path = tmp_path / "result.h5"
    shutil.copyfile(read_sweep(arc / "water").result_paths[0], path)
    with h5py.File(path, "a") as f:
        del f["derived"]
    with pytest.raises(integrity.CorruptFileError, match="no group /derived"):
        read_result(path)


def _copy_sweep(src, dst):
    shutil.copytree(src, dst)
    return dst


def test_an_archive_is_never_replaced_by_fewer_finished_runs(stores, tmp_path):
    full, _ = stores
    source = _copy_sweep(full / "density-s20", tmp_path / "store" / "density-s20")
    target = tmp_path / "archive" / "density-s20"
    assert archive.archive_sweep(source, target)[0] == "written"
    assert archive.archive_sweep(source, target)[0] == "unchanged"
    run = source / read_sweep(source)["directory"][1]
    (run / "result.h5").unlink()
    sweep.record_failure(run, sweep.entries(sweep.read_spec(source))[1].scene, "boom", "RuntimeError", "")
    sweep.collect(source)
    action, message = archive.archive_sweep(source, target)
    assert action == "kept" and "4 finished runs, the store 3" in message
    assert np.isin(read_sweep(target)["status"], ("steady", "not_steady")).all()


def test_a_sweep_with_a_run_not_finished_is_not_archived(stores, tmp_path):
    full, _ = stores
    source = _copy_sweep(full / "density-s200", tmp_path / "density-s200")
    (source / read_sweep(source)["directory"][0] / "result.h5").unlink()
    sweep.collect(source)
    assert archive.archive_sweep(source, tmp_path / "archive" / "density-s200") == (
        "incomplete", "1 of 4 runs not finished: not archived")
    assert not (tmp_path / "archive" / "density-s200").exists()


def test_a_failed_run_is_archived_as_its_row(stores, tmp_path):
    full, _ = stores
    source = _copy_sweep(full / "density-s200", tmp_path / "density-s200")
    run = source / read_sweep(source)["directory"][0]
    (run / "result.h5").unlink()
    sweep.record_failure(run, sweep.entries(sweep.read_spec(source))[0].scene, "boom", "RuntimeError", "")
    sweep.collect(source)
    action, message = archive.archive_sweep(source, tmp_path / "archive" / "density-s200")
    assert action == "written" and message.startswith("3 finished run(s), 1 failed")
    table = read_sweep(tmp_path / "archive" / "density-s200")
    assert table["status"][0] == "failed" and table["error"][0] == "boom" and table.result_paths[0] is None


def test_an_interrupted_swap_is_repaired(stores, tmp_path):
    full, _ = stores
    target = tmp_path / "archive" / "exchange"
    archive.archive_sweep(full / "exchange", target)
    os.replace(target, tmp_path / "archive" / ".exchange.old")      # killed between the two renames
    (tmp_path / "archive" / ".exchange.new").mkdir()
    assert archive.archive_sweep(full / "exchange", target)[0] == "unchanged"
    assert sorted(p.name for p in (tmp_path / "archive").iterdir()) == ["exchange"]


def _specs(arc):
    return {n: sweep.read_spec(arc / n) for n in read_store(arc)}


def test_a_campaign_takes_the_sweeps_of_its_archive_and_runs_the_others(stores, tmp_path, capsys):
    """A complete sweep of the same spec and scene keys counts 0 in the estimate and is not
    run; one whose spec differs runs again, and the log says which and why."""
    _, arc = stores
    specs = _specs(arc)
    assert all(archive.taken(s, arc / n) == (True, "") for n, s in specs.items())
    est = reproduce.estimate(specs, tmp_path / "store", 2, arc)
    assert est["runs"] == 0 and est["wall_seconds"] == 0 and est["archived"] == list(specs)
    counts = reproduce.run_campaign(specs, tmp_path / "store", 2, archive_root=arc)
    assert set(counts) == set(specs) and all(c["archived"] and c["done"] == 0 for c in counts.values())
    assert "water: taken from the archive" in capsys.readouterr().out
    changed = dict(specs)
    changed["water"] = sweep.load_spec(grid={"shields": [0.2, 0.3]}, fixed=specs["water"].fixed,
                                       control=specs["water"].control.to_dict())
    assert archive.taken(changed["water"], arc / "water") == (False, "its spec differs (grid.shields, walk)")
    assert reproduce.estimate(changed, tmp_path / "store", 2, arc)["sweeps"]["water"][0] == 2
    assert reproduce.taken_from_archive(changed, arc) == sorted(n for n in specs if n != "water")
    assert "water: runs again: the archive" in capsys.readouterr().out
    assert archive.taken(specs["water"], tmp_path / "nowhere") == (False, "")


def test_a_campaign_runs_the_sweeps_asked_for_in_their_order(stores, tmp_path, capsys):
    _, arc = stores
    specs = _specs(arc)
    with pytest.raises(ValueError, match=r"unknown sweep\(s\) \['nope'\]"):
        reproduce.run_campaign(specs, tmp_path / "store", 2, archive_root=arc, order=["water", "nope"])
    counts = reproduce.run_campaign(specs, tmp_path / "store", 2, archive_root=arc, order=["water"])
    assert all(c["archived"] and c["done"] == 0 for c in counts.values())    # taken: nothing to run
    with pytest.raises(SystemExit):
        reproduce.main(["full", "--sweeps", "water,nope", "--estimate"])
    assert "--sweeps: unknown sweep(s) ['nope']" in capsys.readouterr().err
    assert reproduce.main(["full", "--sweeps", "water-mid,air", "--estimate"]) == 0
    out = capsys.readouterr().out
    assert "2 sweeps from" in out and "in the order water-mid, air" in out

def test_a_campaign_without_its_engine_runs_and_archives_nothing(stores, tmp_path, monkeypatch):
    """The engine is checked before the first sweep: without it the campaign refuses, naming
    the path, and neither its store nor its archive records a run (an archive of failed runs
    would be taken as finished by the next campaign)."""
    _, arc = stores
    specs = {"water": _specs(arc)["water"]}
    monkeypatch.setenv("SEDTRANS_LIGGGHTS", str(tmp_path / "no-engine"))
    with pytest.raises(engine.LiggghtsError, match="no-engine"):
        reproduce.run_campaign(specs, tmp_path / "store", 2, archive_root=tmp_path / "archive")
    assert not (tmp_path / "archive").exists() and not list((tmp_path / "store").rglob("failed.json"))

def test_a_change_of_the_scene_identity_runs_the_sweep_again(stores, tmp_path):
    _, arc = stores
    target = _copy_sweep(arc / "exchange", tmp_path / "exchange")
    with h5py.File(target / "sweep.h5", "a") as f:      # the scenes' keys as another identity gives them
        d = f["directory"][()]
        del f["directory"]
        f.create_dataset("directory", data=np.array([x + b"x" for x in d], dtype=object), dtype=h5py.string_dtype())
    spec = sweep.read_spec(target)
    assert archive.taken(spec, target) == (False, "its runs differ (2 of 2 scene directories: a default or the "
                                                  "scene identity changed)")


@pytest.mark.slow
def test_the_committed_tiny_store_regenerates_its_report_byte_for_byte(tmp_path):
    """tests/data/tiny-store (tests/data/make_tiny_store.py): the report from a fresh clone is
    the committed one, every byte (no date, no checkout commit; the store named from the
    repository root).  The figures are compared between two renders on this machine only: a
    PNG's pixels depend on the matplotlib and FreeType builds."""
    assert json.loads((TINY / "water" / "sweep.json").read_text())["grid"]
    out = reproduce.write_report(TINY, tmp_path / "a" / "REPRODUCTION.md", tmp_path / "a" / "figures")
    expected = (TINY / "REPRODUCTION.md").read_text()
    diff = "".join(difflib.unified_diff(expected.splitlines(True), out.read_text().splitlines(True), "committed", "now"))
    assert out.read_bytes() == (TINY / "REPRODUCTION.md").read_bytes(), (
        "the report of tests/data/tiny-store changed; if the change is meant, run tests/data/make_tiny_store.py and "
        f"read the diff of its REPRODUCTION.md:\n{diff[:4000]}")
    again = reproduce.write_report(TINY, tmp_path / "b" / "REPRODUCTION.md", tmp_path / "b" / "figures")
    assert again.read_bytes() == out.read_bytes()
    pngs = sorted(p.name for p in (tmp_path / "a" / "figures").glob("*.png"))
    assert len(pngs) == 13
    assert [p for p in pngs if (tmp_path / "a" / "figures" / p).read_bytes() !=
            (tmp_path / "b" / "figures" / p).read_bytes()] == []


def test_diagnose_recomputes_a_row_on_each_bed_and_without_each_run():
    """On the tiny store with its water walk also given as a second bed (water-mid, the same
    runs): each bed alone gives the whole store's value; leaving out each of its finished
    runs in turn gives one variant per run, and the row computed without runs (the column
    solver's z0) never moves."""
    st = paper.load(TINY)
    st["water-mid"] = st["water"]
    rows = reproduce.diagnose(st, ["threshold_water", "z0_smooth"])
    runs = sum(int(t.finished.sum()) for t in st.values())
    by = {(r["key"], r["variant"]): r for r in rows}
    whole = by[("threshold_water", "all")]
    assert whole["runs"] == runs and np.isfinite(whole["ours"])
    for bed in ("bed 1 (water)", "bed 2 (water-mid)"):
        assert by[("threshold_water", bed)]["ours"] == pytest.approx(whole["ours"], rel=1e-9)
    loo = [r for r in rows if r["key"] == "threshold_water" and r["variant"].startswith("without ")]
    assert len(loo) == runs and all(r["runs"] == runs - 1 for r in loo)
    assert {r["ours"] for r in rows if r["key"] == "z0_smooth"} == {by[("z0_smooth", "all")]["ours"]}
    lines = reproduce.diagnosis_lines(rows)
    assert lines[2].startswith("| threshold_water | ") and lines[3].endswith("| none |")
    with pytest.raises(ValueError, match="unknown headline key"):
        reproduce.diagnose(st, ["no_such_row"])

def test_the_tiny_store_is_small_and_compact():
    files = [p for p in TINY.rglob("*") if p.is_file()]
    assert sum(p.stat().st_size for p in files) < 800e3
    results = [p for p in files if p.name == "result.h5"]
    assert results and all(read_result(p).compact for p in results)


def test_the_default_store_is_the_full_campaigns_archive_when_it_holds_sweeps(monkeypatch, tmp_path):
    monkeypatch.delenv("SEDTRANS_STORE", raising=False)
    monkeypatch.setattr(paper, "archive_dir", lambda c: tmp_path / c)
    monkeypatch.setattr(paper, "repo_root", lambda: tmp_path / "repo")
    assert paper.default_store() == tmp_path / "repo" / "results" / "reproduce-quick"
    (tmp_path / "quick" / "water").mkdir(parents=True)
    (tmp_path / "quick" / "water" / "sweep.h5").touch()
    assert paper.default_store() == tmp_path / "quick"
    (tmp_path / "full" / "air").mkdir(parents=True)
    (tmp_path / "full" / "air" / "sweep.h5").touch()
    assert paper.default_store() == tmp_path / "full"


def test_a_campaign_archived_in_part_is_not_the_default_store(monkeypatch, tmp_path):
    """An interrupted full campaign whose exchange sweep alone is archived: the report and the
    notebooks keep reading the complete quick archive until every sweep of reproduce/full is in."""
    monkeypatch.delenv("SEDTRANS_STORE", raising=False)
    monkeypatch.setattr(paper, "archive_dir", lambda c: tmp_path / c)
    monkeypatch.setattr(paper, "repo_root", lambda: tmp_path / "repo")
    for campaign, sweeps in (("full", ("water", "exchange")), ("quick", ("water",))):
        (tmp_path / "repo" / "reproduce" / campaign).mkdir(parents=True)
        for name in sweeps:
            (tmp_path / "repo" / "reproduce" / campaign / f"{name}.toml").touch()
    for store, name in (("quick", "water"), ("full", "exchange")):
        (tmp_path / store / name).mkdir(parents=True)
        (tmp_path / store / name / "sweep.h5").touch()
    assert paper.default_store() == tmp_path / "quick"
    (tmp_path / "full" / "water").mkdir()
    (tmp_path / "full" / "water" / "sweep.h5").touch()
    assert paper.default_store() == tmp_path / "full"


def test_a_compact_copy_keeps_every_group_but_the_time_series_and_the_snapshots(stores, tmp_path):
    from sedtrans.results import annotate_result, write_compact
    full, _ = stores
    source = tmp_path / "full.h5"
    shutil.copyfile(read_sweep(full / "water").result_paths[0], source)
    annotate_result(source, {"physical.grain_diameter": 2e-4}, "summary_si", {"q_sat": (1e-6, "m^2/s")})
    write_compact(source, tmp_path / "compact.h5", paper.derived(read_result(source)))
    with h5py.File(tmp_path / "compact.h5") as f:
        assert sorted(f) == ["derived", "profiles", "summary", "summary_si"]
        assert f["summary_si/q_sat"][()] == 1e-6 and f.attrs["physical.grain_diameter"] == 2e-4


def test_an_archive_without_what_the_report_reads_now_is_archived_again(stores, tmp_path):
    full, _ = stores
    target = tmp_path / "archive" / "exchange"
    archive.archive_sweep(full / "exchange", target)
    stale = read_sweep(target).result_paths[0]
    with h5py.File(stale, "a") as f:
        del f["derived/w2_moving"]
    with pytest.raises(ValueError, match="without /derived/w2_moving: archive it again"):
        paper.run_vertical_energy(read_result(stale))
    assert archive.archive_sweep(full / "exchange", target)[0] == "written"
    assert set(read_result(stale).derived) == set(paper.DERIVED)


def test_a_campaign_s_report_takes_that_campaign_s_notes_only(tmp_path):
    root = repo_root()
    assert reproduce.notes_path(root / "reproduce" / "store" / "quick") == root / "reproduce" / "notes" / "quick.md"
    assert reproduce.notes_path(root / "results" / "reproduce") == root / "reproduce" / "notes" / "full.md"
    assert reproduce.notes_path(TINY) is None and reproduce.notes_path(tmp_path) is None
    assert (root / "reproduce" / "notes" / "quick.md").exists()


def test_only_the_default_store_s_campaign_writes_the_root_report(tmp_path, monkeypatch):
    root = repo_root()
    monkeypatch.delenv("SEDTRANS_STORE", raising=False)
    full, quick = root / "reproduce" / "store" / "full", root / "reproduce" / "store" / "quick"
    assert paper.default_store() == full          # the paper-size archive is complete
    assert reproduce.campaign_report_paths(full, tmp_path) == (root / "REPRODUCTION.md", root / "reproduce" / "figures")
    assert reproduce.campaign_report_paths(quick, tmp_path) == (tmp_path / "REPRODUCTION.md", tmp_path / "figures")
    monkeypatch.setenv("SEDTRANS_STORE", str(quick))
    assert reproduce.campaign_report_paths(quick, tmp_path)[0] == root / "REPRODUCTION.md"
    assert reproduce.campaign_report_paths(full, tmp_path)[0] == tmp_path / "REPRODUCTION.md"


def test_the_notes_links_are_rewritten_for_the_report_at_the_root():
    root = repo_root()
    text = ("see [a](../../docs/x.md#part), [the\n  table](../window/README.md), [u](https://x.org/a.md), "
            "[here](#below) and [abs](/tmp/y.md)")
    got = reproduce.relinked(text, root / "reproduce" / "notes", root)
    assert got == ("see [a](docs/x.md#part), [the\n  table](reproduce/window/README.md), [u](https://x.org/a.md), "
                   "[here](#below) and [abs](/tmp/y.md)")
    assert reproduce.relinked(got, root, root) == got      # from the root to the root: unchanged
