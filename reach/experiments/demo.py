"""``reach demo``: the README's main job, small enough for a 2-core CPU (a few minutes).

It leads with the study's answer, from the policies shipped with the package:

1. the simulator's speed against gymnasium and dm_control (``reach bench env``, short);
2. a frame grid of every domain;
3. every shipped policy (``reach pretrained``) on the same episodes across ``sim``,
   ``synthetic``, ``realistic``, ``readings:realistic``, ``dim-room``, ``moved-camera`` and
   the twenty unseen rooms: DQN and DDPG trained on ``sim`` pixels, DQN on images drawn from
   the joint readings, and the sim-to-real pipeline trained in rule-bound randomised rooms
   only;
4. the report of those evaluations (its summary printed here too) and recordings of each
   policy's worst ``realistic`` episodes.

Nothing is trained: ``reach study`` and ``reach train RECIPE`` train (the shipped policies'
recipes are in ``reach pretrained``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from reach.bench.env import BenchEnvConfig
from reach.bench.env import run as bench_env
from reach.eval.harness import EvalConfig, evaluate_run
from reach.eval.report import ReportConfig, collect, findings, write_report
from reach.experiments.study import record_worst
from reach.pretrained import PREFIX, available
from reach.vision.domains import domain_names
from reach.vision.frames import FramesConfig
from reach.vision.frames import run as frames

DOMAINS = ("sim", "synthetic", "realistic", "readings:realistic", "dim-room", "moved-camera", "unseen")
"""Where every shipped policy is evaluated, on the same episode seeds."""


@dataclass(frozen=True)
class DemoConfig:
    """Run the short end-to-end job: env benchmark, frame grid, and every shipped policy
    evaluated on the same episodes across the study's domains and the unseen rooms, with the
    report and recordings of the worst episodes."""

    out: Path = Path("demo")
    """Folder for every output."""
    seed: int = 0
    """Seed of every episode (the same episodes for every policy)."""
    episodes: int = 6
    """Evaluation episodes per domain, and per unseen room (the default keeps the demo to a
    few minutes; the recorded figures use 100: ``reach pretrained``)."""
    workers: int = 2
    """Evaluation worker processes."""


def run(cfg: DemoConfig) -> None:
    """Every step in order; outputs land in ``cfg.out``."""
    if cfg.out.exists() and not cfg.out.is_dir():
        raise FileExistsError(f"out: {cfg.out} exists and is not a folder")
    if cfg.episodes < 1 or cfg.workers < 1:
        raise ValueError("episodes and workers must be positive")
    shipped = available()
    if not shipped:
        raise FileNotFoundError("this reach ships no pretrained policies: nothing to show")
    cfg.out.mkdir(parents=True, exist_ok=True)
    print("== simulator speed against its peers")
    bench_env(
        BenchEnvConfig(
            steps=1000, peer_steps=150, rounds=1, seed=cfg.seed, json_out=cfg.out / "bench_env.json"
        )
    )
    print("== frames of every domain")
    rooms = [d for d in domain_names() if not d.startswith(("unseen-", "validation-"))]
    domains = ",".join([*rooms, "unseen-00", "unseen-01", "readings:realistic"])
    frames(FramesConfig(out=cfg.out / "frames.png", domains=domains, seed=cfg.seed))
    evals = []
    for name, policy in shipped.items():
        print(f"== {PREFIX}{name} on the same episodes: {', '.join(DOMAINS)}")
        evals.append(cfg.out / f"eval-{name}.json")
        evaluate_run(
            EvalConfig(
                run=policy.path,
                out=evals[-1],
                domains=",".join(DOMAINS),
                episodes=cfg.episodes,
                seed=cfg.seed,
                workers=cfg.workers,
            )
        )
    report = write_report(ReportConfig(inputs=tuple(evals), out=cfg.out / "report"))
    print("== recordings of the worst realistic episodes")
    recordings = record_worst(evals)
    print("\n".join(findings(collect(tuple(evals))[1])))
    print(
        f"demo outputs in {cfg.out}/: bench_env.json, frames.png, eval-*.json, {report.name}/report.html"
        + "".join(f", {path.name}" for path in recordings)
    )
