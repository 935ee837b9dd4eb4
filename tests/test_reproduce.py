"""The reproduction campaign and its report: specs, estimate, a tiny campaign run and
resumed, the report's verdicts computed from the numbers (on the synthetic store), and the
report beside a reference store (the verdicts that moved)."""
from __future__ import annotations

import csv
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from sedtrans import paper, reproduce, synthetic
from sedtrans.paths import repo_root
from sedtrans.sweep import load_spec

TINY_SWEEP = """
[scene]
density_ratio = 2.0
length = 12.0
bed_depth = 6.0
column_depth = 4.0
[grid]
shields = [0.2, 0.3]
[walk]
parameter = "shields"
[control]
max_time = 14.0
average_time = 6.0
min_transient = 2.0
segment_time = 4.0
block_time = 0.5
snapshot_interval = 1.0
profile_interval = 0.5
"""


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return synthetic.write_store(tmp_path_factory.mktemp("store"))


@pytest.mark.parametrize("ours,err,tol,expected", [
    (0.13, 0.01, 0.3, "agrees (within 0.036: 30%)"),      # 0.13 vs 0.12: inside 30%
    (0.20, 0.01, 0.3, "differs: ours/paper = 1.67, 8.0 sigma"),
    (0.16, 0.03, 0.1, "agrees (within 0.06: 2 sigma)"),    # the error bar is wider than the tolerance
    (math.nan, 0.0, 0.3, "not measured: no threshold"),
])
def test_verdict_is_computed_from_the_numbers(ours, err, tol, expected):
    assert paper.verdict(ours, err, 0.12, tol, reason="no threshold") == expected


def test_at_least_verdict():
    assert paper.verdict(44.0, 5.0, 10.0, at_least=True).startswith("agrees")
    assert paper.verdict(4.0, 1.0, 10.0, at_least=True) == "differs: 4 < 10 by 6.0 sigma"


def test_campaign_specs_are_sweeps_the_report_knows():
    """Sweeps group by density ratio in the report (paper.by_density_ratio), so a medium may
    take several walks (water, water-mid, water-up); the exchange sweep is found by name."""
    for name in ("quick", "full"):
        specs = reproduce.campaign_specs(repo_root() / reproduce.CAMPAIGNS[name][0])
        assert {"water", "air", "exchange"} <= set(specs)
        assert all(re.fullmatch(r"(water|air)(-[a-z]+)?|exchange|density-s\d+", n) for n in specs)
        for medium, s in (("water", 2.0), ("air", 2000.0)):
            walks = [v for n, v in specs.items() if n.split("-")[0] == medium]
            assert all(v.fixed["density_ratio"] == s for v in walks)
            directions = {v.walk.direction for v in walks}
            assert "both" in directions or {"down", "up"} <= directions  # the moving branch and a bed at rest
        assert max(specs["air"].grid["shields"]) >= 0.3


def test_full_campaign_fits_its_budget_by_the_cost_model(tmp_path):
    """Issue 28: the paper-scale campaign budgeted to about 8 hours on this 2-core machine."""
    specs = reproduce.campaign_specs(repo_root() / "reproduce/full")
    est = reproduce.estimate(specs, tmp_path, cores=2)
    assert 3 * 3600 < est["wall_seconds"] < 8 * 3600


def test_quick_campaign_fits_its_budget_by_the_cost_model(tmp_path):
    """Issue 10: under 60 min on 2 cores from a clean checkout; the build takes ~3 min of it."""
    specs = reproduce.campaign_specs(repo_root() / "reproduce/quick")
    est = reproduce.estimate(specs, tmp_path, cores=2)
    assert est["runs"] == sum(1 for s in specs.values() for _ in __import__("sedtrans.sweep").sweep.entries(s))
    assert 5 * 60 < est["wall_seconds"] < 50 * 60


def test_estimate_is_printed_first(capsys):
    assert reproduce.main(["quick", "--estimate", "--store", "/nonexistent/store"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("campaign quick: 5 sweeps") and out[-1].startswith("estimated run time:")


def test_a_tiny_campaign_runs_walks_and_resumes(tmp_path):
    folder = tmp_path / "specs"
    folder.mkdir()
    (folder / "water.toml").write_text(TINY_SWEEP)
    specs = reproduce.campaign_specs(folder)
    store = tmp_path / "store"
    counts = reproduce.run_campaign(specs, store, cores=2, cache=tmp_path / "cache", log=None)
    assert counts == {"water": {"done": 2, "failed": 0, "skipped": 0}}
    assert reproduce.estimate(specs, store, 2)["runs"] == 0
    again = reproduce.run_campaign(specs, store, cores=2, cache=tmp_path / "cache", log=None)
    assert again == {"water": {"done": 0, "failed": 0, "skipped": 2}}
    moving = paper.by_density_ratio(store)[2.0]
    assert moving["shields"].tolist() == [0.2, 0.3] and moving["start_from_shields"][0] == 0.3


def test_report_of_the_synthetic_store_finds_what_it_was_made_from(store, tmp_path):
    """The store is made from the paper's models with the paper's values (Θ_d = 0.12 and 0.004,
    μ_d = 1, μ_s = 6 μ_d, Eq. 40's flux, ū of Eqs. 38 and 45, λ ∝ s at large s with ⟨w²⟩ = λ g,
    a focal point in air only, T_ex = 70 on a record of 14 T_ex): every row defined on it
    agrees; the one that differs, z0 u_*/ν against the classical 0.1, comes from the column
    solver, not the store (the closure's own smooth-wall value is the row that agrees)."""
    out = reproduce.write_report(store, tmp_path / "REPRODUCTION.md", tmp_path / "figures")
    text = out.read_text()
    table = text.split("| result | Fig. |", 1)[1].split("\n\n", 1)[0]     # the headline table only
    lines = [line for line in table.splitlines() if line.startswith("| ")]
    rows = {r.key: r for r in paper.headlines(store)}
    assert len(lines) == len(rows) >= 23
    assert [k for k, r in rows.items() if not r.verdict.startswith("agrees")] == ["z0_smooth"]
    agree = sum("| agrees" in line for line in lines)
    assert f"**{agree} of {len(lines)} headline results agree.**" in text
    assert len(list((tmp_path / "figures").glob("fig*.png"))) == 13
    # within 3 of their errors (2% noise on q) and 10% of the truth
    for key, value in (("threshold_water", 0.12), ("threshold_air", 0.004)):
        row = rows[key]
        assert abs(row.ours - value) < 3 * row.error and row.ours == pytest.approx(value, rel=0.1), key
    assert rows["exchange_time"].ours == pytest.approx(synthetic.TRUTH["exchange_time"], rel=0.1)
    assert (rows["focal_air"].ours, rows["focal_water"].ours) == (1.0, 0.0)
    assert rows["hop_height"].ours == pytest.approx(synthetic.TRUTH["hop_ratio"], rel=1e-6)
    assert rows["ubar_log_slope_air"].ours == pytest.approx(0.0, abs=0.05)
    assert abs(rows["local_exponent_water"].ours - rows["local_exponent_water"].paper) < 2 * \
        rows["local_exponent_water"].error
    for key, r in rows.items():      # every paper value is listed with its kind and its band's reason
        assert f"- `{key}` ({r.kind}): " in text and r.kind in paper.KINDS.values()
    assert "Band: " in text and "q_sat error plateau in" in text
    # how the runs were made, read from their results: the synthetic store's box and media
    setup = text.split("## How the runs were made", 1)[1].split("\n## ", 1)[0]
    assert "| density ratio s | " in setup and "| steps per contact | 15 |" in setup
    ratios = sorted({float(s) for t in paper.load(store).values() for s in t["density_ratio"][t.finished]})
    assert len(ratios) > 4 and f"| density ratio s | {ratios[0]:g}–{ratios[-1]:g} |" in setup  # > 4 values: a range


def test_paper_values_name_their_kind_and_reason():
    for key, pv in paper.PAPER.items():
        assert pv.kind in paper.KINDS and pv.reason and pv.where, key
        assert pv.value is not None or pv.kind == "model", key
    with pytest.raises(ValueError, match="kind = 'guess'"):
        paper.PaperValue(1.0, "nowhere", "guess", "none")


def test_the_closure_s_smooth_wall_roughness_is_the_classical_one():
    """z0 u_*/ν over a smooth wall from the column solver (Eq. 20 with R_c = 7 and van Driest
    with R_vD = 26, over z u_*/ν = 300-3000): within the classical log law's exp(−κB), κ = 0.4,
    B = 5.0-5.5 (0.111-0.135), of which the paper's 0.1 is the rounded value."""
    wall = paper.smooth_wall()
    for key in ("z0_differential", "z0_vandriest"):
        assert math.exp(-0.4 * 5.5) <= wall[key] <= math.exp(-0.4 * 5.0), key


def test_band_verdicts_for_a_paper_value_of_zero():
    assert paper.verdict(0.3, 0.05, 0.0, band=0.5) == "agrees (within 0.5: band 0.5)"
    assert paper.verdict(0.9, 0.05, 0.0, band=0.5) == "differs: ours - paper = 0.9, 18.0 sigma"


def test_coverage_counts_the_windows_that_cover_the_converged_flux(store):
    """On the synthetic store (white 5% noise on q sampled every 0.1, 100 sqrt(d/g) of record per
    run): two windows of 50 per run, each with a plateau (blocks of 10 correlation times, 0.5,
    and 32 of them fit) and held against the other 50 (COVERAGE_REST: a rest of one window);
    none of 60 (its rest, 40, is shorter); white noise's intervals cover about 95% of them."""
    assert reproduce.COVERAGE_REST == 1.0
    assert not [r for r in reproduce.coverage(store, windows=(60.0,)) if r["sweep"] == "water" and r["runs"] == 1]
    rows = reproduce.coverage(store, windows=(50.0,))
    water = [r for r in rows if r["sweep"] == "water"]
    assert water and all(r["windows"] == 2 * r["runs"] and r["plateau"] == 1.0 for r in water)
    assert all(0.0 <= r["after"] <= 1.0 and 0.0 <= r["before"] <= 1.0 for r in rows)
    n = sum(r["windows"] for r in rows)
    covered = sum(r["after"] * r["windows"] for r in rows) / n
    assert n >= 100 and abs(covered - 0.95) < 3 * math.sqrt(0.95 * 0.05 / n), (covered, n)
    water = [r for r in rows if r["density_ratio"] == 2.0 and r["shields"] == 0.4]
    assert water and water[0]["converged"] == pytest.approx(
        paper.by_density_ratio(store)[2.0].select(paper.by_density_ratio(store)[2.0]["shields"] == 0.4)["q_sat"][0],
        rel=0.1)


def test_the_coverage_table_pools_per_medium_and_reads_back(store, tmp_path):
    """The CSV of write_coverage reads back to the same pooled table; pooling weights each
    scene by its windows; runs that do not transport (paper.MIN_MOVING_GRAINS) are left out."""
    rows = reproduce.write_coverage(store, tmp_path / "c.md", tmp_path / "c.png", table=tmp_path / "c.csv")
    assert rows and all(r["converged"] > 0 for r in rows) and (tmp_path / "c.png").stat().st_size > 0
    text = (tmp_path / "c.csv").read_text()
    assert text.startswith(f"# sedtrans.reproduce coverage: the {len(rows)} (scene, window) rows of ")
    back = list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
    for a, b in zip(reproduce.pool_coverage(back), reproduce.pool_coverage(rows), strict=True):
        assert a["medium"] == b["medium"] and a["windows"] == b["windows"]
        assert a["after"] == pytest.approx(b["after"], rel=1e-4) and a["before"] == pytest.approx(b["before"], rel=1e-4)
    hand = [{"density_ratio": 2, "window": 50, "windows": 3, "after": 1.0, "before": 0.0, "rms": 0.02, "error_after": 0.01},
            {"density_ratio": 5, "window": 50, "windows": 1, "after": 0.0, "before": 1.0, "rms": 0.03, "error_after": 0.01},
            {"density_ratio": 2000, "window": 50, "windows": 2, "after": 0.5, "before": 0.5, "rms": 0.01, "error_after": 0.01}]
    bed, salt = reproduce.pool_coverage(hand)
    assert (bed["medium"], bed["scenes"], bed["windows"], bed["after"], bed["before"]) == ("bed load", 2, 4, 0.75, 0.25)
    assert bed["understated"] == pytest.approx(2.5) and bed["band"] == pytest.approx(3 * math.sqrt(0.95 * 0.05 / 4))
    assert (salt["medium"], salt["windows"], salt["after"], salt["understated"]) == ("saltation", 2, 0.5, 1.0)

def test_the_campaign_cost_is_the_engine_loop_time_merged_across_machines(tmp_path):
    """run_timing sums LIGGGHTS's 'Loop time' (times its ranks) over a finished run's segment
    logs, beside the estimate; write_timing keeps the rows of runs whose store is gone and
    replaces the ones measured again; the cost section totals them."""
    from sedtrans import sweep
    spec = load_spec(grid={"shields": [0.2, 0.3]}, fixed={"density_ratio": 2.0, "length": 12.0})
    store = tmp_path / "store"
    done, left = sweep.entries(spec)
    d = done.directory(store / "water")
    for k, (sec, ranks) in enumerate(((100.0, 1), (25.5, 2))):
        (d / "segments" / f"{k:04d}").mkdir(parents=True)
        (d / "segments" / f"{k:04d}" / "log.liggghts").write_text(
            f"x\nLoop time of {sec} on {ranks} procs for 10 steps with 9 atoms\n")
    (d / "result.h5").touch()
    left.directory(store / "water").mkdir(parents=True)      # unfinished: no row
    rows = reproduce.run_timing(store, {"water": spec})
    assert [(r["run"], r["segments"], r["engine_seconds"]) for r in rows] == [(d.name, 2, 151.0)]
    assert rows[0]["estimate_seconds"] == pytest.approx(reproduce.run_seconds(done.scene, spec.control))
    path = tmp_path / "archive" / "timing.csv"
    path.parent.mkdir()
    path.write_text("sweep,run,segments,engine_seconds,estimate_seconds\nair,gone-run,20,3600.0,1800.0\n"
                    f"water,{d.name},1,1.0,1.0\n")
    merged = reproduce.write_timing(store, {"water": spec}, path)
    assert [(r["sweep"], r["engine_seconds"]) for r in merged] == [("air", "3600.0"), ("water", "151.0")]
    lines = reproduce.timing_lines(path)
    assert "| air | 1 | 1.00 | 0.50 | 2.00 |" in lines
    est = rows[0]["estimate_seconds"]
    assert f"| all | 2 | {3751 / 3600:.2f} | {(1800 + est) / 3600:.2f} | {3751 / (1800 + est):.2f} |" in lines
    # the estimate of what is left: scaled by the sweep's measured factor, less an interrupted run's segments
    factors = reproduce.cost_factors(path)
    assert factors == pytest.approx({"air": 2.0, "water": 151.0 / est, "bed load": 151.0 / est}, rel=1e-3)  # CSV: 0.1 s
    before = reproduce.estimate({"water": spec}, store, 2, path.parent)
    assert before["factors"] == {"water": pytest.approx(151.0 / est, rel=1e-3)} and before["runs"] == 1
    # a campaign without an archive, scaled by another's timing: its medium's factor
    other = reproduce.estimate({"bedload": spec}, store, 2, timing=path)
    assert other["factors"] == {"bedload": pytest.approx(151.0 / est, rel=1e-3)}
    assert reproduce.estimate({"bedload": spec}, store, 2)["factors"] == {"bedload": 1.0}
    (left.directory(store / "water") / "segments" / "0000").mkdir(parents=True)
    (left.directory(store / "water") / "segments" / "0000" / "done.json").write_text("{}")
    after = reproduce.estimate({"water": spec}, store, 2, path.parent)
    saved = reproduce.run_seconds(left.scene, spec.control) - reproduce.run_seconds(
        left.scene, spec.control, spec.control.segment_time)
    assert saved > 0 and before["core_seconds"] - after["core_seconds"] == pytest.approx(151.0 / est * saved, rel=1e-3)

def test_the_coverage_campaign_holds_long_records():
    """reproduce/coverage: bed load and saltation at the paper's size, four beds each, at least
    2000 sqrt(d/g) of steady record (the plateau needs ~320 correlation times)."""
    specs = reproduce.campaign_specs(repo_root() / reproduce.CAMPAIGNS["coverage"][0])
    assert set(specs) == {"bedload", "saltation"}
    for spec in specs.values():
        assert spec.control.min_average_time >= 2000.0 and len(spec.grid["seed"]) == 4
        assert all(e.scene.length == 1000.0 for e in __import__("sedtrans.sweep").sweep.entries(spec))


# ---- the report beside a reference store ----------------------------------------------

TINY = repo_root() / "tests" / "data" / "tiny-store"


def _row(key, verdict, ours, error=math.nan, what=None):
    return paper.Headline(key, "5a", what or f"the {key}", 0.12, ours, error, f"setup of {key}", verdict)


def test_verdict_class_is_the_word_a_verdict_starts_with():
    assert [reproduce.verdict_class(v) for v in ("agrees (within 0.036: 30%)", "differs: ours/paper = 1.67",
                                                 "not measured: no runs")] == ["agrees", "differs", "not measured"]
    with pytest.raises(ValueError, match="verdict 'maybe: 0.1': starts with none of agrees, differs, not measured"):
        reproduce.verdict_class("maybe: 0.1")


def test_compare_rows_finds_the_moved_verdict_and_the_rows_on_one_side():
    """threshold moves from differs to agrees (0.2 +- 0.01 in the reference, 0.13 +- 0.01 here),
    mu_d stays agrees at another value; lambda is in the reference only (placed after the row it
    follows there), exchange here only."""
    here = [_row("threshold", "agrees (within 0.036: 30%)", 0.13, 0.01), _row("mu_d", "agrees (within 0.5: 50%)", 1.1),
            _row("exchange", "agrees (within 35: 50%)", 55.1, 0.96)]
    ref = [_row("threshold", "differs: ours/paper = 1.67, 8.0 sigma", 0.20, 0.01),
           _row("lambda", "agrees: 0.51-0.79 d within 0.3-1.5 d", 0.649), _row("mu_d", "agrees (within 0.5: 50%)", 0.94)]
    c = reproduce.compare_rows(here, ref)
    assert [(x["key"], x["present"], x["moved"]) for x in c] == [
        ("threshold", "both", True), ("lambda", "reference", False), ("mu_d", "both", False),
        ("exchange", "here", False)]
    assert (c[0]["reference_ours"], c[0]["reference_error"], c[0]["reference_word"], c[0]["ours"], c[0]["error"],
            c[0]["word"]) == (0.20, 0.01, "differs", 0.13, 0.01, "agrees")
    assert (c[2]["reference_ours"], c[2]["ours"]) == (0.94, 1.1)
    assert c[1]["reference_ours"] == 0.649 and math.isnan(c[1]["ours"]) and c[1]["word"] == ""
    assert c[3]["ours"] == 55.1 and math.isnan(c[3]["reference_ours"]) and c[3]["reference_word"] == ""


def test_compare_rows_describes_a_row_by_its_measured_side():
    """A row without runs has a short description ("the flux law, s = 2"): the measured side's is shown."""
    c = reproduce.compare_rows([_row("flux", "not measured: no runs", math.nan, what="the flux law, s = 2")],
                               [_row("flux", "agrees (within 0.33: 2 sigma)", 0.149, 0.17, what="slope change")])
    assert (c[0]["what"], c[0]["moved"], c[0]["reference_word"], c[0]["word"]) == (
        "slope change", True, "agrees", "not measured")


def test_compare_rows_refuses_a_key_twice():
    rows = [_row("threshold", "agrees", 0.13), _row("threshold", "differs", 0.2)]
    with pytest.raises(ValueError, match="reference rows: key.s. threshold more than once"):
        reproduce.compare_rows(rows[:1], rows)


def test_comparison_lines_count_the_moves_and_give_both_verdicts():
    here = [_row("threshold", "agrees (within 0.036: 30%)", 0.13, 0.01), _row("mu_d", "not measured: no runs", math.nan),
            _row("exchange", "agrees (within 35: 50%)", 55.1, 0.96)]
    ref = [_row("threshold", "differs: ours/paper = 1.67, 8.0 sigma", 0.20, 0.01),
           _row("mu_d", "agrees (within 0.5: 50%)", 0.94), _row("lambda", "agrees: 0.51-0.79 d", 0.649)]
    lines = reproduce.comparison_lines(reproduce.compare_rows(here, ref), "reproduce/store/quick")
    assert lines[0] == ("**2 of 2 verdicts moved** between `reproduce/store/quick` and this store: 1 between agrees "
                        "and differs, 1 to not measured, 0 from not measured; 1 result(s) only in "
                        "`reproduce/store/quick`, 1 only here (some rows are made only when their runs are in the "
                        "store).")
    table = [line for line in lines if line.startswith("| the ")]
    assert table == ["| the threshold | 5a | 0.2 ± 0.01 | differs | 0.13 ± 0.01 | agrees | differs → agrees |",
                     "| the mu_d | 5a | 0.94 | agrees | — | not measured | agrees → not measured |",
                     "| the lambda | 5a | 0.649 | agrees | — | — | only in `reproduce/store/quick` |",
                     "| the exchange | 5a | — | — | 55.1 ± 0.96 | agrees | only here |"]
    assert ("- `threshold`: in `reproduce/store/quick` differs: ours/paper = 1.67, 8.0 sigma (setup of threshold); "
            "here agrees (within 0.036: 30%) (setup of threshold).") in lines


OLD_REPORT = """# An old report

| result | Fig. | paper | ours | runs (box, averaging, seeds) | verdict |
|---|---|---|---|---|---|
| beta of q_sat, s = 2 | 5a | 1.5 | 1.93 ± 0.12 | box 100 x 1 d; 7 runs | differs: ours/paper = 1.28, 3.6 sigma |
| \\|u\\| change over the air runs | 13 | about 0 | 1.12 | box 100 x 1 d | differs: u_bar changes by 112% (>= 30%) |
| mean T_ex (sqrt(d/g)) | 14c | 70 | — | 2 runs | not measured: too short |

Where the paper's values come from:

- `exponent_water`: Fig. 5a: q_sat ~ Theta^(3/2) in water
- `u_change_air`: Fig. 13: u_bar roughly constant in air
- `exchange_time`: Fig. 14c: T_ex = 70 sqrt(d/g)

## Figures
"""


def test_parse_report_reads_the_columns_by_name_and_pairs_each_row_with_its_key():
    rows = reproduce.parse_report(OLD_REPORT)
    assert [(r["key"], r["figure"], r["paper"]) for r in rows] == [
        ("exponent_water", "5a", "1.5"), ("u_change_air", "13", "about 0"), ("exchange_time", "14c", "70")]
    assert (rows[0]["ours"], rows[0]["error"], rows[0]["setup"]) == (1.93, 0.12, "box 100 x 1 d; 7 runs")
    assert rows[1]["what"] == "|u| change over the air runs" and rows[1]["ours"] == 1.12 and math.isnan(rows[1]["error"])
    assert math.isnan(rows[2]["ours"]) and rows[2]["verdict"] == "not measured: too short"


def test_parse_report_refuses_rows_and_keys_that_do_not_pair_up():
    with pytest.raises(ValueError, match="3 table rows against 2 keys listed under the table"):
        reproduce.parse_report(OLD_REPORT.replace("- `exchange_time`", "- exchange_time"))
    with pytest.raises(ValueError, match="no headline table"):
        reproduce.parse_report("# a report without a table\n")


def test_the_kept_legacy_table_is_the_report_issue_28_read_under_todays_keys():
    """reproduce/store/legacy/e8dc7d4.csv: the 20 rows of REPRODUCTION.md at e8dc7d4, of which
    that report says 12 agree; each under keys of today's rows (sedtrans.paper.PAPER), the
    fitted water exponent under both rows that replace it."""
    rows = reproduce.legacy_rows(reproduce.legacy_path())
    with open(reproduce.legacy_path(), newline="") as fh:
        old = {r["legacy_key"]: r["verdict"] for r in csv.DictReader(ln for ln in fh if not ln.startswith("#"))}
    assert len(old) == 20 and sum(v.startswith("agrees") for v in old.values()) == 12
    assert {r.key for r in rows} <= set(paper.PAPER) and len({r.key for r in rows}) == len(rows) == 21
    beta = [r for r in rows if r.ours == 1.93]
    assert sorted(r.key for r in beta) == ["flux_linearity_water", "local_exponent_water"] and beta[0].caveat


def test_write_legacy_remakes_the_kept_table_from_git(tmp_path):
    try:
        out = reproduce.write_legacy(reproduce.LEGACY_COMMIT, tmp_path / "legacy.csv")
    except Exception as exc:   # a clone without that commit (shallow): nothing to remake it from
        pytest.skip(f"git show {reproduce.LEGACY_COMMIT}:REPRODUCTION.md: {exc}")
    assert out.read_bytes() == reproduce.legacy_path().read_bytes()


def test_legacy_lines_list_the_changed_definitions_and_show_todays_description(tmp_path):
    legacy = tmp_path / "legacy.csv"
    legacy.write_text("# kept\n" + ",".join(reproduce.LEGACY_COLUMNS) + "\n"
                      'threshold,threshold_old,5a,the old threshold,0.12,0.2,0.01,box 100,"differs: ours/paper = 1.67",'
                      "then the zero of the lowest runs\n")
    lines = reproduce.legacy_lines([_row("threshold", "agrees (within 0.036: 30%)", 0.13, 0.01)], legacy)
    assert "- `threshold`: then the zero of the lowest runs." in lines
    assert "| the threshold | 5a | 0.2 ± 0.01 | differs | 0.13 ± 0.01 | agrees | differs → agrees |" in lines
    assert not any("the old threshold" in ln for ln in lines)


def test_the_legacy_table_is_beside_the_full_campaigns_report_only(monkeypatch, tmp_path):
    monkeypatch.setattr(reproduce, "archive_dir", lambda c: tmp_path / c)
    assert reproduce.default_legacy(tmp_path / "full") == reproduce.legacy_path()
    assert reproduce.default_legacy(tmp_path / "quick") is None and reproduce.default_legacy(TINY) is None


@pytest.fixture
def no_figures(monkeypatch):
    """The report's markdown without rendering its figures (their bytes: tests/test_archive.py)."""
    def save_none(st, figure_dir):
        figure_dir.mkdir(parents=True)
        return []

    monkeypatch.setattr(reproduce.figures, "save_all", save_none)


def test_a_report_beside_a_reference_lists_the_moves_and_is_reproducible(no_figures, tmp_path):
    """The tiny store without its air sweep, beside the tiny store: every air row that agrees there
    is not measured here (7 of the 22 rows on both sides; the mean lambda in air is made only
    with air runs), the water and exchange rows are the same numbers; two reports are the same
    bytes."""
    store = tmp_path / "store"
    for name in ("water", "exchange"):
        shutil.copytree(TINY / name, store / name)
    c = reproduce.compare_rows(paper.headlines(store), paper.headlines(TINY))
    assert [x["key"] for x in c if x["moved"]] == ["flux_linearity_air", "threshold_air", "threshold_trend",
                                                   "hop_height", "focal_air", "mu_d_air", "ubar_log_slope_air"]
    assert {(x["reference_word"], x["word"]) for x in c if x["moved"]} == {("agrees", "not measured")}
    assert [x["key"] for x in c if x["present"] != "both"] == ["lambda_air"]
    for x in c:
        if x["key"] in ("threshold_water", "mu_d_water", "exchange_time"):
            assert x["ours"] == x["reference_ours"] and x["error"] == x["reference_error"] > 0, x["key"]
    a = reproduce.write_report(store, tmp_path / "a" / "REPRODUCTION.md", tmp_path / "a" / "figures", reference=TINY)
    b = reproduce.write_report(store, tmp_path / "b" / "REPRODUCTION.md", tmp_path / "b" / "figures", reference=TINY)
    assert a.read_bytes() == b.read_bytes()
    text = a.read_text()
    assert "\n## Beside `tests/data/tiny-store`\n" in text and "runs made at commit(s) `d66149a20a`)" in text
    assert ("**7 of 22 verdicts moved** between `tests/data/tiny-store` and this store: 0 between agrees and differs, "
            "7 to not measured, 0 from not measured; 1 result(s) only in `tests/data/tiny-store`, 0 only here") in text
    assert text.index("## Beside") < text.index("## Figures")


def test_a_report_beside_its_own_store_has_no_comparison(no_figures, tmp_path):
    alone = reproduce.write_report(TINY, tmp_path / "a" / "REPRODUCTION.md", tmp_path / "a" / "figures")
    beside = reproduce.write_report(TINY, tmp_path / "b" / "REPRODUCTION.md", tmp_path / "b" / "figures",
                                    reference=TINY / ".." / "tiny-store")
    assert beside.read_bytes() == alone.read_bytes() and "## Beside" not in alone.read_text()


def test_the_default_reference_is_the_quick_archive_when_it_holds_every_quick_sweep(monkeypatch, tmp_path):
    monkeypatch.setattr(reproduce, "archive_dir", lambda c: tmp_path / c)
    monkeypatch.setattr(paper, "repo_root", lambda: tmp_path / "repo")
    (tmp_path / "repo" / "reproduce" / "quick").mkdir(parents=True)
    for name in ("water", "air"):
        (tmp_path / "repo" / "reproduce" / "quick" / f"{name}.toml").touch()
    (tmp_path / "quick" / "water").mkdir(parents=True)
    (tmp_path / "quick" / "water" / "sweep.h5").touch()
    assert reproduce.default_reference() is None
    (tmp_path / "quick" / "air").mkdir()
    (tmp_path / "quick" / "air" / "sweep.h5").touch()
    assert reproduce.default_reference() == tmp_path / "quick"
    assert reproduce._reference_title(tmp_path / "quick") == "Beside the quick campaign"


@pytest.mark.parametrize("option,expected", [([], "default"), (["--reference", "none"], None),
                                             (["--reference", "elsewhere"], "elsewhere")])
def test_report_takes_its_reference_from_the_command_line(monkeypatch, tmp_path, capsys, option, expected):
    """``report`` passes the quick archive (sedtrans.reproduce.default_reference) unless told
    another store or none; the line it prints names the reference."""
    seen = {}

    def fake(store, output, figure_dir, notes=None, reference=None, legacy=None):
        seen.update(store=store, reference=reference)
        return output

    monkeypatch.setattr(reproduce, "write_report", fake)
    monkeypatch.setattr(reproduce, "default_reference", lambda: tmp_path / "quick")
    assert reproduce.main(["report", "--store", str(tmp_path / "full"), "--output", str(tmp_path / "R.md")]
                          + option) == 0
    want = {"default": tmp_path / "quick", None: None, "elsewhere": Path("elsewhere")}[expected]
    assert seen == {"store": tmp_path / "full", "reference": want}
    out = capsys.readouterr().out
    assert (", beside " in out) == (want is not None)


def test_reference_goes_with_a_report_only(capsys):
    with pytest.raises(SystemExit):
        reproduce.main(["coverage", "--no-run", "--store", "/nonexistent/store", "--reference", "none"])
    assert "--reference (none) goes with a report: report, quick or full" in capsys.readouterr().err


def test_the_exchange_time_of_one_exponential_does_not_depend_on_the_lags_fitted(store):
    """Eq. 54 fitted to an exact exponential (T_ex = 70, n_inf/n_0 = 0.3) up to lags of 100 to
    600 gives 70 every time. On the synthetic store's decays (a two-state chain of 400 grains
    whose n_t relaxes as one exponential of T_ex = 70) the ranges scatter around it by up to
    a third: the noise of 400 grains over long lags (the fit's own error, which treats the
    lags as independent, is far smaller)."""
    from sedtrans import analysis
    lag = np.arange(0.0, 700.0, 1.0)
    exact = 0.7 * np.exp(-lag / 70.0) + 0.3
    for top in paper.EXCHANGE_LAG_SCAN:
        m = lag <= top
        assert analysis.exchange_fit(lag[m], exact[m])["exchange_time"] == pytest.approx(70.0, rel=1e-6), top
    rows = paper.exchange_by_lag(store)
    assert rows and {r["max_lag"] for r in rows} >= {100.0, 300.0, math.inf}
    for r in rows:
        assert r["exchange_time"] == pytest.approx(synthetic.TRUTH["exchange_time"], rel=0.35), r
    lines = reproduce.exchange_lag_lines(rows)
    assert lines[0].startswith("| Θ | record | lags ≤ 100 |") and lines[0].endswith("| all lags |")


def test_mu_ratio_of_a_straight_u_bar_does_not_depend_on_the_range_fitted(store):
    """The synthetic store's ū is Eq. 38, a line in sqrt(Theta/Theta_d) (blended with 4% of a
    constant at s = 2, which keeps it a line): every range of the scan then gives the
    whole-range ratio, the row's own, to round-off; the scan holds the row's fit (every
    run) and says why a range without a line has no ratio."""
    rows = paper.mu_ratio_by_range(store)
    assert [(r["low"], r["high"]) for r in rows] == list(paper.MU_RATIO_RANGES)
    row = next(h for h in paper.headlines(store) if h.key == "mu_ratio")
    whole = next(r for r in rows if r["low"] <= 1.0 and math.isinf(r["high"]))
    assert whole["mu_ratio"] == pytest.approx(row.ours, rel=1e-12)
    fitted = [r for r in rows if r["runs"] >= 2]
    assert len(fitted) >= 5
    for r in fitted:
        assert r["mu_ratio"] == pytest.approx(whole["mu_ratio"], rel=1e-6), r
    lines = reproduce.mu_ratio_lines(rows)
    assert lines[0] == "| sqrt(Theta/Theta_d) | runs | mu_s/mu_d |" and "| every run |" in "\n".join(lines)
    few = paper.mu_ratio_by_range(store, ranges=((5.0, math.inf),))
    assert few[0]["runs"] == 0 and math.isnan(few[0]["mu_ratio"]) and "the line needs 2" in few[0]["reason"]
    assert paper.mu_ratio_by_range(store, density_ratio=7.0) == []


def test_the_hop_height_by_average_holds_the_rows_own_average_first(store):
    """The number average over u > sqrt(gd)/2 is the row's own (transport_layers), NaN where
    that is NaN (s = 2000 of the synthetic store); every average is listed for each s; an
    archive, which keeps no snapshots, is refused by name."""
    rows = paper.hop_height_by_average(store)
    layers = paper.transport_layers(store)
    own = {r["density_ratio"]: r["ratio"] for r in rows if r["average"] == "by number, u > 0.5"}
    expected = {float(s): float(lam / w2) for s, lam, w2 in zip(layers["density_ratio"], layers["lambda"], layers["w2"])
                if s >= 10}
    assert own.keys() == expected.keys() and len(own) >= 2
    assert all(own[s] == pytest.approx(expected[s], rel=1e-12, nan_ok=True) for s in own)
    assert {r["average"] for r in rows} == {f"by number, u > {c:g}" for c in paper.HOP_AVERAGE_SPEEDS} | {
        "by flux, u > 0.5"}
    lines = reproduce.hop_lines(rows)
    assert lines[0].startswith("| <w^2> averaged | s = ") and len(lines) == 2 + len(paper.HOP_AVERAGE_SPEEDS) + 1
    with pytest.raises(ValueError, match="a compact copy keeps no snapshots"):
        paper.hop_height_by_average(TINY)
