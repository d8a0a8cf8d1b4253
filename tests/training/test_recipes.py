"""Named recipes: each is a recorded BENCHMARKS.md command, valid, overridable, listed."""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import pytest

from reach.cli import main, parse
from reach.runs.config import TrainConfig
from reach.training.recipes import AGENTS, BOOKKEEPING, RECIPES
from tests.test_docs import DOCS, argv

ROOT = Path(__file__).resolve().parents[2]


def learning_fields(cfg: TrainConfig) -> dict:
    """Every field but the ones that do not change what a run learns, and its seed."""
    values = dataclasses.asdict(cfg)
    return {k: v for k, v in values.items() if k not in (*BOOKKEEPING, "seed")}


@functools.cache
def recorded_configs() -> tuple[TrainConfig, ...]:
    configs = []
    for name, _, command in DOCS:
        if name == "BENCHMARKS.md" and command.startswith("reach train "):
            cfg = parse(argv(command))
            if isinstance(cfg, TrainConfig):
                configs.append(cfg)
    return tuple(configs)


@pytest.mark.parametrize("name", list(RECIPES))
def test_recipe_is_a_recorded_command_of_benchmarks(name: str) -> None:
    recipe = RECIPES[name]
    lines = (ROOT / "BENCHMARKS.md").read_text().splitlines()
    headings = {line.lstrip("#").strip() for line in lines if line.startswith("#")}
    assert recipe.section in headings
    mine = learning_fields(parse(["train", name, "--out", "runs/x"]))
    assert any(learning_fields(cfg) == mine for cfg in recorded_configs())


@pytest.mark.parametrize("name", list(RECIPES))
def test_recipe_validates(name: str, tmp_path: Path) -> None:
    cfg = parse(["train", name, "--out", str(tmp_path / "run")])
    assert isinstance(cfg, TrainConfig)
    cfg.validate()
    assert not (tmp_path / "run").exists()


def test_overrides_change_only_what_they_name() -> None:
    base = parse(["train", "dqn-sim", "--out", "a"])
    cfg = parse(["train", "dqn-sim", "--out", "b", "--seed", "3", "--dqn.learning-rate", "5e-4"])
    assert (cfg.seed, cfg.dqn.learning_rate, cfg.steps, cfg.dqn.aux_weight) == (3, 5e-4, 480_000, 10.0)
    dqn = dataclasses.replace(cfg.dqn, learning_rate=base.dqn.learning_rate)
    assert dataclasses.replace(cfg, out=base.out, seed=base.seed, dqn=dqn) == base
    # a recipe's bookkeeping is the defaults', not the recorded command's
    assert base.keep_checkpoints == TrainConfig(out=Path("x")).keep_checkpoints


def test_unknown_recipe_is_refused_in_one_line(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["train", "dqn-sm", "--out", str(tmp_path / "r")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "dqn-sm" in err and "dqn-sim" in err
    assert not (tmp_path / "r").exists()


def test_train_help_lists_every_recipe(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        parse(["train", "--help"])
    text = capsys.readouterr().out
    for name, recipe in RECIPES.items():
        assert name in text and recipe.about in text


def test_a_recipe_run_names_its_recipe_and_resume_asks_for_it(tmp_path: Path, capsys) -> None:
    short = ["--steps", "200", "--eval-every", "200", "--eval-episodes", "1", "--checkpoint-every", "200"]
    run = tmp_path / "run"
    assert main(["train", "dqn-sim", "--out", str(run), *short, "--time-limit", "0", "--quiet"]) == 0
    assert '"recipe": "dqn-sim"' in (run / "config.json").read_text()
    before = (run / "metrics.jsonl").read_text()
    assert main(["train", "--out", str(run), "--steps", "200", "--resume", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"reach train dqn-sim --out {run} --resume" in err and err.count("\n") == 1
    assert (run / "metrics.jsonl").read_text() == before


@pytest.mark.parametrize("name", list(RECIPES))
def test_a_recipes_derived_command_gives_its_config(name: str) -> None:
    import shlex

    recipe = RECIPES[name]
    words = shlex.split(recipe.command)
    assert words[:2] == ["reach", "train"] and words[-4:] == ["--seed", "S", "--out", "RUN"]
    derived = parse(argv(recipe.command))
    assert learning_fields(derived) == learning_fields(parse(["train", name, "--out", "runs/x"]))


def test_a_recipe_built_from_another_differs_in_what_it_replaces() -> None:
    demos, sim = RECIPES["dqn-sim-demos"].config(), RECIPES["dqn-sim"].config()
    # dqn-sim-demos keeps the step size its recorded seeds were trained at
    same_rate = dataclasses.replace(demos.dqn, learning_rate=sim.dqn.learning_rate)
    assert (
        dataclasses.replace(demos, demo_fraction=sim.demo_fraction, recipe=sim.recipe, dqn=same_rate) == sim
    )
    assert "--demo-fraction 0.25" in RECIPES["dqn-sim-demos"].command


def test_train_agent_shows_and_takes_that_agents_options_only(capsys: pytest.CaptureFixture) -> None:
    cfg = parse(["train", "ddpg", "--out", "runs/x", "--ddpg.gamma", "0.9", "--steps", "500"])
    assert isinstance(cfg, TrainConfig) and type(cfg) is TrainConfig
    assert (cfg.agent, cfg.ddpg.gamma, cfg.steps) == ("ddpg", 0.9, 500)
    assert cfg.dqn == TrainConfig(out=Path("x")).dqn  # the others keep their defaults
    with pytest.raises(SystemExit) as exc:
        parse(["train", "ddpg", "--out", "runs/x", "--dqn.gamma", "0.9"])
    assert exc.value.code == 2
    capsys.readouterr()
    with pytest.raises(SystemExit):
        parse(["train", "transfer", "--help"])
    text = capsys.readouterr().out
    assert "--transfer.rooms" in text and "--dqn." not in text and "--ddpg." not in text
    assert "--agent {" not in text  # fixed by the subcommand


@pytest.mark.parametrize("agent", AGENTS)
def test_each_agents_help_lists_at_most_fifty_options(
    agent: str, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A newcomer reads one agent's options, not every agent's: the shared ones and its own."""
    import re

    monkeypatch.setenv("COLUMNS", "100")
    with pytest.raises(SystemExit):
        parse(["train", agent, "--help"])
    text = capsys.readouterr().out
    options = set(re.findall(r"^[│ ]*(--[a-z][a-z0-9.-]*)", text, flags=re.MULTILINE)) - {"--help"}
    assert {"--out", "--steps", "--seed", f"--{agent}.learning-rate"} <= options
    assert not any(o.startswith("--") and "." in o and not o.startswith(f"--{agent}.") for o in options)
    assert len(options) <= 50, sorted(options)
