"""Named training recipes: ``reach train RECIPE --out DIR [overrides]``.

A recipe is a full ``reach train`` configuration under a name, each one the command of a
result that BENCHMARKS.md records (``command``, in the section ``section``). Overrides on
the command line change any field of it, as tyro's base-configuration support gives:
``reach train dqn-sim --out runs/a --seed 3``.
"""

from __future__ import annotations

import dataclasses
import shlex
from dataclasses import dataclass
from typing import Any

from reach.runs.config import TrainConfig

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
    command: str
    """The recorded ``reach train`` command (``S`` for the seed, ``RUN`` for the folder)."""

    def args(self, seed: int = 0, out: str = "RUN") -> list[str]:
        """The recorded command's arguments after ``reach train``, for one seed."""
        words = shlex.split(self.command)
        assert words[:2] == ["reach", "train"], self.command
        return [out if w == "RUN" else str(seed) if w == "S" else w for w in words[2:]]

    def config(self) -> TrainConfig:
        """The recipe as a ``TrainConfig`` whose ``out`` is still to be given."""
        import tyro

        cfg = tyro.cli(TrainConfig, args=self.args(), prog=f"reach train {self.name}")
        return dataclasses.replace(cfg, **_bookkeeping_defaults(), recipe=self.name)


def _bookkeeping_defaults() -> dict[str, Any]:
    import tyro

    kept = set(BOOKKEEPING) - {"recipe"}
    defaults = {f.name: f.default for f in dataclasses.fields(TrainConfig) if f.name in kept}
    return {**defaults, "out": tyro.MISSING}


RECIPES: dict[str, Recipe] = {
    r.name: r
    for r in (
        Recipe(
            "dqn-sim",
            "DQN on reach-3dof `sim` pixels: keypoint encoder, auxiliary loss, 20 minutes",
            "DQN from pixels: `sim` and `synthetic`, 90% in 20 minutes",
            "reach train --task reach-3dof --agent dqn --domain sim --reward progress "
            "--steps 480000 --time-limit 1200 --eval-every 60000 --eval-episodes 50 "
            "--checkpoint-every 10000 --keep-checkpoints 100 --seed S --dqn.encoder keypoints "
            "--dqn.aux-weight 10 --dqn.train-freq 8 --dqn.ema-tau 2e-4 --out RUN",
        ),
        Recipe(
            "dqn-sim-demos",
            "dqn-sim with the scripted planner acting in a quarter of the training episodes",
            "DQN from pixels: `sim` and `synthetic`, 90% in 20 minutes",
            "reach train --task reach-3dof --agent dqn --domain sim --reward progress "
            "--steps 480000 --time-limit 1200 --eval-every 60000 --eval-episodes 50 "
            "--checkpoint-every 10000 --keep-checkpoints 100 --seed S --dqn.encoder keypoints "
            "--dqn.aux-weight 10 --dqn.train-freq 8 --dqn.ema-tau 2e-4 --demo-fraction 0.25 --out RUN",
        ),
        Recipe(
            "dqn-synthetic",
            "DQN on reach-3dof `synthetic` images drawn from the joint readings, 20 minutes",
            "DQN from pixels: `sim` and `synthetic`, 90% in 20 minutes",
            "reach train --task reach-3dof --agent dqn --domain synthetic --reward progress "
            "--steps 560000 --time-limit 1200 --eval-every 80000 --eval-episodes 50 "
            "--checkpoint-every 10000 --keep-checkpoints 100 --seed S --dqn.encoder keypoints "
            "--dqn.train-freq 8 --dqn.ema-tau 2e-4 --out RUN",
        ),
        Recipe(
            "ddpg-sim",
            "DDPG on reach-3dof `sim` pixels: keypoint encoder, auxiliary loss, 40 minutes",
            "DDPG from pixels: `sim`, 80% in 40 minutes",
            "reach train --task reach-3dof --agent ddpg --domain sim --reward progress "
            "--steps 400000 --time-limit 2400 --eval-every 20000 --eval-episodes 50 "
            "--checkpoint-every 10000 --keep-checkpoints 100 --seed S "
            "--ddpg.encoder keypoints --ddpg.aux-weight 10 --out RUN",
        ),
        Recipe(
            "ddpg-reacher-easy",
            "DDPG on dm_control's reacher-easy from 84 px pixels, DrQ's setting, 100k env steps",
            "DDPG on dm_control's reacher-easy (the GPU check's setting, on the CPU)",
            "reach train --task dmc-reacher-easy --agent ddpg --image-size 84 --frame-stack 3 "
            "--action-repeat 4 --steps 25000 --ddpg.batch-size 256 --ddpg.gamma 0.99 "
            "--ddpg.std-steps 25000 --ddpg.learning-starts 1000 --eval-every 2500 --eval-episodes 10 "
            "--checkpoint-every 2500 --seed S --out RUN",
        ),
        Recipe(
            "dqn-randomized-wide",
            "DQN on `randomized-wide` at 128 px: supervised start of 7,000 rooms, standardized "
            "images, 300k steps",
            "Domain randomisation: what it keeps on `realistic`",
            "reach train --task reach-3dof --agent dqn --domain randomized-wide --reward progress "
            "--image-size 128 --steps 300000 --eval-every 100000 --eval-episodes 20 "
            "--checkpoint-every 10000 --keep-checkpoints 100 --seed S --dqn.encoder keypoints "
            "--dqn.aux-weight 10 --dqn.aux-links --dqn.train-freq 8 --dqn.ema-tau 2e-4 "
            "--dqn.pretrain-episodes 7000 --dqn.pretrain-updates 14000 --dqn.input-norm --out RUN",
        ),
        Recipe(
            "transfer-broad",
            "Sim-to-real pipeline on `randomized-broad`: state teacher, perception, distilled student",
            "The whole pipeline, five seeds",
            "reach train --agent transfer --domain randomized-broad --out RUN --seed S "
            "--eval-episodes 50 --no-progress",
        ),
    )
}


def recipes_help() -> str:
    """The recipes as ``reach train --help`` lists them: one paragraph each (the help
    formatter keeps paragraphs and reflows the lines inside one)."""
    lines = [f"{name}: {r.about}" for name, r in RECIPES.items()]
    return (
        "Named recipes (reach train RECIPE --out DIR [overrides]; each is a command whose "
        "result BENCHMARKS.md records):\n\n" + "\n\n".join(lines)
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
