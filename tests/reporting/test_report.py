"""drive-report on fabricated runs (known score dumps): its numbers are the protocols' and the bootstraps' called
directly, rows are paired only on the same test split, an existing output is kept, the figures are written and
named, and what a run folder does not hold is named without a traceback."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from drive.cli.report import main as cli
from drive.evaluation.dumps import load_dump, save_scores, split_fingerprint
from drive.evaluation.protocols import evaluate
from drive.evaluation.sweeps import RunTables, hierarchical_bootstrap, paired_bootstrap, run_seed, runs_by_configuration
from drive.reporting.report import ustring_bootstrap

from ..evaluation.builders import fake_run, fake_sweep, noisy_played
from ..torchrun import ROOT, torchrun_env

DRIVE, SL = "experiment=drive", "experiment=ablation_sl"
FAST = ["--resamples", "60"]


def report(tmp_path, *args: str, name: str = "report.md") -> dict:
    out = tmp_path / "out" / name
    assert cli([*args, *FAST, "--out", str(out)]) == 0
    return json.loads(out.with_suffix(".json").read_text())


def test_the_numbers_are_the_protocols_and_the_bootstraps_called_directly(tmp_path, capsys):
    sweep = fake_sweep(tmp_path / "sweep", seeds=2, shifts={"drive": 0.15, "ablation_sl": 0.0}, n=30)
    summary = report(tmp_path, str(sweep), "--per-seed", "--reference", DRIVE)
    text = (tmp_path / "out" / "report.md").read_text()
    runs = {DRIVE: [sweep / "0", sweep / "2"], SL: [sweep / "1", sweep / "3"]}
    tables = {k: [RunTables(load_dump(r / "test_scores.npz"), "corrected", run_seed(r)) for r in v]
              for k, v in runs.items()}
    for name, runs_of in runs.items():
        row = summary["rows"][name]
        assert row["seeds"] == [0, 1] and row["runs"] == [str(r) for r in runs_of]
        assert row["metrics"]["corrected"] == hierarchical_bootstrap(tables[name], 60, 0)
        for entry, run in zip(row["per_seed"], runs_of, strict=True):
            dump = load_dump(run / "test_scores.npz")
            direct = evaluate(dump["scores"], dump["labels"], dump["toas"], dump["fps"])
            assert entry["corrected"]["auc_video"] == pytest.approx(direct["auc_video"], abs=1e-12)
            assert entry["corrected"]["tta_fpr10"] == pytest.approx(direct["tta_fpr10"], abs=1e-9)
    paired = summary["paired"][DRIVE][SL]
    assert paired == paired_bootstrap(tables[SL], tables[DRIVE], 60, 0)
    assert paired["auc_video"]["paired"] and paired["auc_video"]["diff"] < 0  # SL trails DRIVE
    assert f"{paired['auc_video']['diff']:+.3f} [{paired['auc_video']['ci_low']:+.3f}" in text
    point = summary["rows"][DRIVE]["metrics"]["corrected"]["auc_video"]
    assert f"| DRIVE (the paper): sac_rae, dynamic fusion | 2 | {point['point']:.3f} [{point['ci_low']:.3f}" in text
    assert "<details><summary>Per seed" in text and f"`{sweep / '2'}`" in text
    fingerprint = split_fingerprint(load_dump(sweep / "0" / "test_scores.npz"))
    assert list(summary["splits"]) == [fingerprint] and summary["splits"][fingerprint]["clips"] == 30


def test_runs_on_another_split_with_the_same_ids_and_labels_are_not_paired(tmp_path):
    same, other = noisy_played(20, seed=1), noisy_played(20, seed=2)
    other["toas"] = np.where(other["labels"] == 1, 6, -1)  # the same ids and labels, other accident steps
    fake_run(tmp_path / "a", ["seed=0"], True, 0, played=same)
    fake_run(tmp_path / "b", ["seed=0"], True, 0, played=noisy_played(20, seed=3))
    fake_run(tmp_path / "c", ["seed=0"], True, 0, played=other)
    summary = report(tmp_path, f"A={tmp_path / 'a'}", f"B={tmp_path / 'b'}", f"C={tmp_path / 'c'}")
    assert summary["paired"]["A"]["B"]["auc_video"]["paired"]  # one seed each, the same seed
    not_paired = summary["paired"]["A"]["C"]
    assert not_paired["paired"] is False and "another test split" in not_paired["reason"]
    assert len(summary["splits"]) == 2 and summary["rows"]["C"]["split"] != summary["rows"]["A"]["split"]
    text = (tmp_path / "out" / "report.md").read_text()
    assert "| C | not paired: another test split" in text and "split 2" in text
    # a row whose seeds were scored on two splits is refused, naming them
    assert cli([f"AC={tmp_path / 'a'},{tmp_path / 'c'}", *FAST]) == 2


def test_clips_listed_in_another_order_are_the_same_split_and_are_aligned(tmp_path):
    played = noisy_played(20, seed=1)
    order = np.random.default_rng(0).permutation(20)
    shuffled = {k: ([v[i] for i in order] if isinstance(v, list) else v[order]) for k, v in played.items()}
    fake_run(tmp_path / "a", ["seed=0"], True, 0, played=played)
    fake_run(tmp_path / "b", ["seed=0"], True, 0, played=shuffled)
    summary = report(tmp_path, f"A={tmp_path / 'a'}", f"B={tmp_path / 'b'}")
    assert summary["rows"]["A"]["split"] == summary["rows"]["B"]["split"]
    diff = summary["paired"]["A"]["B"]["auc_video"]
    assert diff["diff"] == 0 and diff["ci_low"] == 0 == diff["ci_high"]  # the same scores, clip for clip


def test_an_existing_report_is_kept_unless_overwrite_and_the_figures_are_written_and_named(tmp_path, capsys):
    sweep = fake_sweep(tmp_path / "sweep", seeds=2)
    out = tmp_path / "out" / "report.md"
    out.parent.mkdir()
    out.write_text("mine")
    assert cli([str(sweep), *FAST, "--out", str(out)]) == 2
    assert "already holds report.md; pass --overwrite" in capsys.readouterr().err and out.read_text() == "mine"
    assert cli([str(sweep), *FAST, "--out", str(out), "--overwrite"]) == 0
    text = out.read_text()
    for figure in ("report_forest.png", "report_curves.png"):
        assert (out.parent / figure).stat().st_size > 1000 and f"]({figure})" in text
    assert text.startswith("# Report: 2 rows") and "Generated by `drive-report`" in text
    assert f"drive-report {sweep} --resamples 60 --out {out} --overwrite" in text
    # runs that logged no history get no learning curves, and an earlier report's curves do not stay beside it
    played = noisy_played(20, seed=1)
    save_scores(tmp_path / "dump.npz", played)
    assert cli([f"X={tmp_path / 'dump.npz'}", *FAST, "--out", str(out), "--overwrite"]) == 0
    assert not (out.parent / "report_curves.png").exists() and (out.parent / "report_forest.png").exists()


def test_rows_of_sweeps_groups_tags_joins_labels_floors_and_bounds(tmp_path):
    sweep = fake_sweep(tmp_path / "sweep", seeds=2, shifts={"drive": 0.15, "ablation_sl": 0.0}, n=30)
    other = fake_sweep(tmp_path / "probes", seeds=1, shifts={"drive_plus": 0.3, "drive_td_off_score_sl": 0.3}, n=30)
    summary = report(tmp_path, str(sweep), f"{other}@gt", "--bounds", "--floor", "SL", "--ceiling",  # a label
                     "experiment=drive_plus @gt", "--label", f"{SL}=SL", "--spread", "--val")
    assert set(summary["rows"]) >= {DRIVE, SL, "experiment=drive_plus @gt", "experiment=drive_td_off_score_sl @gt",
                                    "bound: random", "bound: oracle"}
    assert summary["rows"][SL]["label"] == "SL" and summary["rows"]["bound: random"]["seeds"] == [None, None]
    positions = summary["positions"]
    assert positions[SL]["auc_video"] == 0 and positions["experiment=drive_plus @gt"]["auc_video"] == 1
    assert summary["validation"][DRIVE]["auc_video"]["n"] == 2
    assert "auc_video_interval" not in positions[DRIVE]  # its floor and ceiling ran other seeds: the point alone
    text = (tmp_path / "out" / "report.md").read_text()
    assert "## Score spread" in text and "## Validation" in text and "Position between the floor (SL)" in text
    # --join: one configuration under two names, only with the same agent and env settings
    for run in [*other.iterdir()]:
        if run.is_dir():
            (run / "config.json").write_text(json.dumps({"agent": {"variant": "sac_rae"}, "env": {}}))
    joined = report(tmp_path, f"{other}", "--join", "experiment=drive_td_off_score_sl", "experiment=drive_plus",
                    name="joined.md")
    assert list(joined["rows"]) == ["experiment=drive_plus"]
    assert len(joined["rows"]["experiment=drive_plus"]["runs"]) == 2
    (other / "1" / "config.json").write_text(json.dumps({"agent": {"variant": "sl"}, "env": {}}))
    assert cli([str(other), "--join", "experiment=drive_td_off_score_sl", "experiment=drive_plus", *FAST]) == 2


def test_ustring2020_is_the_protocol_re_evaluated_per_resample(tmp_path):
    dumps = []
    for seed in (0, 1):
        save_scores(tmp_path / f"{seed}.npz", noisy_played(16, seed=seed, shift=0.2))
        dumps.append(load_dump(tmp_path / f"{seed}.npz"))
    summary = report(tmp_path, f"U={tmp_path / '0.npz'},{tmp_path / '1.npz'}", "--protocols", "corrected,ustring2020",
                     "--ustring-resamples", "5")
    direct = [evaluate(d["scores"], d["labels"], d["toas"], d["fps"], protocol="ustring2020") for d in dumps]
    got = summary["rows"]["U"]["metrics"]["ustring2020"]
    assert got["ap"]["point"] == pytest.approx(np.mean([d["ap"] for d in direct]))
    assert got == json.loads(json.dumps(ustring_bootstrap(dumps, 5, 0)))


def test_what_cannot_be_reported_is_named_without_a_traceback(tmp_path, capsys):
    fake_run(tmp_path / "a", ["seed=0"], True, 0)
    cases = [([str(tmp_path / "absent")], "absent: no such run folder or score dump"),
             ([f"A={tmp_path / 'a'}", "--reference", "B"], "--reference 'B' is not a row; the rows are: A"),
             ([f"A={tmp_path / 'a'}", "--floor", "A"], "--floor and --ceiling go together"),
             ([f"A={tmp_path / 'a'}", f"A={tmp_path / 'a'}"], "the row 'A' is given twice"),
             ([f"A={tmp_path / 'a'}", "--protocols", "corected"], "--protocols: unknown corected")]
    for args, said in cases:
        assert cli([*args, *FAST]) == 2
        assert said in capsys.readouterr().err
    dump = dict(np.load(tmp_path / "a" / "test_scores.npz"))
    dump["scores"][0, 1] = np.nan
    np.savez(tmp_path / "a" / "test_scores.npz", **dump)
    assert cli([f"A={tmp_path / 'a'}", *FAST]) == 2
    assert f"{tmp_path / 'a' / 'test_scores.npz'}: scores of clip 0 hold NaN" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli([f"A={tmp_path / 'a'}", "--resamples", "0"])
    fake_run(tmp_path / "b", ["seed=0"], True, 0)
    (tmp_path / "b" / "results.json").write_text("{")
    assert cli([f"B={tmp_path / 'b'}", *FAST]) == 2
    assert f"{tmp_path / 'b' / 'results.json'}: not valid JSON" in capsys.readouterr().err


def test_a_positive_at_toa_0_is_warned_about_with_its_dump(tmp_path, capsys):
    played = noisy_played(20, seed=1)
    played["toas"] = played["toas"].copy()
    played["toas"][0] = 0
    save_scores(tmp_path / "d.npz", played)
    assert cli([f"D={tmp_path / 'd.npz'}", *FAST]) == 0
    assert f"warning: {tmp_path / 'd.npz'}: clip 0" in capsys.readouterr().err


def test_a_run_records_its_test_split_and_a_replaced_dump_is_refused(tmp_path, capsys):
    fake_run(tmp_path / "a", ["seed=0"], True, 0)
    results = json.loads((tmp_path / "a" / "results.json").read_text())
    results["test_split"] = {"fingerprint": "0123456789ab", "clips": 4, "positives": 2}
    (tmp_path / "a" / "results.json").write_text(json.dumps(results))
    assert cli([f"A={tmp_path / 'a'}", *FAST]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path / 'a' / 'test_scores.npz'}: its test split" in err and "records (0123456789ab)" in err


def test_drive_report_is_installed_and_runs(tmp_path):
    fake_run(tmp_path / "a", ["seed=0"], True, 0)
    done = subprocess.run([sys.executable, "-m", "drive.cli.report", f"A={tmp_path / 'a'}", *FAST], env=torchrun_env(),
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "| A | 1 |" in done.stdout and "## Regenerate this report" in done.stdout


def test_rliable_probability_of_improvement_by_hand(tmp_path):
    pytest.importorskip("rliable")
    shifts = {"a0": 0.3, "a1": 0.1, "b0": 0.2, "b1": 0.25}
    for name, shift in shifts.items():
        save_scores(tmp_path / f"{name}.npz", noisy_played(20, seed=len(name) + int(name[1]), shift=shift))
    aucs = {}
    for name in shifts:
        dump = load_dump(tmp_path / f"{name}.npz")
        aucs[name] = evaluate(dump["scores"], dump["labels"], dump["toas"], dump["fps"])["auc_video"]
    # P(a run of A beats a run of B): the share of the 4 pairs (ties count a half), as rliable defines it
    pairs = [(a, b) for a in ("a0", "a1") for b in ("b0", "b1")]
    by_hand = sum(1.0 if aucs[a] > aucs[b] else 0.5 if aucs[a] == aucs[b] else 0.0 for a, b in pairs) / 4
    summary = report(tmp_path, f"B={tmp_path / 'b0.npz'},{tmp_path / 'b1.npz'}",
                     f"A={tmp_path / 'a0.npz'},{tmp_path / 'a1.npz'}", "--rliable")
    assert summary["paired"]["B"]["rliable_p_improvement"]["A"] == pytest.approx(by_hand)


def test_where_the_rows_look_is_the_mean_and_range_over_seeds_of_each_runs_metrics(tmp_path, monkeypatch):
    import drive.evaluation.explanation as explanation

    for seed in (0, 1):
        fake_run(tmp_path / f"a{seed}", [f"seed={seed}"], True, seed, played=noisy_played(20, seed=seed))
    fake_run(tmp_path / "b", ["seed=0"], True, 0, played=noisy_played(20, seed=5))
    given = iter([{"explain_hazard_hit_rate": 0.25, "explain_fixation_distance_px": 9.0},
                  {"explain_hazard_hit_rate": 0.75, "explain_fixation_distance_px": 11.0},
                  {"explain_fixation_distance_px": 4.0}])  # a pixel distance alone: no row of its own
    monkeypatch.setattr(explanation, "explanation_metrics", lambda dump: next(given))
    summary = report(tmp_path, f"A={tmp_path / 'a0'},{tmp_path / 'a1'}", f"B={tmp_path / 'b'}")
    assert summary["explanation"] == {"A": {"explain_hazard_hit_rate": {"mean": 0.5, "min": 0.25, "max": 0.75},
                                            "explain_fixation_distance_px": {"mean": 10.0, "min": 9.0, "max": 11.0}}}
    text = (tmp_path / "out" / "report.md").read_text()
    assert "| A | 2 | 10.0 [9.0, 11.0] | 0.500 [0.250, 0.750] |" in text and "| B |" not in text.split("look")[-1]


def test_hazard_curves_by_hand_and_the_figure_named_in_the_report(tmp_path, monkeypatch):
    from drive.reporting.report import hazard_curves

    nan = np.nan
    box = [10.0, 10.0, 20.0, 20.0]
    dump = {"labels": np.array([1, 0]), "toas": np.array([4, -1]), "fps": np.array([2.0, 2.0]),
            "target_roles": np.array([1, 2]),  # the negative's near miss is no hazard: left out
            "target_boxes": [np.array([box, box, box, [nan] * 4, box]), np.array([box] * 5)],
            "fixations": [np.array([[15, 15], [23, 15], [0, 0], [0, 0], [0, 0]]), np.zeros((5, 2))],
            "target_mass": [np.array([.9, .2, .4, nan, .9]), np.full(5, .9)]}
    # frame 1 is looked at from fixations[0], inside the box: 0 px, 3 steps before the accident, mass .2;
    # frame 2 from fixations[1], 3 px right of it: 3 px, 2 steps before, mass .4; frame 3: the hazard not in view
    curves = hazard_curves([dump])
    assert curves["steps"].tolist() == [1, 2, 3] and curves["seconds"].tolist() == [0.5, 1.0, 1.5]
    np.testing.assert_array_equal(curves["distance"], [nan, 3.0, 0.0])
    np.testing.assert_array_equal(curves["mass"], [nan, 0.4, 0.2])
    assert curves["n"].tolist() == [0, 1, 1] and hazard_curves([{"labels": np.array([1])}]) is None
    # in a report: the figure is written and named when the dumps record a hazard, and not otherwise
    import drive.reporting.report as module

    fake_run(tmp_path / "a", ["seed=0"], True, 0, played=noisy_played(20, seed=1))
    monkeypatch.setattr(module, "hazard_curves", lambda dumps: {"steps": np.arange(1, 11),
                        "seconds": np.arange(1, 11) / 2.0, "n": np.full(10, 9), "distance": np.linspace(9, 1, 10),
                        "distance_low": np.linspace(8, 0, 10), "distance_high": np.linspace(10, 2, 10),
                        "mass": np.linspace(.1, .5, 10), "mass_low": np.linspace(0, .4, 10),
                        "mass_high": np.linspace(.2, .6, 10)})
    summary = report(tmp_path, f"A={tmp_path / 'a'}")
    assert summary["figures"]["hazard"] and (tmp_path / "out" / "report_hazard.png").stat().st_size > 1000
    assert "](report_hazard.png)" in (tmp_path / "out" / "report.md").read_text()


def test_positions_carry_the_gap_share_interval_where_the_three_rows_ran_the_same_seeds(tmp_path):
    from drive.evaluation.sweeps import gap_share

    sweep = fake_sweep(tmp_path / "sweep", seeds=2, shifts={"drive": 0.0, "ablation_sl": 0.3, "drive_plus": 0.15},
                       n=30)
    summary = report(tmp_path, str(sweep), "--floor", DRIVE, "--ceiling", SL)
    positions = summary["positions"]
    assert positions[DRIVE]["auc_video_interval"] == [0, 0] and positions[DRIVE]["auc_video_p_beyond_half"] == 0
    assert positions[SL]["auc_video_interval"] == pytest.approx([1, 1]) and positions[SL]["auc_video_p_beyond_half"] == 1
    middle = positions["experiment=drive_plus"]
    rows = runs_by_configuration(sweep)
    tables = {name.removesuffix(",train.epochs=2"): [RunTables.from_run(run, "corrected") for run in runs]
              for name, runs in rows.items()}  # the report drops the overrides every row shares
    direct = gap_share(tables["experiment=drive_plus"], tables[DRIVE], tables[SL], resamples=60)["auc_video"]
    assert middle["auc_video"] == pytest.approx(direct["point"])
    assert middle["auc_video_interval"] == pytest.approx([direct["ci_low"], direct["ci_high"]])
    assert middle["auc_video_p_beyond_half"] == pytest.approx(direct["p_margin"])
    text = (tmp_path / "out" / "report.md").read_text()
    assert "| row | video AUC | beyond half | TTA@FPR10 | beyond half |" in text
