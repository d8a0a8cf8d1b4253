"""``reach compare A.json B.json``: two runs on the same episodes, paired episode by episode.

``reach eval`` pairs the domains of one run. Two runs (two seeds, two training domains, an
ablation and its base) evaluated with the same ``--seed`` and ``--episodes`` met the same
initial poses and targets, so their difference on a domain is paired too, and much tighter
than two independent intervals: per domain, A minus B in success and in final distance,
each with the seeded bootstrap interval ``reach eval`` uses for its own pairs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tyro

from reach.eval.report import read_eval
from reach.eval.stats import paired_records
from reach.io import atomic_write_json


@dataclass(frozen=True)
class CompareConfig:
    """Pair two eval JSONs of the same episodes: run A minus run B per domain, with intervals."""

    a: tyro.conf.Positional[Path]
    """Eval JSON of run A (reach eval --out)."""
    b: tyro.conf.Positional[Path]
    """Eval JSON of run B, evaluated with the same --seed and --episodes."""
    domains: str = ""
    """Comma-separated domains to pair (default: every domain both files hold)."""
    out: Path | None = None
    """Also write the differences as JSON here."""


def compare(a: dict[str, Any], b: dict[str, Any], domains: list[str] | None = None) -> dict[str, Any]:
    """Per domain, A minus B over the shared episodes (refused unless the episode seeds agree)."""
    shared = [d for d in a["domains"] if d in b["domains"]]
    if domains is None:
        domains = shared
        if not domains:
            raise ValueError("the two eval JSONs have no domain in common")
    for d in domains:
        for label, data in (("A", a), ("B", b)):
            if d not in data["domains"]:
                raise ValueError(f"domain {d!r} is not in {label} (it has {', '.join(data['domains'])})")
    out: dict[str, Any] = {}
    for d in domains:
        ra, rb = a["domains"][d]["per_episode"], b["domains"][d]["per_episode"]
        if [r["episode_seed"] for r in ra] != [r["episode_seed"] for r in rb]:
            raise ValueError(
                f"domain {d!r}: A and B were evaluated on different episodes (seed {a['seed']} x "
                f"{len(ra)} against seed {b['seed']} x {len(rb)}); run reach eval on both with the "
                "same --seed and --episodes"
            )
        out[d] = {
            "a": a["domains"][d]["success_rate"],
            "b": b["domains"][d]["success_rate"],
            **paired_records(ra, rb, int(a["seed"])),
        }
    return out


def run(cfg: CompareConfig) -> dict[str, Any]:
    """The command: print each domain's difference, and write the JSON with ``--out``."""
    if cfg.out is not None and cfg.out.suffix != ".json":
        raise ValueError(f"out: expected a .json path, got {cfg.out}")
    if cfg.out is not None and cfg.out.resolve() in (cfg.a.resolve(), cfg.b.resolve()):
        raise ValueError(f"out: {cfg.out} is one of the inputs; give another path")
    a, b = read_eval(cfg.a), read_eval(cfg.b)
    names = [d.strip() for d in cfg.domains.split(",") if d.strip()] or None
    if names is not None and len(set(names)) != len(names):
        raise ValueError(f"domains: each domain once, got {', '.join(names)}")
    diffs = compare(a, b, names)
    print(f"A: {cfg.a} ({a['run']})\nB: {cfg.b} ({b['run']})")
    width = max(24, *map(len, diffs))
    for d, e in diffs.items():
        s, f = e["success_rate"], e["final_distance"]
        print(
            f"  {d:<{width}} success {e['a']:6.1%} - {e['b']:6.1%} = {s['mean']:+.1%} "
            f"[{s['ci95'][0]:+.1%}, {s['ci95'][1]:+.1%}]  final distance {f['mean']:+.3f} m "
            f"[{f['ci95'][0]:+.3f}, {f['ci95'][1]:+.3f}]"
        )
    result = {"a": str(cfg.a), "b": str(cfg.b), "run_a": a["run"], "run_b": b["run"], "domains": diffs}
    if cfg.out is not None:
        atomic_write_json(cfg.out, result)
        print(f"wrote {cfg.out}")
    return result
