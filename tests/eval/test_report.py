"""reach report: every section and figure from a tiny run; bad inputs named."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from reach.cli import main
from reach.eval.harness import EvalConfig, evaluate_run
from reach.eval.report import ReportConfig, write_report


def test_report_has_every_section_and_figure(run_dir: Path, tmp_path: Path) -> None:
    ev = tmp_path / "e.json"
    evaluate_run(EvalConfig(run=run_dir, out=ev, domains="sim,synthetic", episodes=4, progress=False))
    out = write_report(ReportConfig(inputs=(ev,), out=tmp_path / "report"))
    md = (out / "report.md").read_text()
    for section in (
        "## Summary",
        "## Transfer matrix",
        "## Paired differences against the training domain",
        "## Success per domain",
        "## Learning curves",
        "## Final distance per domain",
        "## Example frames per evaluation domain",
        "## Worst episodes",
    ):
        assert section in md
    assert "| dqn on sim (seed 0, step 120) |" in md  # the step of the checkpoint evaluated
    assert md.index("## Summary") < md.index("## Transfer matrix")  # read top down
    data = json.loads(ev.read_text())
    own = data["domains"]["sim"]
    diff = data["paired"]["sim - synthetic"]["success_rate"]  # synthetic minus sim is its negative
    assert f"dqn trained on `sim` (reach-3dof, 1 seed): in-domain success {own['success_rate']:.0%}" in md
    mean, upper = -diff["mean"] + 0.0, -diff["ci95"][1] + 0.0  # turned round; never -0.0
    assert f"change to `synthetic` against `sim`: {mean:+.1%} [{upper:+.1%}," in md
    row = next(line for line in md.splitlines() if line.startswith("| dqn on sim (seed 0, step 120) ("))
    assert f"| `sim` | {mean:+.1%} [" in row  # one compact row per policy, not per pair
    figs = ("transfer_matrix.png", "learning_curves.png", "final_distance.png", "success.png", "frames.png")
    for fig in figs:
        assert (out / fig).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 5 and "<table>" in page
    # in code spans: a~b - c~d would strike through
    assert "change to <code>synthetic</code> against <code>sim</code>" in page
    assert 'src="transfer_matrix.png' not in page  # self-contained


def test_report_names_missing_and_malformed_inputs(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["report", str(tmp_path / "missing.json"), "--out", str(tmp_path / "r")]) == 2
    assert "missing.json" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["report", str(bad), "--out", str(tmp_path / "r")]) == 2
    assert "bad.json is not valid JSON" in capsys.readouterr().err
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"run": "x", "seed": 0}))
    assert main(["report", str(partial), "--out", str(tmp_path / "r")]) == 2
    assert "missing checkpoint, domains, episodes" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_across_seeds_on_known_inputs() -> None:
    from reach.eval.report import across_seeds

    one = across_seeds([0.4])
    assert one == {"n": 1, "mean": 0.4, "ci95": None, "iqm": None}
    two = across_seeds([0.5, 0.7])  # mean 0.6, sd/sqrt(2) = 0.1, t(0.975, 1) = 12.706
    assert two["mean"] == pytest.approx(0.6) and two["ci95"] == [0.0, 1.0] and two["iqm"] is None
    three = across_seeds([0.5, 0.6, 0.7])  # sd/sqrt(3) = 0.0577, t(0.975, 2) = 4.303
    assert three["ci95"] == pytest.approx([0.6 - 0.24843, 0.6 + 0.24843], abs=1e-4)
    four = across_seeds([0.0, 0.2, 0.3, 1.0])  # IQM drops the lowest and the highest
    assert four["mean"] == pytest.approx(0.375) and four["iqm"] == pytest.approx(0.25)


def test_report_of_a_sweep_folder_aggregates_seeds(run_dir: Path, tmp_path: Path) -> None:
    template = tmp_path / "template.json"
    evaluate_run(EvalConfig(run=run_dir, out=template, domains="sim,synthetic", episodes=2, progress=False))
    config = json.loads((run_dir / "config.json").read_text())
    sweep = tmp_path / "sweep"
    rates = {0: (0.0, 0.5), 1: (0.2, 0.5), 2: (0.3, 0.5), 3: (1.0, 0.5)}
    for seed, (sim, synthetic) in rates.items():
        trial = sweep / f"dqn-reach-3dof-sim-s{seed}"
        trial.mkdir(parents=True)
        (trial / "config.json").write_text(json.dumps({**config, "seed": seed}))
        data = json.loads(template.read_text())
        data["run"] = str(trial)
        data["domains"]["sim"]["success_rate"] = sim
        data["domains"]["synthetic"]["success_rate"] = synthetic
        (trial / "eval.json").write_text(json.dumps(data))
    (sweep / "sweep.json").write_text("{}")
    out = write_report(ReportConfig(inputs=(sweep,), out=tmp_path / "report"))
    md = (out / "report.md").read_text()
    assert "## Transfer matrix across seeds" in md
    row = next(line for line in md.splitlines() if line.startswith("| dqn | reach-3dof | sim |"))
    assert "38% [" in row and "IQM 25% (n=4)" in row  # sim: mean 0.375, IQM 0.25
    assert "50% [50%, 50%] IQM 50% (n=4)" in row
    assert md.count("| dqn on sim (seed ") == 2 * 4, "per-seed rows follow (matrix, paired table)"
    assert "dqn trained on `sim` (reach-3dof, 4 seeds): in-domain success 38% [" in md
    with pytest.raises(ValueError, match="no finished trial"):
        empty = tmp_path / "empty"
        empty.mkdir()
        (empty / "sweep.json").write_text("{}")
        write_report(ReportConfig(inputs=(empty,), out=tmp_path / "r2"))


def test_run_config_is_read_once_and_afresh_when_rewritten(
    run_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from reach.eval import report
    from reach.runs.rundir import RunDir

    run = tmp_path / "run"
    run.mkdir()
    config = json.loads((run_dir / "config.json").read_text())
    (run / "config.json").write_text(json.dumps(config))
    reads = []
    original = RunDir.read_config
    monkeypatch.setattr(RunDir, "read_config", lambda self: reads.append(self.root) or original(self))
    first = report._run_config(run)
    first["seed"] = 99  # a caller's change stays out of the cache
    assert report._run_config(run)["seed"] == config["seed"]
    assert len(reads) == 1
    (run / "config.json").write_text(json.dumps({**config, "seed": 12345}))
    assert report._run_config(run)["seed"] == 12345 and len(reads) == 2
    RunDir(run).write_config({**config, "seed": 54321})  # same size, replaced atomically
    assert report._run_config(run)["seed"] == 54321 and len(reads) == 3
    assert report._run_config(tmp_path / "absent") is None


def test_summary_gives_a_room_group_as_one_mean_not_a_line_per_room(tmp_path: Path) -> None:
    from reach.eval.report import findings

    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(
        json.dumps(
            {
                "agent": "dqn",
                "task": "reach-3dof",
                "domain": "sim",
                "seed": 0,
                "obs_mode": "pixels",
                "image_size": 64,
                "frame_stack": 1,
                "steps": 100,
            }
        )
    )

    def entry(rate: float) -> dict:
        return {"success_rate": rate, "ci95": [rate - 0.1, rate + 0.1]}

    def pair(mean: float) -> dict:
        return {"success_rate": {"mean": mean, "ci95": [mean - 0.1, mean + 0.1]}, "n": 10}

    data = {
        "run": str(run),
        "episodes": 10,
        "domains": {
            "sim": entry(0.9),
            "realistic": entry(0.5),
            "unseen-00": entry(0.6),
            "unseen-01": entry(0.8),
        },
        "paired": {"sim - realistic": pair(0.4), "sim - unseen-00": pair(0.3), "sim - unseen-01": pair(0.1)},
        "groups": {"unseen": {"rooms": 2, "success_mean": 0.7, "ci95": [0.2, 1.0]}},
    }
    lines = "\n".join(findings([(tmp_path / "e.json", data)]))
    assert "change to `realistic` against `sim`: -40.0%" in lines
    assert "unseen-00" not in lines and "unseen-01" not in lines
    assert (
        "success over the 2 `unseen` rooms (mean of rooms): 70% [20%, 100%] (interval across rooms)." in lines
    )
    second = {**data, "groups": {"unseen": {"rooms": 2, "success_mean": 0.9, "ci95": [0.5, 1.0]}}}
    pooled = "\n".join(findings([(tmp_path / "e.json", data), (tmp_path / "f.json", second)]))
    assert "success over the 2 `unseen` rooms (mean of rooms): 80% [" in pooled and "across seeds" in pooled


def test_runs_pool_as_seeds_only_when_all_but_the_seed_is_equal(tmp_path: Path) -> None:
    from reach.eval.report import findings, seed_groups

    def run(name: str, seed: int, steps: int) -> dict:
        folder = tmp_path / name
        folder.mkdir()
        config = {"agent": "dqn", "task": "reach-3dof", "domain": "sim", "seed": seed, "obs_mode": "pixels"}
        config |= {"image_size": 64, "frame_stack": 1, "steps": steps, "out": str(folder)}
        (folder / "config.json").write_text(json.dumps(config))
        entry = {"success_rate": 0.5, "ci95": [0.4, 0.6]}
        return {"run": str(folder), "episodes": 10, "domains": {"sim": entry}, "paired": {}}

    evals = [
        (tmp_path / f"{i}.json", d)
        for i, d in enumerate([run("a", 0, 100), run("b", 1, 100), run("c", 0, 900)])
    ]
    lines = "\n".join(findings(evals))
    assert "dqn, 100 steps trained on `sim` (reach-3dof, 2 seeds)" in lines
    assert "dqn, 900 steps trained on `sim` (reach-3dof, 1 seed)" in lines
    groups = seed_groups(evals)
    assert {k: len(v["sim"]) for k, v in groups.items()} == {
        ("dqn, 100 steps", "reach-3dof", "sim"): 2,
        ("dqn, 900 steps", "reach-3dof", "sim"): 1,
    }
