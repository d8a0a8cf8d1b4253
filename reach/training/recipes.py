"""Named training recipes: ``reach train RECIPE --out DIR [overrides]``.

A recipe is a full ``reach train`` configuration under a name, built in code (a
``TrainConfig``, or another recipe's with a field replaced), each one the configuration of a
result that BENCHMARKS.md records in the section ``section``; its command is derived from
it (``Recipe.command``, shown by ``reach train RECIPE --help``). Overrides on the command
line change any field of it, as tyro's base-configuration support gives: ``reach train
dqn-sim --out runs/a --seed 3``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from reach.agents.ddpg import DDPGConfig
from reach.agents.dqn import DQNConfig
from reach.agents.transfer import TransferConfig
from reach.runs.config import TrainConfig, changed_fields, option_args

# Fields a recorded command set that do not change what a run learns (how many checkpoints it
# keeps on disk); the recipes leave them at the defaults.
BOOKKEEPING = ("out", "keep_checkpoints", "progress", "quiet", "recipe")


@dataclass(frozen=True)
class Recipe:
    """One named configuration and where its result is recorded."""

    name: str
    about: str
    """What it trains, in one line (``reach train --help`` lists it)."""
    section: str
    """The BENCHMARKS.md heading whose table records its result."""
    base: TrainConfig
    """The configuration (its ``out`` and ``seed`` are the run's own)."""

    @property
    def command(self) -> str:
        """Its ``reach train`` command, derived from :attr:`base`: every field that differs
        from the defaults, then ``--seed S --out RUN`` (``S`` the seed, ``RUN`` the folder)."""
        return " ".join(
            ["reach", "train", *flags(self.base, TrainConfig(out=RUN)), "--seed", "S", "--out", "RUN"]
        )

    def config(self) -> TrainConfig:
        """The recipe as a ``TrainConfig`` whose ``out`` is still to be given."""
        return dataclasses.replace(self.base, **_bookkeeping_defaults(), recipe=self.name)


RUN = Path("RUN")
"""The placeholder folder of a recipe's configuration."""


def flags(cfg: TrainConfig, default: TrainConfig) -> list[str]:
    """The command-line options that turn ``default`` into ``cfg`` (nested configurations as
    ``--dqn.name``), in field order; the fields that do not change what a run learns
    (:data:`BOOKKEEPING`) and the seed are left out."""
    changed = changed_fields(cfg, default)
    return option_args({k: v for k, v in changed.items() if k not in (*BOOKKEEPING, "seed")})


def _bookkeeping_defaults() -> dict[str, Any]:
    import tyro

    kept = set(BOOKKEEPING) - {"recipe"}
    defaults = {f.name: f.default for f in dataclasses.fields(TrainConfig) if f.name in kept}
    return {**defaults, "out": tyro.MISSING}


# The recipes, each built in code from a base (a recipe that adds one setting to another is
# that one with the setting replaced). BENCHMARKS.md records each one's command and result.
DQN_SIM = TrainConfig(
    out=RUN,
    task="reach-3dof",
    agent="dqn",
    domain="sim",
    reward="progress",
    steps=480_000,
    time_limit=1200.0,
    eval_every=60_000,
    eval_episodes=50,
    dqn=DQNConfig(encoder="keypoints", aux_weight=10.0, train_freq=8, ema_tau=2e-4, learning_rate=1e-3),
)
DQN_SIM_DEMOS = dataclasses.replace(
    DQN_SIM,
    demo_fraction=0.25,
    # the step size its recorded seeds were trained at, so the recipe still names what ran
    dqn=dataclasses.replace(DQN_SIM.dqn, learning_rate=5e-4),
)
DQN_SYNTHETIC = dataclasses.replace(
    DQN_SIM,
    domain="synthetic",
    steps=560_000,
    eval_every=80_000,
    dqn=DQNConfig(encoder="keypoints", train_freq=8, ema_tau=2e-4),
)
DDPG_SIM = TrainConfig(
    out=RUN,
    task="reach-3dof",
    agent="ddpg",
    domain="sim",
    reward="progress",
    steps=400_000,
    time_limit=2400.0,
    eval_every=20_000,
    eval_episodes=50,
    ddpg=DDPGConfig(encoder="keypoints", aux_weight=10.0),
)
DDPG_REACHER_EASY = TrainConfig(
    out=RUN,
    task="dmc-reacher-easy",
    agent="ddpg",
    image_size=84,
    frame_stack=3,
    action_repeat=4,
    steps=25_000,
    eval_every=2_500,
    eval_episodes=10,
    checkpoint_every=2_500,
    ddpg=DDPGConfig(batch_size=256, gamma=0.99, std_steps=25_000, learning_starts=1_000),
)
DQN_RANDOMIZED_WIDE = TrainConfig(
    out=RUN,
    task="reach-3dof",
    agent="dqn",
    domain="randomized-wide",
    reward="progress",
    image_size=128,
    steps=300_000,
    eval_every=100_000,
    eval_episodes=20,
    dqn=DQNConfig(
        encoder="keypoints",
        aux_weight=10.0,
        aux_links=True,
        train_freq=8,
        ema_tau=2e-4,
        pretrain_episodes=7_000,
        pretrain_updates=14_000,
        input_norm=True,
    ),
)
TRANSFER_BROAD = TrainConfig(out=RUN, agent="transfer", domain="randomized-broad", eval_episodes=50)
TRANSFER_HEATMAPS = dataclasses.replace(
    TRANSFER_BROAD,
    image_size=160,
    transfer=TransferConfig(
        network="heatmaps",
        rooms=8_000,
        frames_per_room=8,
        updates=6_000,
        batch_size=32,
        dagger_rounds=0,
        jitter=0.0,
        shift_pad=0,
    ),
)

RECIPES: dict[str, Recipe] = {
    r.name: r
    for r in (
        Recipe(
            "dqn-sim",
            "DQN on reach-3dof `sim` pixels: keypoint encoder, auxiliary loss, 20 minutes",
            "DQN from pixels: `sim` and `synthetic`, 90% in 20 minutes",
            DQN_SIM,
        ),
        Recipe(
            "dqn-sim-demos",
            "dqn-sim with the scripted planner acting in a quarter of the training episodes",
            "DQN from pixels: `sim` and `synthetic`, 90% in 20 minutes",
            DQN_SIM_DEMOS,
        ),
        Recipe(
            "dqn-synthetic",
            "DQN on reach-3dof `synthetic` images drawn from the joint readings, 20 minutes",
            "DQN from pixels: `sim` and `synthetic`, 90% in 20 minutes",
            DQN_SYNTHETIC,
        ),
        Recipe(
            "ddpg-sim",
            "DDPG on reach-3dof `sim` pixels: keypoint encoder, auxiliary loss, 40 minutes",
            "DDPG from pixels: `sim`, 80% in 40 minutes",
            DDPG_SIM,
        ),
        Recipe(
            "ddpg-reacher-easy",
            "DDPG on dm_control's reacher-easy from 84 px pixels, DrQ's setting, 100k env steps",
            "DDPG on dm_control's reacher-easy (the GPU check's setting, on the CPU)",
            DDPG_REACHER_EASY,
        ),
        Recipe(
            "dqn-randomized-wide",
            "DQN on `randomized-wide` at 128 px: supervised start of 7,000 rooms, standardized "
            "images, 300k steps",
            "Domain randomisation: what it keeps on `realistic`",
            DQN_RANDOMIZED_WIDE,
        ),
        Recipe(
            "transfer-broad",
            "Sim-to-real pipeline on `randomized-broad`: state teacher, perception, distilled student",
            "The whole pipeline, five seeds",
            TRANSFER_BROAD,
        ),
        Recipe(
            "transfer-heatmaps",
            "Sim-to-real on rule-bound `randomized-broad`: heatmaps perception at 160 px told the "
            "target's colour, the oracle controller, the camera registered to the joint readings",
            "Sim-to-real, second design: a named target, solvable rooms, heatmaps, the readings",
            TRANSFER_HEATMAPS,
        ),
    )
}


def recipes_help() -> str:
    """The recipes as ``reach train --help`` lists them: one paragraph each (the help
    formatter keeps paragraphs and reflows the lines inside one)."""
    lines = [f"{name}: {r.about}" for name, r in RECIPES.items()]
    return (
        "One agent's options only: reach train dqn|ddpg|transfer --out DIR [options] (its "
        "--help lists them).\n\nNamed recipes (reach train RECIPE --out DIR [overrides]; each "
        "is a command whose result BENCHMARKS.md records):\n\n" + "\n\n".join(lines)
    )


def parse_recipe(name: str, args: list[str]) -> TrainConfig:
    """``reach train NAME ARGS``: the recipe with ``args`` as overrides; an unknown name is
    refused (tyro prints the usage and exits 2 for bad overrides and for ``--help``)."""
    import tyro

    if name not in RECIPES:
        raise ValueError(f"unknown recipe {name!r}; valid: {', '.join(RECIPES)}")
    recipe = RECIPES[name]
    return tyro.cli(
        TrainConfig,
        args=args,
        default=recipe.config(),
        prog=f"reach train {name}",
        description=f"{recipe.about}.\n\nThe recorded command ({recipe.section!r} in BENCHMARKS.md):\n"
        f"{recipe.command}\n\nAny option below overrides it.",
    )


AGENTS = ("dqn", "ddpg", "sac", "transfer")
"""The agents ``reach train AGENT`` names, each with its own options."""


def _agent_view(agent: str) -> type:
    """``TrainConfig`` as ``reach train AGENT`` shows it: the agent fixed and the other
    agents' option groups hidden (they keep their defaults)."""
    import tyro

    from reach.runs.config import AGENT_CONFIGS

    hidden = [
        (name, tyro.conf.Suppress[cls], dataclasses.field(default_factory=cls))
        for name, cls in AGENT_CONFIGS.items()
        if name != agent
    ]
    fields = [("agent", tyro.conf.Suppress[str], dataclasses.field(default=agent)), *hidden]
    return dataclasses.make_dataclass(f"Train_{agent}", fields, bases=(TrainConfig,), frozen=True)


def parse_agent(agent: str, args: list[str]) -> TrainConfig:
    """``reach train AGENT ARGS``: the shared options and that agent's own (tyro prints the
    usage and exits 2 for bad options and for ``--help``)."""
    import tyro

    view = tyro.cli(
        _agent_view(agent),
        args=args,
        prog=f"reach train {agent}",
        description=f"Train {agent}: the options every run shares and --{agent}.* (the other "
        "agents' options keep their defaults).",
    )
    return TrainConfig(**{f.name: getattr(view, f.name) for f in dataclasses.fields(TrainConfig)})
