"""reach sweep: sweep-file validation (pure), then tiny sweeps on local Ray (embedded, and a
`ray start --head` cluster on loopback): results, skipping finished trials, a trial whose
worker is killed mid-run resumed to the same results as a clean run."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

import pytest

from reach.experiments.sweep import (
    SweepConfig,
    SweepError,
    Trial,
    load_sweep,
    run_sweep,
    run_trial,
    train_config,
    trials,
)
from reach.runs.checkpoint import load_checkpoint

ray = pytest.importorskip("ray")

TINY = """agents = ["dqn"]
tasks = ["reach-3dof"]
train_domains = {domains}
eval_domains = ["sim", "synthetic"]
seeds = {seeds}
steps = {steps}
eval_episodes = 4
max_retries = 2

[resources]
cpus = 1

[train]
image_size = 40
eval_every = {steps}
eval_episodes = 2
checkpoint_every = {checkpoint}

[train.dqn]
learning_starts = 50
buffer_size = 600
batch_size = 16
target_update_interval = 50
"""


def _sweep_file(
    tmp_path: Path, domains: str = '["sim"]', seeds: str = "[0]", steps: int = 200, checkpoint: int = 100
) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(TINY.format(domains=domains, seeds=seeds, steps=steps, checkpoint=checkpoint))
    return path


def _metrics(run: Path) -> list[dict]:
    out = []
    for line in (run / "metrics.jsonl").read_text().splitlines():
        record = json.loads(line)
        record.pop("train/steps_per_s", None)
        out.append(record)
    return out


# --- validation (no Ray) -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda s: s.replace('agents = ["dqn"]', 'agents = ["ppo"]'), "agents: unknown"),
        (lambda s: s.replace("seeds = [0]", "seeds = [0, 0]"), "seed twice"),
        (lambda s: s.replace("steps = 200", "steps = 0"), "steps must be an integer >= 1"),
        (lambda s: s.replace('train_domains = ["sim"]', 'train_domains = ["nowhere"]'), "nowhere"),
        (lambda s: s.replace('"sim", "synthetic"]', '"sim", "x"]'), "eval_domains"),
        (lambda s: s + "\nbogus = 1\n", "Unrecognized options: --dqn.bogus"),  # under [train.dqn]
        (lambda s: "bogus = 1\n" + s, "unknown keys \\['bogus'\\]"),
        (lambda s: s.replace('tasks = ["reach-3dof"]\n', ""), "missing keys \\['tasks'\\]"),
        (
            lambda s: s.replace("image_size = 40", "image_size = 'big'"),
            "\\[train\\]: Error parsing --image-size",
        ),
        (lambda s: s.replace("[train]\n", "[train]\ntime_limit = 'x'\n"), "Error parsing --time-limit"),
        (lambda s: s.replace("[train]\n", "[train]\nreward = 1\n"), "--reward"),
        (lambda s: s.replace("batch_size = 16", "batch_size = 16\nlr = 1"), "Unrecognized options: --dqn.lr"),
        (lambda s: s.replace("batch_size = 16", "batch_size = 6000"), "batch_size"),
        (lambda s: s.replace("cpus = 1", "cpus = 0"), "cpus must be finite and > 0"),
        (lambda s: s.replace("cpus = 1", "cpus = nan"), "cpus must be finite and > 0"),
        (lambda s: s.replace("[train]\n", "[train]\ntime_limit = nan\n"), "time_limit: must be a finite"),
        (lambda s: s.replace("[train]\n", "[train]\nseed = 3\n"), "--seed is the sweep's own"),
        (lambda s: s + "\n[[", "not valid TOML"),
        (lambda s: s.replace('["sim"]', '["a/look.yaml", "b/look.yaml"]'), "share the folder"),
        (lambda s: s.replace('"sim", "synthetic"]', '"realistic~*", "realistic~lighting"]'), "ting twice"),
        (lambda s: s.replace('"sim", "synthetic"]', '"nowhere~*"]'), "eval_domains: .*not an appearance"),
        (lambda s: s.replace('train_domains = ["sim"]', 'train_domains = ["sim~*"]'), "train_domains: .*sim"),
    ],
)
def test_bad_sweep_files_are_refused(tmp_path: Path, edit: object, match: str) -> None:
    path = _sweep_file(tmp_path)
    path.write_text(edit(path.read_text()))  # type: ignore[operator]
    with pytest.raises(SweepError, match=match):
        load_sweep(path)


def test_base_tilde_star_expands_as_in_reach_eval_and_names_each_trial_apart(tmp_path: Path) -> None:
    from reach.vision.domains import expand_domains

    path = _sweep_file(tmp_path, domains='["realistic~lighting", "realistic~colors"]')
    path.write_text(path.read_text().replace('"sim", "synthetic"]', '"sim", "realistic~*"]'))
    spec = load_sweep(path)
    groups = expand_domains(["realistic~*"])
    assert "realistic~lighting" in groups and len(groups) >= 2
    assert spec.eval_domains == ("sim", *groups)
    names = [t.name for t in trials(spec)]
    assert names == ["dqn-reach-3dof-realistic_lighting-s0", "dqn-reach-3dof-realistic_colors-s0"]
    room = [Trial("dqn", "reach-3dof", f"/abs/rooms/look.yaml~{g}", 0).name for g in ("lighting", "colors")]
    assert room == ["dqn-reach-3dof-look_lighting-s0", "dqn-reach-3dof-look_colors-s0"]


def test_optional_train_options_reach_each_trial(tmp_path: Path) -> None:
    path = _sweep_file(tmp_path)
    text = path.read_text().replace("[train]\n", "[train]\ndemo_fraction = 0.1\nreward = 'progress'\n")
    path.write_text(text)
    spec = load_sweep(path)
    cfg = train_config(spec, trials(spec)[0], tmp_path / "run")
    assert (cfg.demo_fraction, cfg.connect, cfg.reward) == (0.1, None, "progress")


def _one_step_trial(tmp_path: Path) -> tuple[dict, dict, Path]:
    """A sweep file whose trials stop on their time limit after one step; its first trial
    run once: ``(spec JSON, trial, run folder)``."""
    path = _sweep_file(tmp_path)
    path.write_text(path.read_text().replace("[train]\n", "[train]\ntime_limit = 1e-9\n"))
    spec = load_sweep(path)
    trial = asdict(trials(spec)[0])
    run_trial(spec.to_json(), trial, str(tmp_path / "out"))
    return spec.to_json(), trial, tmp_path / "out" / trials(spec)[0].name


def test_a_trial_stopped_by_its_time_limit_is_evaluated_and_finished(tmp_path: Path) -> None:
    spec_json, trial, run = _one_step_trial(tmp_path)
    assert [p.name for p in (run / "checkpoints").glob("step_*.pt")] == ["step_1.pt"]
    assert json.loads((run / "trial.json").read_text())["state"] == "done"
    evaluated = (run / "eval.json").read_bytes()
    run_trial(spec_json, trial, str(tmp_path / "out"))  # a second call trains nothing more
    assert [p.name for p in (run / "checkpoints").glob("step_*.pt")] == ["step_1.pt"]
    assert _metrics(run)[-1]["step"] == 1
    assert (run / "eval.json").read_bytes() == evaluated


def test_a_trial_killed_before_its_first_checkpoint_starts_again(tmp_path: Path) -> None:
    spec_json, trial, run = _one_step_trial(tmp_path)
    evaluated = json.loads((run / "eval.json").read_text())
    shutil.rmtree(run / "checkpoints")  # as if killed during its first steps: config.json only
    (run / "eval.json").unlink()
    run_trial(spec_json, trial, str(tmp_path / "out"))
    assert json.loads((run / "trial.json").read_text())["state"] == "done"
    assert json.loads((run / "eval.json").read_text())["domains"] == evaluated["domains"]


def test_cli_refuses_a_bad_sweep_file_without_starting_ray(tmp_path: Path) -> None:
    path = _sweep_file(tmp_path)
    path.write_text(path.read_text().replace('agents = ["dqn"]', 'agents = ["ppo"]'))
    result = subprocess.run(
        [sys.executable, "-m", "reach.cli", "sweep", "--config", str(path), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and "agents: unknown ['ppo']" in result.stderr
    assert not (tmp_path / "out").exists()


def test_trial_names_are_path_safe() -> None:
    assert Trial("dqn", "reach-3dof", "readings:realistic", 2).name == "dqn-reach-3dof-readings_realistic-s2"
    assert Trial("ddpg", "reach-2dof", "/a/b/my look.yaml", 0).name == "ddpg-reach-2dof-my_look-s0"


# --- on local Ray ------------------------------------------------------------------------------


def test_embedded_sweep_runs_the_grid_then_skips_finished_trials(tmp_path: Path) -> None:
    path = _sweep_file(tmp_path, domains='["sim", "synthetic"]')
    out = tmp_path / "out"
    run_sweep(SweepConfig(config=path, out=out, num_cpus=2, progress=False))
    names = ["dqn-reach-3dof-sim-s0", "dqn-reach-3dof-synthetic-s0"]
    assert json.loads((out / "sweep.json").read_text())["train_domains"] == ["sim", "synthetic"]
    for name in names:
        run = out / name
        data = json.loads((run / "eval.json").read_text())
        assert list(data["domains"]) == ["sim", "synthetic"] and data["episodes"] == 4
        assert json.loads((run / "config.json").read_text())["domain"] == name.split("-")[3]
        assert load_checkpoint(run / "checkpoints" / "latest.pt")["step"] == 200
        state = json.loads((run / "trial.json").read_text())
        assert state["state"] == "done" and state["attempt"] == 1
    # The same sweep again: nothing is recomputed.
    stamps = {n: (out / n / "eval.json").stat().st_mtime_ns for n in names}
    run_sweep(SweepConfig(config=path, out=out, num_cpus=2, progress=False))
    assert {n: (out / n / "eval.json").stat().st_mtime_ns for n in names} == stamps
    # Other settings in the same folder are refused, nothing is touched.
    path.write_text(path.read_text().replace("steps = 200", "steps = 300"))
    with pytest.raises(SweepError, match="other settings"):
        run_sweep(SweepConfig(config=path, out=out, num_cpus=2, progress=False))
    assert {n: (out / n / "eval.json").stat().st_mtime_ns for n in names} == stamps


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory: pytest.TempPathFactory) -> str:
    """`ray start --head` on loopback with 2 CPUs; its address."""
    ray_bin = shutil.which("ray", path=str(Path(sys.executable).parent)) or shutil.which("ray")
    if ray_bin is None:
        pytest.skip("the ray command is not installed")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    temp = tmp_path_factory.mktemp("ray")
    start = [ray_bin, "start", "--head", f"--port={port}", "--node-ip-address=127.0.0.1", "--num-cpus=2"]
    start += ["--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp}"]
    subprocess.run(start, check=True, capture_output=True, timeout=180)
    yield f"127.0.0.1:{port}"
    _stop_cluster(temp)


def _stop_cluster(temp: Path) -> None:
    """Stop the processes of the cluster started with ``--temp-dir=temp``, and only those.

    ``ray stop`` would stop every Ray on the machine, a user's running sweep included.
    """
    import psutil

    heads = []
    for proc in psutil.process_iter(["cmdline"]):
        try:
            if any(str(temp) in arg for arg in proc.info["cmdline"] or []):
                heads.append(proc)
        except psutil.Error:
            continue
    procs = {p.pid: p for head in heads for p in [head, *head.children(recursive=True)]}
    for proc in procs.values():
        with contextlib.suppress(psutil.Error):
            proc.terminate()
    _, alive = psutil.wait_procs(list(procs.values()), timeout=3)  # some Ray processes outwait SIGTERM
    for proc in alive:
        with contextlib.suppress(psutil.Error):
            proc.kill()


def test_a_killed_trial_is_retried_and_matches_a_clean_run(
    tmp_path: Path, ray_cluster: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = _sweep_file(tmp_path, steps=900, checkpoint=150)
    out = tmp_path / "out"
    run = out / "dqn-reach-3dof-sim-s0"
    cmd = [sys.executable, "-m", "reach.cli", "sweep", "--config", str(path), "--out", str(out)]
    sweep = subprocess.Popen(
        [*cmd, "--address", ray_cluster, "--no-progress"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    killed = None
    deadline = time.time() + 240
    while time.time() < deadline and sweep.poll() is None:
        latest = run / "checkpoints" / "latest.pt"
        state = json.loads((run / "trial.json").read_text()) if (run / "trial.json").is_file() else {}
        if latest.is_file() and state.get("state") == "running" and not (run / "eval.json").exists():
            step = load_checkpoint(latest)["step"]
            if 150 <= step < 900:
                os.kill(state["pid"], signal.SIGKILL)  # the Ray worker running the trial
                killed = step
                break
        time.sleep(0.02)
    output, _ = sweep.communicate(timeout=300)
    assert killed is not None, f"the trial was not caught mid-run:\n{output}"
    assert sweep.returncode == 0, output
    state = json.loads((run / "trial.json").read_text())
    assert state["state"] == "done" and state["attempt"] == 2, state
    assert "attempt 2, resuming" in output
    # A clean run of the same trial, in this process, with the same torch threads (1 CPU).
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    spec = load_sweep(path)
    run_trial(spec.to_json(), asdict(Trial("dqn", "reach-3dof", "sim", 0)), str(tmp_path / "clean"))
    clean = tmp_path / "clean" / "dqn-reach-3dof-sim-s0"
    assert _metrics(run) == _metrics(clean)
    a = json.loads((run / "eval.json").read_text())["domains"]
    b = json.loads((clean / "eval.json").read_text())["domains"]
    assert a == b


def test_bench_sweep_reports_ratios_of_its_own_timings(tmp_path: Path) -> None:
    from reach.bench.sweep import BenchSweepConfig
    from reach.bench.sweep import run as bench_sweep

    out = tmp_path / "bench.json"
    result = bench_sweep(BenchSweepConfig(steps=100, episodes=1, workers=2, rounds=1, json_out=out))
    saved = json.loads(out.read_text())
    assert saved["trials"] == 4 and saved["ratio"] == pytest.approx(result["ratio"])
    rounds = saved["rounds_s"]
    assert all(len(v) == 1 and v[0] > 0 for v in rounds.values())
    assert saved["ratio"] == pytest.approx(rounds["sweep"][0] / rounds["sequential"][0])
    assert saved["ratio_same_resources"] == pytest.approx(
        rounds["sweep"][0] / rounds["sequential_same_resources"][0]
    )


def test_bench_sweep_refuses_zero_rounds() -> None:
    from reach.bench.sweep import BenchSweepConfig
    from reach.bench.sweep import run as bench_sweep

    with pytest.raises(ValueError, match="rounds"):
        bench_sweep(BenchSweepConfig(rounds=0))


def test_train_takes_the_command_lines_syntax_as_a_table_or_a_string(tmp_path: Path) -> None:
    table = load_sweep(_sweep_file(tmp_path))
    path = tmp_path / "as-string.toml"
    text = _sweep_file(tmp_path).read_text()
    top, resources = (
        text[: text.index("[resources]")],
        text[text.index("[resources]") : text.index("[train]")],
    )
    path.write_text(
        top + 'train = "--image-size 40 --eval-every 200 --eval-episodes 2 --checkpoint-every 100 '
        "--dqn.learning-starts 50 --dqn.buffer-size 600 --dqn.batch-size 16 "
        '--dqn.target-update-interval 50"\n' + resources
    )
    assert load_sweep(path).train == table.train
    assert table.train["dqn"]["batch_size"] == 16 and table.train["image_size"] == 40
    path.write_text(top + 'train = "--dqn.dueling false --reward progress"\n' + resources)
    with pytest.raises(SweepError, match=r"\[train\]: "):
        load_sweep(path)  # a flag takes no value: refused in one line, as reach train refuses it
    path.write_text(top + resources + "[train.dqn]\ndueling = false\n")
    assert load_sweep(path).train == {"dqn": {"dueling": False}}
