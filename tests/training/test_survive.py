"""Tier 2-3: runs that survive what users do to them: one writer per run folder, damaged
checkpoints refused by name with resume from the newest whole one, non-finite input refused
before anything is written."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
import torch

from reach.agents.dqn import DQNConfig
from reach.cli import main
from reach.runs.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from reach.runs.rundir import RunDir
from reach.training import TrainConfig, train
from reach.training.resume import is_finished

TINY = DQNConfig(learning_starts=40, buffer_size=400, batch_size=8)


def _cfg(out: Path, **kw: object) -> TrainConfig:
    base = {
        "out": out,
        "steps": 120,
        "image_size": 40,
        "eval_every": 60,
        "eval_episodes": 1,
        "checkpoint_every": 60,
        "progress": False,
        "dqn": TINY,
    }
    return TrainConfig(**{**base, **kw})


def _snapshot(folder: Path) -> dict[str, bytes]:
    """Every file's bytes but the lock's (which holds the holder's pid)."""
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != ".lock"
    }


def _damage(path: Path) -> None:
    """Overwrite bytes in the middle of a file, as a bad disk or a stray write would."""
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 16] = b"\x7f" * 16
    path.write_bytes(bytes(data))


def test_a_checkpoint_with_bytes_overwritten_is_refused_by_name(tmp_path: Path) -> None:
    path = tmp_path / "c.pt"
    save_checkpoint({"agent_state": {"w": torch.arange(4096, dtype=torch.float32)}, "step": 1}, path)
    load_checkpoint(path)
    _damage(path)
    with pytest.raises(CheckpointError, match=r"c\.pt is (damaged|corrupt)"):
        load_checkpoint(path)


def test_a_checkpoint_with_non_finite_weights_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "nan.pt"
    weights = torch.ones(8)
    weights[3] = float("nan")
    save_checkpoint({"agent_state": {"q": {"bias": weights}}, "step": 1}, path)
    with pytest.raises(CheckpointError, match=r"agent_state\.q\.bias holds NaN"):
        load_checkpoint(path)


def test_resume_skips_a_damaged_latest_checkpoint_for_the_newest_whole_one(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    cfg = _cfg(tmp_path / "run")
    train(cfg)
    run = RunDir(cfg.out)
    assert [p.name for p in run.periodic()] == ["step_60.pt", "step_120.pt"]
    _damage(run.latest)
    _damage(run.checkpoints / "step_120.pt")
    with pytest.raises(CheckpointError, match=r"latest\.pt"):
        run.load_latest()
    assert not is_finished(cfg)  # judged from the newest whole checkpoint, step 60
    capsys.readouterr()
    train(dataclasses.replace(cfg, resume=True))
    assert "resuming from step_60.pt" in capsys.readouterr().out
    assert load_checkpoint(run.latest)["step"] == 120
    steps = [json.loads(line)["step"] for line in run.metrics.read_text().splitlines()]
    assert steps == sorted(steps)  # nothing logged twice


HOLD = """
import sys, time
from reach.training.resume import is_finished
from reach.runs.rundir import RunDir
RunDir(sys.argv[1]).acquire()
print("held", flush=True)
time.sleep(60)
"""


def test_a_second_writer_is_refused_naming_the_holder_and_changes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    cfg = _cfg(tmp_path / "run")
    train(cfg)
    before = _snapshot(cfg.out)
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(cfg.out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        argv = ["train", "--out", str(cfg.out), "--resume", "--steps", "120", "--image-size", "40"]
        argv += ["--eval-every", "60", "--eval-episodes", "1", "--checkpoint-every", "60", "--no-progress"]
        argv += ["--dqn.learning-starts", "40", "--dqn.buffer-size", "400", "--dqn.batch-size", "8"]
        capsys.readouterr()
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert f"pid {holder.pid}" in err and len(err.splitlines()) == 1, err
        # readers still work while the writer holds it
        assert (
            main(
                ["eval", str(cfg.out), "--out", str(tmp_path / "e.json"), "--episodes", "1", "--no-progress"]
            )
            == 0
        )
    finally:
        holder.kill()
        holder.wait()
    after = _snapshot(cfg.out)
    assert after == before
    # the kernel dropped the dead holder's lock: the (finished) run opens again
    time.sleep(0.1)
    assert main(argv) == 0
    assert load_checkpoint(RunDir(cfg.out).latest)["step"] == 120


@pytest.mark.parametrize(
    ("flags", "field"),
    [
        (["--time-limit", "nan"], "time_limit"),
        (["--dqn.learning-rate", "inf"], "dqn.learning_rate"),
        (["--dqn.gamma", "nan"], "dqn.gamma"),
    ],
)
def test_non_finite_numbers_are_refused_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture, flags: list[str], field: str
) -> None:
    out = tmp_path / "run"
    capsys.readouterr()
    assert main(["train", "--out", str(out), "--steps", "10", *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert field in err and "finite" in err and "Traceback" not in err, err
    assert not out.exists()


PARENT = """
import os, sys, time
os.environ.setdefault("MUJOCO_GL", "egl")
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor
from reach.lifetime import die_with_parent
from reach.sim.vector import make_vector_env

if __name__ == "__main__":
    envs = make_vector_env("reach-3dof", 2, "async", obs_mode="state")
    envs.reset(seed=0)
    pool = ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"), initializer=die_with_parent)
    pids = [p.pid for p in envs._procs] + [pool.submit(os.getpid).result()]
    print(" ".join(map(str, pids)), flush=True)
    time.sleep(60)
"""


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_no_worker_outlives_a_parent_killed_with_sigkill(tmp_path: Path) -> None:
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    assert parent.stdout is not None
    workers = [int(p) for p in parent.stdout.readline().split()]
    assert len(workers) == 3 and all(_alive(p) for p in workers)
    parent.kill()
    parent.wait()
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.1)
    assert not any(_alive(p) for p in workers)


def _alias_bomb() -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, 13):
        lines.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]")
    return "\n".join([*lines, "colors: {target: *a12}"]) + "\n"


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("colors: {target: [.nan, 0, 0]}\n", "colors.target: must be a finite number"),
        ("colors: {target: [[0, 0, 0], [.inf, 1, 1]]}\n", "must be a finite number"),
        ("", "holds no fields"),
        (_alias_bomb(), "YAML aliases, at most"),
        (f"colors: {{target: {list(range(5000))}}}\n", "expected 3 numbers"),
    ],
)
def test_bad_appearance_files_are_refused_in_one_short_line(
    tmp_path: Path, capsys: pytest.CaptureFixture, text: str, words: str
) -> None:
    room = tmp_path / "room.yaml"
    room.write_text(text)
    out = tmp_path / "run"
    capsys.readouterr()
    assert main(["train", "--out", str(out), "--domain", str(room), "--steps", "10"]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1 and len(err) < 400, err[:500]
    assert not out.exists()


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_sigterm_and_sigint_leave_a_checkpoint_at_the_step_under_way(
    tmp_path: Path, signum: int, code: int
) -> None:
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "reach.cli", "train", "--out", str(out), "--steps", "100000"]
    argv += ["--image-size", "40", "--eval-every", "100000", "--checkpoint-every", "100000"]
    argv += ["--no-progress", "--num-envs", "2", "--dqn.learning-starts", "50", "--dqn.buffer-size", "500"]
    argv += ["--dqn.batch-size", "8"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline().startswith("reach train:")
    workers = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
    deadline = time.time() + 60
    while time.time() < deadline and not RunDir(out).last_logged_step():  # a first episode ended
        time.sleep(0.1)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and signal.Signals(signum).name in lines[0], err
    step = load_checkpoint(RunDir(out).latest)["step"]
    assert f"at step {step}:" in lines[0] and step > 0
    assert not any(psutil.pid_exists(p) and psutil.Process(p).status() != "zombie" for p in workers)


TRAIN_ARGS = ["--steps", "120", "--image-size", "40", "--eval-every", "60", "--eval-episodes", "1"]
TRAIN_ARGS += ["--checkpoint-every", "60", "--no-progress", "--dqn.learning-starts", "40"]
TRAIN_ARGS += ["--dqn.buffer-size", "400", "--dqn.batch-size", "8"]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished 120-step run, copied by each test that changes it."""
    out = tmp_path_factory.mktemp("survive") / "run"
    train(_cfg(out))
    return out


def _copy(run: Path, to: Path) -> Path:
    import shutil

    shutil.copytree(run, to, ignore=shutil.ignore_patterns(".lock"))
    return to


def _other_network(run: Path, to: Path) -> Path:
    """The run's checkpoint with one layer of another width: a checkpoint of another network
    under the same configuration."""
    state = load_checkpoint(RunDir(run).latest)
    q = state["agent_state"]["q"]
    name = next(k for k, v in q.items() if v.dim() == 2)
    q[name] = torch.zeros(q[name].shape[0] // 2, q[name].shape[1])
    save_checkpoint({k: v for k, v in state.items() if k != "format"}, to)
    return to


def _edit_config(run: Path, edit) -> None:
    path = RunDir(run).config
    config = json.loads(path.read_text())
    edit(config)
    path.write_text(json.dumps(config))


CONFIG_EDITS = [
    (lambda c: c.pop("task"), "field 'task' is missing"),
    (lambda c: c.update(image_size="big"), "field 'image_size' must be a positive integer"),
    (lambda c: c.update(agent="ppo"), "field 'agent' must be one of"),
    (lambda c: c.update(dqn=3), "field 'dqn' must be an object"),
    (lambda c: c.update(schema_version=99), "schema version 99"),
]


@pytest.mark.parametrize(("edit", "words"), CONFIG_EDITS)
@pytest.mark.parametrize("command", ["eval", "record"])
def test_a_malformed_config_json_is_refused_by_field_in_one_line(
    finished_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture, edit, words: str, command: str
) -> None:
    run = _copy(finished_run, tmp_path / "run")
    _edit_config(run, edit)
    before = _snapshot(run)
    out = tmp_path / ("e.json" if command == "eval" else "e.rrd")
    capsys.readouterr()
    assert main([command, str(run), "--out", str(out), "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "config.json" in err and len(err.splitlines()) == 1, err
    assert _snapshot(run) == before and not out.exists()


@pytest.mark.parametrize("command", ["eval", "record", "train"])
def test_a_checkpoint_of_another_network_is_refused_by_name(
    finished_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture, command: str
) -> None:
    run = _copy(finished_run, tmp_path / "run")
    if command == "train":
        _other_network(run, RunDir(run).latest)
        argv = ["train", "--out", str(run), "--resume", *TRAIN_ARGS]
        where = RunDir(run).latest
    else:
        where = _other_network(run, tmp_path / "other.pt")
        argv = [command, str(run), "--checkpoint", str(where), "--episodes", "1"]
        argv += ["--out", str(tmp_path / ("e.json" if command == "eval" else "e.rrd"))]
    before = _snapshot(run)
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert f"checkpoint {where} is of another network: size mismatch" in err, err
    assert len(err.splitlines()) == 1 and len(err) < 400
    assert _snapshot(run) == before


def test_a_failed_start_leaves_nothing_so_the_command_can_be_retried(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "run"
    capsys.readouterr()
    assert main(["train", "--out", str(out), *TRAIN_ARGS, "--image-size", "3"]) == 2
    err = capsys.readouterr().err.strip()
    assert "too small" in err and len(err.splitlines()) == 1, err
    assert not out.exists()
    kept = tmp_path / "kept"  # a folder that held other files keeps them, and only them
    kept.mkdir()
    (kept / "notes.txt").write_text("mine")
    assert main(["train", "--out", str(kept), *TRAIN_ARGS, "--image-size", "3"]) == 2
    assert sorted(p.name for p in kept.iterdir()) == ["notes.txt"]
    assert main(["train", "--out", str(out), *TRAIN_ARGS]) == 0


def test_a_metrics_line_without_its_step_does_not_strand_the_run(finished_run: Path, tmp_path: Path) -> None:
    run = RunDir(_copy(finished_run, tmp_path / "run"))
    (run.checkpoints / "step_60.pt").replace(run.latest)  # back to step 60
    with run.metrics.open("a") as handle:
        handle.write('{"eval/success_rate": 0.5}\n{"step": "x"}\n')
    assert main(["train", "--out", str(run.root), "--resume", *TRAIN_ARGS]) == 0
    assert load_checkpoint(run.latest)["step"] == 120
    records = [json.loads(line) for line in run.metrics.read_text().splitlines()]
    assert all(isinstance(r.get("step"), int) for r in records)
    assert [r["step"] for r in records] == sorted(r["step"] for r in records)


def test_stale_temp_files_of_cut_writes_are_removed_at_the_next_start(
    finished_run: Path, tmp_path: Path
) -> None:
    run = RunDir(_copy(finished_run, tmp_path / "run"))
    stale = [run.checkpoints / ".latest.pt.k2j4.tmp", run.root / ".metrics.jsonl.x1.tmp"]
    stale.append(run.checkpoints / ".exact_60.npz.q9.tmp")
    for path in stale:
        path.write_bytes(b"\0" * 1000)
    (run.root / "notes.tmp").write_text("not ours")
    assert main(["train", "--out", str(run.root), "--resume", *TRAIN_ARGS]) == 0
    assert not any(p.exists() for p in stale)
    assert (run.root / "notes.tmp").exists()


FAULT_ARGS = ["--obs-mode", "state", "--steps", "600", "--checkpoint-every", "50", "--eval-every", "200"]
FAULT_ARGS += ["--eval-episodes", "1", "--sample-frames", "2", "--no-progress", "--exact-resume"]
FAULT_ARGS += ["--dqn.learning-starts", "50", "--dqn.buffer-size", "400", "--dqn.batch-size", "8"]
KILLS = 20


def _comparable(records: list[dict]) -> list[dict]:
    """Metrics records without the wall-clock figures."""
    return [{k: v for k, v in r.items() if k != "train/steps_per_s"} for r in records]


KILLER = """
import json, os, random, shutil, signal, sys, time
os.environ.setdefault("MUJOCO_GL", "egl")
from reach.cli import main
from reach.runs.rundir import RunDir

out, kills_wanted, argv = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
rng, kills, attempts = random.Random(0), 0, 0
while True:
    attempts += 1
    resume = ["--resume"] if RunDir(out).resumable else []
    child = os.fork()  # from a process that has imported everything and run nothing
    if child == 0:
        sys.stdout = open(os.devnull, "w")
        os._exit(main([*argv, "--out", out, *resume]))
    deadline = time.monotonic() + (rng.uniform(0.3, 3.0) if kills < kills_wanted else 300)
    ended = False
    while not ended and time.monotonic() < deadline:
        ended = os.waitpid(child, os.WNOHANG) != (0, 0)
        time.sleep(0.01)
    if not ended:
        os.kill(child, signal.SIGKILL)  # no handler runs; a write may be cut anywhere
        os.waitpid(child, 0)
        kills += 1
        continue
    if kills >= kills_wanted:
        break
    shutil.rmtree(out)  # finished before its kill: again from scratch, for the kills left
print(json.dumps({"kills": kills, "attempts": attempts}))
"""


def test_kill_9_at_20_random_moments_loses_and_repeats_nothing(tmp_path: Path) -> None:
    whole = tmp_path / "whole"
    assert main(["train", *FAULT_ARGS, "--out", str(whole)]) == 0
    out = tmp_path / "killed"
    script = tmp_path / "killer.py"
    script.write_text(KILLER)
    argv = [sys.executable, str(script), str(out), str(KILLS), "train", *FAULT_ARGS]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["kills"] == KILLS and result["attempts"] > KILLS
    run, reference = RunDir(out), RunDir(whole)
    assert _comparable(run.read_metrics()) == _comparable(reference.read_metrics())
    mine, theirs = load_checkpoint(run.latest), load_checkpoint(reference.latest)
    assert mine["step"] == theirs["step"] == 600
    for name, weights in theirs["agent_state"]["q"].items():
        torch.testing.assert_close(mine["agent_state"]["q"][name], weights, rtol=0, atol=0)
    assert not list(run.root.rglob(".*.tmp"))


BAD_TRAIN = [
    (["--image-size", "100000"], "image_size: at most"),
    (["--dqn.buffer-size", "1000000000"], "more than this machine's"),
    (["--num-envs", "1000", "--steps", "10"], "num_envs: at most --steps"),
    (["--steps", "0"], "steps: must be at least 1"),
    (["--time-limit", "-5"], "time_limit:"),
    (["--dqn.gamma", "1.5"], "dqn.gamma: in [0, 1]"),
    (["--domain", "no-such-room.yaml"], "no-such-room.yaml"),
    (["--task", "nope"], "unknown task 'nope'"),
    (["--connect", "rerun+http://127.0.0.1:9/proxy"], "no rerun viewer listens at"),
]


@pytest.mark.parametrize(("flags", "words"), BAD_TRAIN)
def test_bad_training_input_is_refused_in_one_line_creating_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture, flags: list[str], words: str
) -> None:
    out = tmp_path / "run"
    capsys.readouterr()
    assert main(["train", "--out", str(out), *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert not out.exists()


BAD_READS = [
    (["eval", "--episodes", "0"], "episodes and workers must be at least 1"),
    (["eval", "--workers", "0"], "episodes and workers must be at least 1"),
    (["eval", "--worker-timeout", "0"], "worker_timeout: must be a positive"),
    (["eval", "--domains", "nowhere"], "unknown domain 'nowhere'"),
    (["eval", "--domains", "sim,sim"], "each domain once"),
    (["record", "--episodes", "0"], "episodes must be at least 1"),
    (["record", "--domain", "nowhere"], "unknown domain 'nowhere'"),
    (["record", "--connect", "http://x"], "expected a port or"),
]


@pytest.mark.parametrize(("argv", "words"), BAD_READS)
def test_bad_evaluation_input_is_refused_in_one_line_changing_nothing(
    finished_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture, argv: list[str], words: str
) -> None:
    before = _snapshot(finished_run)
    out = tmp_path / ("out.json" if argv[0] == "eval" else "out.rrd")
    capsys.readouterr()
    assert main([argv[0], str(finished_run), "--out", str(out), *argv[1:]]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert not out.exists() and _snapshot(finished_run) == before
    assert not list(tmp_path.iterdir())
