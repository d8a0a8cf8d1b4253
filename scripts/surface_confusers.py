"""Whether the failed episodes of ``scripts/target_estimates.py`` are the rooms whose table or
background is patterned in the target's colour (figures in BENCHMARKS.md).

    python scripts/surface_confusers.py docs/results/transfer2/target_estimates_A.json [B.json ...] \\
        --json-out docs/results/transfer2/surface_confusers.json

For each episode the JSONs record (its seed, whether it succeeded, its failure kind), the
room is drawn again in the JSON's domain (a reset only; no policy runs) and the colours of
its table's and background's textures are compared with the target's albedo in CIELAB
(:func:`reach.vision.rule.delta_e`). An episode is a *confuser room* when one of those
colours lies within the rule's arm and distractor distance
(:data:`reach.vision.rule.MIN_TARGET_DELTA_E`) of the target: a surface that shows the
target's colour over an area the rule does not bound. Photograph textures are recoloured
by their two colours too, so they count the same way. It prints success and failure
kinds in confuser rooms and in the others, and records for every episode the nearest
surface colour and the nearest object (a distractor or an arm part) to the target's, and
the target's contrast in the first frame in noise deviations (the rule's point 3).
"""

from __future__ import annotations

import argparse
import json
import os
from collections import Counter
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("estimates", type=Path, nargs="+", help="JSONs of scripts/target_estimates.py")
    parser.add_argument("--json-out", type=Path)
    args = parser.parse_args()

    import numpy as np

    import reach  # noqa: F401  (GL backend, env registration)
    from reach.io import atomic_write_json
    from reach.runs.config import env_kwargs_from
    from reach.runs.rundir import RunDir
    from reach.sim import make_env
    from reach.vision.rule import ARM_PARTS, MIN_TARGET_DELTA_E, delta_e

    rows = []
    for path in args.estimates:
        data = json.loads(path.read_text())
        config = RunDir(Path(data["run"])).read_config()
        env = make_env(config["task"], **env_kwargs_from(config, data["domain"]))
        for episode in data["episodes"]:
            env.reset(seed=int(episode["episode_seed"]))
            sampled = env.unwrapped._renderer.sampled
            target = np.asarray(sampled.colors["target"], dtype=np.float64)
            surfaces = {
                f"{slot.split('_')[0]}{i}": (kind, np.asarray(colours[i - 1], dtype=np.float64))
                for slot, (kind, *colours, _) in sampled.textures.items()
                for i in (1, 2)
                if kind != "solid" or i == 1  # a solid texture shows its first colour only
            }
            distances = {k: float(delta_e(target, colour)) for k, (_, colour) in surfaces.items()}
            nearest = min(distances, key=distances.get)
            distance = distances[nearest]
            things = [
                (shape, float(delta_e(target, np.asarray(c)))) for shape, _, _, c in sampled.distractors
            ]
            things += [(part, float(delta_e(target, np.asarray(sampled.colors[part])))) for part in ARM_PARTS]
            thing, thing_distance = min(things, key=lambda t: t[1])
            contrast = env.unwrapped._renderer.probe(sampled)  # the rule's point 3, first frame
            rows.append(
                {
                    "file": str(path),
                    "episode_seed": int(episode["episode_seed"]),
                    "kind": episode["kind"],
                    "nearest_surface": nearest,
                    "nearest_texture": surfaces[nearest][0],
                    "delta_e": distance,
                    "confuser": distance < MIN_TARGET_DELTA_E,
                    "nearest_object": thing,
                    "object_delta_e": thing_distance,
                    "contrast_sigmas": contrast.contrast / contrast.noise,
                }
            )
        env.close()
    summary = {}
    for confuser in (True, False):
        group = [r for r in rows if r["confuser"] is confuser]
        kinds = Counter(r["kind"] for r in group)
        name = "confuser rooms" if confuser else "other rooms"
        summary[name] = {"episodes": len(group), **dict(kinds)}
        rate = kinds["success"] / len(group) if group else float("nan")
        counts = ", ".join(f"{k} {n}" for k, n in kinds.most_common())
        print(f"{name}: {len(group)} episodes, success {rate:.1%}; {counts}")
    for r in rows:
        if r["confuser"] and r["kind"] != "success":
            print(
                f"  {r['episode_seed']}: {r['kind']}, {r['nearest_surface']} ({r['nearest_texture']}) "
                f"delta E {r['delta_e']:.1f}"
            )
    if args.json_out:
        atomic_write_json(
            args.json_out, {"threshold": MIN_TARGET_DELTA_E, "summary": summary, "episodes": rows}
        )


if __name__ == "__main__":
    main()
