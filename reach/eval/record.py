"""``reach record``: rerun recordings of a trained run's greedy episodes, for review frame
by frame (``rerun FILE.rrd``).

Per step: the agent's input image (and, in ``readings:WORLD`` mode, the world camera's
image beside it), joint angles, action, reward, distance to target and success; the arm's
links and the target in a 3D view; each episode on its own ``episode`` timeline value with
a ``step`` timeline inside it; a blueprint laying the views out. Images are JPEG, so a
100-episode file stays small.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import tyro

from reach.eval.harness import episode_seeds, load_run
from reach.progress import progress_bar
from reach.recording import recording, viewer_url
from reach.runs.config import env_kwargs_from
from reach.runs.policy import policy_for
from reach.runs.rollout import rollout
from reach.runs.rundir import RunDir
from reach.vision.domains import ReadingsRenderer, check_domain

JPEG_QUALITY = 75


@dataclass(frozen=True)
class RecordConfig:
    """Write a rerun recording of a trained run's greedy episodes in one domain."""

    run: tyro.conf.Positional[Path]
    """Run directory written by reach train."""
    out: Path
    """Recording to write (.rrd)."""
    domain: str = "sim"
    """Domain to record in (names, appearance files, readings:WORLD[:NOISE])."""
    episodes: int = 5
    """Episodes to record."""
    seed: int = 0
    """Seed of the episode seeds (the same seeds reach eval uses for this seed)."""
    checkpoint: Path | None = None
    """Checkpoint file (default: RUN/checkpoints/latest.pt)."""
    episode_seeds: tuple[int, ...] = ()
    """Record exactly these episode seeds instead (e.g. the worst ones of an eval JSON)."""
    policy: str | None = None
    """Which of the run's policies (as ``reach eval --policy``; default: the run's own)."""
    connect: str | None = None
    """Also stream the episodes live to a running rerun viewer: its gRPC URL
    (rerun+http://HOST:PORT/proxy) or a port on this machine."""
    progress: bool = True
    """Show a progress bar."""
    quiet: bool = False
    """Print nothing but errors: no progress, no summary (files are written as usual)."""


def blueprint(readings: bool) -> rrb.Blueprint:
    """Images on the left, 3D arm in the middle, time series on the right."""
    images = [rrb.Spatial2DView(origin="agent/input", name="agent input")]
    if readings:
        images.append(rrb.Spatial2DView(origin="world/camera", name="world camera"))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*images),
            rrb.Spatial3DView(origin="scene", name="arm and target"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="metrics/distance", name="distance to target"),
                rrb.TimeSeriesView(origin="metrics/reward", name="reward"),
                rrb.TimeSeriesView(origin="state/joint_angles", name="joint angles"),
            ),
        ),
        collapse_panels=True,
    )


def _log_step(
    rec: rr.RecordingStream, env: Any, obs: np.ndarray, info: dict[str, Any], extra: dict[str, Any]
) -> None:
    if obs.ndim == 3:  # the newest frame of a stack
        rec.log("agent/input", rr.Image(obs[..., -3:]).compress(jpeg_quality=JPEG_QUALITY))
    renderer = getattr(env.unwrapped, "_renderer", None)
    if isinstance(renderer, ReadingsRenderer):
        rec.log("world/camera", rr.Image(renderer.world_image()).compress(jpeg_quality=JPEG_QUALITY))
    angles = np.asarray(info["joint_angles"], dtype=float)
    for i, a in enumerate(angles):
        rec.log(f"state/joint_angles/joint{i + 1}", rr.Scalars(float(a)))
    rec.log("metrics/distance", rr.Scalars(float(info["distance"])))
    rec.log("metrics/success", rr.Scalars(float(info["success"])))
    for key, value in extra.items():
        rec.log(key, rr.Scalars(float(value)))
    physics = getattr(env.unwrapped, "physics", None)
    if physics is not None and hasattr(physics, "joint_xy"):
        pts = physics.joint_xy()
        z = float(physics.data.site_xpos[physics._fingertip, 2])
        rec.log("scene/arm", rr.LineStrips3D([np.column_stack([pts, np.full(len(pts), z)])], radii=0.03))
    tx, ty = np.asarray(info["target"], dtype=float)
    fx, fy = np.asarray(info["fingertip"], dtype=float)
    rec.log("scene/target", rr.Points3D([[tx, ty, 0.0]], radii=0.07, colors=[[230, 31, 26]]))
    rec.log("scene/fingertip", rr.Points3D([[fx, fy, 0.06]], radii=0.03, colors=[[242, 191, 26]]))


def record_run(cfg: RecordConfig) -> Path:
    """Run the episodes and write the recording atomically."""
    from reach.sim import make_env

    if cfg.episodes < 1 and not cfg.episode_seeds:
        raise ValueError("episodes must be at least 1")
    if cfg.out.suffix != ".rrd":
        raise ValueError(f"out: expected a .rrd path, got {cfg.out}")
    check_domain(cfg.domain)
    url = viewer_url(cfg.connect)
    checkpoint = cfg.checkpoint or RunDir(cfg.run).latest
    config, _ = load_run(cfg.run, checkpoint)
    seeds = list(cfg.episode_seeds) or episode_seeds(cfg.seed, cfg.episodes)
    env = make_env(config["task"], **env_kwargs_from(config, cfg.domain))
    act = policy_for(str(cfg.run), str(checkpoint), config, env, cfg.policy)
    readings = cfg.domain.startswith("readings:")
    with recording(cfg.out, "reach-record", url) as rec:
        rec.send_blueprint(blueprint(readings))
        bar = progress_bar(seeds, desc="record", unit="ep", disable=not cfg.progress)
        for episode, seed in enumerate(bar):

            def log(
                _: int, step: int, obs: Any, info: dict[str, Any], action: Any, reward: float | None
            ) -> None:
                rec.set_time("episode", sequence=episode)  # noqa: B023  (called within this episode)
                rec.set_time("step", sequence=step)
                extra: dict[str, Any] = {}
                if step == 0:
                    text = f"episode {episode}: seed {seed}, domain {cfg.domain}"  # noqa: B023
                    rec.log("episode/seed", rr.TextDocument(text))
                else:
                    actions = np.atleast_1d(action)
                    extra = {
                        "metrics/reward": reward,
                        **{f"state/action/{i}": a for i, a in enumerate(actions)},
                    }
                _log_step(rec, env, obs, info, extra)

            rollout(env, act, [seed], on_step=log)
    env.close()
    print(f"wrote {cfg.out} ({len(seeds)} episodes)")
    return cfg.out
