"""Tier 3: ``reach train`` and ``reach record`` stream live to a running rerun server (one
started here on the loopback address, saving what arrives), as well as writing their files;
``--connect`` with nothing listening is refused before anything is written."""

from __future__ import annotations

import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from reach.cli import main

RERUN = next((str(p) for p in [Path(sys.executable).with_name("rerun")] if p.exists()), shutil.which("rerun"))


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.filterwarnings("ignore:RRD file has no footer")  # rerun --save ends by Ctrl-C
@pytest.mark.skipif(RERUN is None, reason="rerun's binary (rerun-sdk) is not on PATH")
def test_train_and_record_stream_to_a_local_rerun_server(
    run_dir: Path, tmp_path: Path, read_recording
) -> None:
    port, arrived = _free_port(), tmp_path / "arrived.rrd"
    server = subprocess.Popen(
        [RERUN, "--port", str(port), "--save", str(arrived)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.time() + 30
        while time.time() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.2)
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        recorded = tmp_path / "episodes.rrd"
        assert (
            main(["record", str(run_dir), "--out", str(recorded), "--episodes", "1", "--connect", url]) == 0
        )
        run = tmp_path / "run"
        argv = ["train", "--out", str(run), "--steps", "120", "--image-size", "40", "--eval-every", "60"]
        argv += ["--eval-episodes", "1", "--checkpoint-every", "120", "--dqn.learning-starts", "40"]
        argv += ["--dqn.buffer-size", "400", "--dqn.batch-size", "8", "--no-progress", "--connect", str(port)]
        assert main(argv) == 0
        time.sleep(1.0)
    finally:
        server.send_signal(signal.SIGINT)
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:  # a viewer slow to stop: what it saved is checked below
            server.kill()
            server.wait(timeout=30)
    assert recorded.exists() and (run / "train.rrd").exists()  # the files are written as usual
    entities, scalars = read_recording(arrived)
    assert any(e.startswith("/scene") for e in entities), entities  # the recorded episode arrived
    assert "eval/success_rate" in scalars and "train/episode_return" in scalars  # the run's metrics
    assert "/samples/observation" in entities


def test_connect_with_nothing_listening_is_refused_before_anything_is_written(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    port = _free_port()
    capsys.readouterr()
    out = tmp_path / "run"
    assert main(["train", "--out", str(out), "--steps", "10", "--connect", str(port)]) == 2
    assert main(["record", str(run_dir), "--out", str(tmp_path / "r.rrd"), "--connect", str(port)]) == 2
    assert main(["record", str(run_dir), "--out", str(tmp_path / "r.rrd"), "--connect", "http://x"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("reach: error: connect: ") for line in err), err
    assert "no rerun viewer listens at" in err[0] and "expected a port or" in err[2]
    assert not out.exists() and not (tmp_path / "r.rrd").exists()
