"""Tier 3: the command line end to end, on tiny sizes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import pytest

from reach.cli import main


def test_frames_writes_a_grid(tmp_path: Path) -> None:
    out = tmp_path / "f.png"
    assert (
        main(
            [
                "frames",
                "--domains",
                "sim",
                "--episodes",
                "3",
                "--image-size",
                "32",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] == 32 * 2 + 4 and img.std() > 0


def test_frames_refuses_bad_domain_and_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "f.png"
    out.write_bytes(b"keep me")
    assert main(["frames", "--domains", "sim,mars", "--out", str(out)]) == 2
    assert "unknown domain 'mars'; valid: synthetic, sim" in capsys.readouterr().err
    assert out.read_bytes() == b"keep me"


def test_frames_refuses_unknown_task(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["frames", "--task", "reach-9dof", "--out", str(tmp_path / "f.png")]) == 2
    assert "valid: dmc-reacher-easy" in capsys.readouterr().err
    assert not (tmp_path / "f.png").exists()


def test_bench_env_prints_ratios_and_json(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "b.json"
    args = [
        "bench",
        "env",
        "--sizes",
        "16",
        "--steps",
        "40",
        "--peer-steps",
        "5",
        "--rounds",
        "2",
        "--envs-per-worker",
        "1",
        "--workers",
        "1",
        "--json-out",
        str(out),
    ]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "reach / gymnasium Reacher-v5" in text and "reach / dm_control reacher" in text
    result = json.loads(out.read_text())
    block = result["sizes"]["16"]
    figures = block["steps_per_s"]
    assert figures["reach"] > 0 and figures["dm_control reacher"] > 0
    assert result["machine"]["cores"] >= 1
    # Every round kept; each vector round is divided by the one env of the same round.
    rounds = block["rounds_steps_per_s"]
    assert all(len(v) == 2 for v in rounds.values())
    assert figures["reach"] == pytest.approx(sum(rounds["reach"]) / 2)  # the median of two
    vector = "reach async, 1 workers x 1 envs"
    expected = [v / one for v, one in zip(rounds[vector], rounds["reach"], strict=True)]
    assert block["ratio_rounds"][f"{vector} / one env"] == pytest.approx(expected)
    assert "(rounds: " in text


def test_console_script_help() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "reach.cli", "--help"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0
    for command in ("bench", "frames", "demo", "compare"):
        assert command in proc.stdout


def test_subcommand_descriptions_are_one_flowing_paragraph() -> None:
    """A docstring's later lines reach the help without their source indentation (it was
    printed inside the descriptions of study and demo)."""
    import typing

    from reach.cli import BenchCommand, Command

    options = [*typing.get_args(Command), *typing.get_args(BenchCommand)]
    described = 0
    for option in options:
        for meta in getattr(option, "__metadata__", ()):
            text = getattr(meta, "description", None)
            if text:
                described += 1
                assert not any(line.startswith(" ") for line in text.splitlines()), text
    assert described == len(options), "every subcommand carries its config's docstring"


def test_bad_bench_sizes_exit_nonzero(capsys: pytest.CaptureFixture) -> None:
    assert main(["bench", "env", "--sizes", "0"]) == 2
    assert "sizes" in capsys.readouterr().err


def test_frames_grid_rows_per_domain_and_randomized_episodes_differ(tmp_path: Path) -> None:
    from reach.vision.frames import FramesConfig, observation_grid

    cfg = FramesConfig(out=tmp_path / "g.png", domains="sim,randomized", episodes=3, image_size=24, scale=1)
    grid = observation_grid(cfg)
    tile = 24 + 4
    assert grid.shape[0] == 2 * tile
    row = grid[tile:]  # the randomized row, label column first
    starts = [130 + i * tile for i in range(3)]
    tiles = [row[2:-2, s + 2 : s + 2 + 24] for s in starts]
    backgrounds = {t[:3, :3].tobytes() for t in tiles}
    assert len(backgrounds) == 3, "randomized episodes share a background colour"


def test_frames_star_domain_gives_a_row_per_group(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "f.png"
    args = ["frames", "--domains", "sim,dim-room~*", "--episodes", "2", "--image-size", "24", "--scale", "1"]
    assert main([*args, "--out", str(out)]) == 0
    assert cv2.imread(str(out)).shape[0] == 3 * (24 + 4)  # sim, dim-room~lighting, dim-room~effects
    assert main(["frames", "--domains", "realistic~glow", "--out", str(tmp_path / "g.png")]) == 2
    assert "unknown appearance field 'glow'" in capsys.readouterr().err
    assert not (tmp_path / "g.png").exists()


@pytest.mark.parametrize(("given", "expected"), [(None, "1"), ("0", "0")])
def test_importing_reach_turns_on_huge_pages_for_torch_unless_set(given: str | None, expected: str) -> None:
    env = {k: v for k, v in os.environ.items() if k != "THP_MEM_ALLOC_ENABLE"}
    if given is not None:
        env["THP_MEM_ALLOC_ENABLE"] = given
    code = "import os, reach; print(os.environ['THP_MEM_ALLOC_ENABLE'])"
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == expected
