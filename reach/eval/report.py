"""``reach report``: report.md, a self-contained report.html and PNG figures from run
directories and eval JSON files.

Sections: the transfer matrix (rows: training domain and agent; columns: evaluation
domain; cells: success rate and 95% interval) as a heatmap and a table; learning curves
from metrics.jsonl; final-distance distributions per domain; a row of example frames per
evaluation domain; the worst episodes with the command that records them.
"""

from __future__ import annotations

import base64
import copy
import html
import io
import json
import re
import stat
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tyro

from reach.eval.stats import mean_interval
from reach.io import atomic_write_bytes, atomic_write_text
from reach.pretrained import resolve, shipped_name
from reach.runs.rundir import RunDir
from reach.vision.domains import ROOM_GROUPS

WORST = 3


@dataclass(frozen=True)
class ReportConfig:
    """Write a report (markdown, self-contained HTML, PNG figures) from runs and eval JSONs."""

    inputs: tyro.conf.Positional[tuple[Path, ...]]
    """Run directories, eval JSON files and/or sweep folders (reach sweep --out)."""
    out: Path
    """Folder for report.md, report.html and the figures."""


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileNotFoundError(f"input not found: {path}") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not valid JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise ValueError(f"{path} is not a JSON object")
    return data


def read_eval(path: Path) -> dict[str, Any]:
    """An eval JSON (reach eval --out), refused by name if it is missing or malformed."""
    data = _read_json(path)
    _check_eval(path, data)
    return data


def _check_eval(path: Path, data: dict[str, Any]) -> None:
    missing = {"run", "checkpoint", "seed", "episodes", "domains"} - set(data)
    if missing:
        raise ValueError(f"{path} is not an eval JSON: missing {', '.join(sorted(missing))}")
    for name, entry in data["domains"].items():
        need = {"success_rate", "ci95", "final_distance_mean", "steps_mean", "per_episode"} - set(entry)
        if need:
            raise ValueError(f"{path}: domain {name!r} lacks {', '.join(sorted(need))}")


def _run_config(run: Path) -> dict[str, Any] | None:
    """The run's migrated config.json, or None when the folder holds none.

    One report asks for the same run's config from several tables; the cache key includes
    the file's inode, modification time and size, so a config.json rewritten in place or
    replaced atomically (a new inode) is read afresh.
    """
    path = RunDir(run).config
    try:
        info = path.stat()
    except (FileNotFoundError, NotADirectoryError):
        return None
    if not stat.S_ISREG(info.st_mode):
        return None
    key = (str(path.absolute()), info.st_ino, info.st_mtime_ns, info.st_size)
    if key not in _CONFIGS:
        if len(_CONFIGS) >= 256:
            _CONFIGS.clear()
        _CONFIGS[key] = RunDir(run).read_config()
    return copy.deepcopy(_CONFIGS[key])


_CONFIGS: dict[tuple[str, int, int, int], dict[str, Any]] = {}


def run_folder(data: dict[str, Any]) -> Path:
    """The run directory an eval JSON names; a ``pretrained:NAME`` that this install does not
    ship names no folder here (its config and curve are then left out)."""
    try:
        return resolve(data["run"])
    except ValueError:
        return Path(data["run"])


def _eval_config(data: dict[str, Any]) -> dict[str, Any]:
    """The config of the run an eval JSON names; empty when that run is not here."""
    return _run_config(run_folder(data)) or {}


SEED_FREE = (
    "out",
    "seed",
    "resume",
    "exact_resume",
    "progress",
    "quiet",
    "connect",
    "device",
    "keep_checkpoints",
    "checkpoint_every",
    "recipe",
    "schema_version",
)
"""Config fields two runs may differ in and still be seeds of one policy: the seed, and what
only says where and how a run is written and shown."""


def policy_key(config: dict[str, Any], agent: str) -> tuple[str, str, str, str]:
    """What pools runs as seeds of one policy: ``(agent, task, training domain, settings)``,
    the settings every config field but :data:`SEED_FREE` (a 10,000-step smoke run and a
    shipped 560,000-step one are two policies, not two seeds)."""
    settings = json.dumps(
        {k: v for k, v in config.items() if k not in SEED_FREE}, sort_keys=True, default=str
    )
    return agent, str(config.get("task", "?")), str(config.get("domain", "?")), settings


def policy_names(keys: list[tuple[str, str, str, str]]) -> dict[tuple[str, str, str, str], str]:
    """Each key's agent as the report names it: with the run's steps where two keys of the
    same agent, task and domain differ in settings."""
    seen: dict[tuple[str, str, str], set[str]] = {}
    for key in keys:
        seen.setdefault(key[:3], set()).add(key[3])
    names: dict[tuple[str, str, str, str], str] = {}
    used: Counter[tuple[str, str, str]] = Counter()
    for key in keys:
        steps = json.loads(key[3]).get("steps")
        many = len(seen[key[:3]]) > 1 and steps is not None
        name = f"{key[0]}, {steps:,} steps" if many else key[0]
        used[name, key[1], key[2]] += 1
        count = used[name, key[1], key[2]]
        names[key] = f"{name} [{count}]" if count > 1 else name  # other settings, same steps
    return names


def _shipped_label(agent: str, run: Path | str) -> str:
    shipped = shipped_name(run)
    return f"shipped {shipped} ({agent})" if shipped else agent


def _metrics(run: Path) -> list[dict[str, Any]]:
    return RunDir(run).read_metrics()


def collect(inputs: tuple[Path, ...]) -> tuple[list[tuple[Path, dict]], list[tuple[Path, dict]]]:
    """Split inputs into (run dir, config) and (eval JSON path, data), validating each."""
    if not inputs:
        raise ValueError("give at least one run directory or eval JSON")
    runs, evals = [], []
    for path in inputs:
        if path.is_dir() and (path / "sweep.json").is_file():
            found = sorted(path.glob("*/eval.json"))
            if not found:
                raise ValueError(f"sweep folder {path} holds no finished trial (no */eval.json)")
            for eval_path in found:
                evals.append((eval_path, read_eval(eval_path)))
        elif path.is_dir():
            config = _run_config(path)
            if config is None:
                raise ValueError(f"{path} is not a run directory (no config.json)")
            runs.append((path, config))
        elif path.suffix.lower() == ".json":
            evals.append((path, read_eval(path)))
        else:
            raise FileNotFoundError(f"input not found or not a run directory / .json file: {path}")
    for _, data in evals:  # an eval's run contributes its learning curve too
        run = run_folder(data)
        if run.is_dir() and all(run.resolve() != r.resolve() for r, _ in runs):
            config = _run_config(run)
            if config is not None:
                runs.append((run, config))
    return runs, evals


def seed_groups(evals: list[tuple[Path, dict]]) -> dict[tuple[str, str, str], dict[str, dict[int, float]]]:
    """Success rates by (agent, task, training domain), then evaluation domain, then seed;
    runs are seeds of one policy only when :func:`policy_key` says so."""
    pooled: dict[tuple[str, str, str, str], dict[str, dict[int, float]]] = {}
    for _, data in evals:
        config = _eval_config(data)
        key = policy_key(config, _shipped_label(_agent_label(config, data), data["run"]))
        seed = int(config.get("seed", -1))
        for domain, entry in data["domains"].items():
            pooled.setdefault(key, {}).setdefault(domain, {})[seed] = entry["success_rate"]
    names = policy_names(list(pooled))
    return {(names[key], key[1], key[2]): by_domain for key, by_domain in pooled.items()}


def across_seeds(rates: list[float]) -> dict[str, Any]:
    """Mean over seeds with a 95% Student-t interval across seeds, and the interquartile
    mean (rliable's IQM: scipy's 25% trimmed mean) from 4 seeds on."""
    from scipy import stats

    x = np.asarray(rates, dtype=np.float64)
    out: dict[str, Any] = {"n": int(x.size), "mean": float(x.mean()), "ci95": None, "iqm": None}
    if x.size >= 2:
        lo, hi = mean_interval(x)
        out["ci95"] = [max(0.0, lo), min(1.0, hi)]
    if x.size >= 4:
        out["iqm"] = float(stats.trim_mean(x, 0.25))
    return out


def _seed_table(evals: list[tuple[Path, dict]]) -> list[str]:
    groups = seed_groups(evals)
    if not any(len(seeds) > 1 for by_domain in groups.values() for seeds in by_domain.values()):
        return []
    columns: list[str] = []
    for by_domain in groups.values():
        columns += [d for d in by_domain if d not in columns]
    lines = [
        "## Transfer matrix across seeds",
        "",
        "Mean greedy success over training seeds with its 95% interval across seeds (Student t); "
        "IQM: interquartile mean over seeds (from 4 seeds).",
        "",
        "| agent | task | trained on | " + " | ".join(columns) + " |",
        "|---|---|---|" + "---|" * len(columns),
    ]
    for (agent, task, domain), by_domain in groups.items():
        cells = []
        for col in columns:
            seeds = by_domain.get(col)
            if not seeds:
                cells.append("-")
                continue
            agg = across_seeds(list(seeds.values()))
            cell = f"{agg['mean']:.0%}"
            if agg["ci95"]:
                cell += f" [{agg['ci95'][0]:.0%}, {agg['ci95'][1]:.0%}]"
            if agg["iqm"] is not None:
                cell += f" IQM {agg['iqm']:.0%}"
            cells.append(cell + f" (n={agg['n']})")
        lines.append(f"| {agent} | {task} | {domain} | " + " | ".join(cells) + " |")
    lines += ["", "Per seed below.", ""]
    return lines


def _agent_label(config: dict[str, Any], data: dict[str, Any]) -> str:
    """The agent, with the policy scored when the run has several (``transfer/modular``)."""
    agent = str(config.get("agent", "?"))
    policy = data.get("policy")
    return f"{agent}/{policy}" if policy and policy != "greedy" else agent


def _row_label(data: dict[str, Any]) -> str:
    config = _eval_config(data)
    # an eval JSON may predate checkpoint_step
    step = f", step {data['checkpoint_step']:,}" if "checkpoint_step" in data else ""
    agent = _agent_label(config, data)
    label = f"{agent} on {config.get('domain', '?')} (seed {config.get('seed', '?')}{step})"
    shipped = shipped_name(data["run"])
    return f"shipped {shipped}: {label}" if shipped else label


def _table_section(title: str, note: str, heads: list[str], columns: list[str]) -> list[str]:
    """A section's heading, its one-paragraph note and a table's header: ``heads`` left
    aligned, one right-aligned column per evaluation domain."""
    return [
        f"## {title}",
        "",
        note,
        "",
        "| " + " | ".join(heads) + " | " + " | ".join(f"`{c}`" for c in columns) + " |",
        "|" + "---|" * len(heads) + "---:|" * len(columns),
    ]


def perception_table(evals: list[tuple[Path, dict]]) -> list[str]:
    """Markdown: each policy's perception error per evaluation domain (fingertip and target,
    centimetres and pixels of the observation), for the evals that measured one."""
    measured = [(p, d) for p, d in evals if any("perception" in e for e in d["domains"].values())]
    if not measured:
        return []
    columns: list[str] = []
    for _, data in measured:
        columns += [d for d, e in data["domains"].items() if "perception" in e and d not in columns]
    lines = _table_section(
        "Perception error",
        "Mean error of the state estimate along the evaluation episodes: fingertip / target, in "
        "centimetres and in pixels of the observation.",
        ["policy"],
        columns,
    )
    for _, data in measured:
        cells = []
        for col in columns:
            e = data["domains"].get(col, {}).get("perception")
            cells.append(
                ""
                if e is None
                else f"{100 * e['fingertip_m']:.1f} / {100 * e['target_m']:.1f} cm, "
                f"{e['fingertip_px']:.2f} / {e['target_px']:.2f} px"
            )
        lines.append(f"| {_row_label(data)} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _difference(data: dict[str, Any], a: str, b: str) -> tuple[float, list[float], int] | None:
    """Success of ``a`` minus that of ``b`` on the same episodes (the eval's paired entry,
    turned round when it was written as ``b - a``): mean, 95% interval, episodes."""
    paired = data.get("paired", {})
    if f"{a} - {b}" in paired:
        d = paired[f"{a} - {b}"]["success_rate"]
        return d["mean"], list(d["ci95"]), int(paired[f"{a} - {b}"].get("n", data["episodes"]))
    if f"{b} - {a}" in paired:
        d = paired[f"{b} - {a}"]["success_rate"]
        lo, hi = d["ci95"]
        # + 0.0: a difference of zero turned round reads 0.0, not -0.0
        return -d["mean"] + 0.0, [-hi + 0.0, -lo + 0.0], int(paired[f"{b} - {a}"].get("n", data["episodes"]))
    return None


def _pct(mean: float, ci: list[float] | None, signed: bool = False) -> str:
    f = "+.1%" if signed else ".0%"
    return f"{mean:{f}}" + (f" [{ci[0]:{f}}, {ci[1]:{f}}]" if ci else "")


def findings(evals: list[tuple[Path, dict]]) -> list[str]:
    """The summary: per trained policy (its seeds pooled), the in-domain success, the paired
    change to each other evaluation domain (a fixed-room group's rooms as one mean over
    them), and what readings of the joints recover."""
    pooled: dict[tuple[str, str, str, str], list[dict[str, Any]]] = {}
    for _, data in evals:
        config = _eval_config(data)
        key = policy_key(config, _shipped_label(_agent_label(config, data), data["run"]))
        pooled.setdefault(key, []).append(data)
    names = policy_names(list(pooled))
    groups = {(names[key], key[1], key[2]): datas for key, datas in pooled.items()}
    lines = []
    if any(agent.startswith("shipped ") for agent, _, _ in groups):
        lines += [
            "Policies marked *shipped* come with reach, trained by their recipe (`reach pretrained` "
            "names the command and the success recorded when it was shipped); every other row is "
            "a run given to this report.",
            "",
        ]
    for (agent, task, trained), datas in groups.items():
        who = f"{agent} trained on `{trained}` ({task}, {len(datas)} seed{'s' if len(datas) > 1 else ''})"
        lines += _own_line(who, trained, datas)
        domains = list(dict.fromkeys(dom for d in datas for dom in d["domains"]))
        grouped = {dom for members in ROOM_GROUPS.values() for dom in members}
        for dom in domains:
            if dom == trained or dom in grouped:
                continue
            lines += (
                _change_line(dom, trained, domains, datas)
                if trained in domains
                else _success_line(dom, datas)
            )
        lines += _group_lines(datas)
    return ["## Summary", "", *lines, ""] if lines else []


def _own_line(who: str, trained: str, datas: list[dict[str, Any]]) -> list[str]:
    """The in-domain success of one policy's seeds (or that it was not scored there)."""
    own = [d["domains"][trained]["success_rate"] for d in datas if trained in d["domains"]]
    if not own:
        return [f"- {who}: not scored in its own domain here."]
    if len(own) > 1:
        agg = across_seeds(own)
        return [f"- {who}: in-domain success {_pct(agg['mean'], agg['ci95'])} across seeds."]
    entry = next(d for d in datas if trained in d["domains"])["domains"][trained]
    return [f"- {who}: in-domain success {_pct(entry['success_rate'], entry['ci95'])}."]


def _change_line(dom: str, trained: str, domains: list[str], datas: list[dict[str, Any]]) -> list[str]:
    """The paired change from the policy's own domain (or, for ``readings:X``, from ``X``) to
    ``dom``, over episodes for one seed, across seeds for several."""
    base = dom.split(":", 1)[1].split(":")[0] if dom.startswith("readings:") else None
    against = base if base in domains else trained
    diffs = [x for x in (_difference(d, dom, against) for d in datas) if x is not None]
    if not diffs:
        return []
    if len(diffs) > 1:
        values = np.array([x[0] for x in diffs])
        mean, ci = float(values.mean()), list(mean_interval(values))
        how = f"mean over {len(diffs)} seeds, interval across seeds"
    else:
        mean, ci, n = diffs[0]
        how = f"paired over {n} episodes"
    what = "readings recovery on" if against == base else "change to"
    return [f"  - {what} `{dom}` against `{against}`: {_pct(mean, ci, True)} ({how})."]


def _success_line(dom: str, datas: list[dict[str, Any]]) -> list[str]:
    """The success on ``dom`` of a policy not scored in its own domain (nothing to pair it
    with): with its interval over episodes for one seed, across seeds for several."""
    rates = [d["domains"][dom]["success_rate"] for d in datas if dom in d["domains"]]
    if len(rates) > 1:
        agg = across_seeds(rates)
        return [f"  - success on `{dom}`: {_pct(agg['mean'], agg['ci95'])} (interval across seeds)."]
    entry = next(d for d in datas if dom in d["domains"])["domains"][dom]
    return [f"  - success on `{dom}`: {_pct(entry['success_rate'], entry['ci95'])}."]


def _group_lines(datas: list[dict[str, Any]]) -> list[str]:
    """Each fixed-room group's mean success over its rooms (the eval JSON's ``groups``):
    with its interval across rooms for one seed, across seeds for several."""
    lines = []
    for name in ROOM_GROUPS:
        entries = [d["groups"][name] for d in datas if name in d.get("groups", {})]
        if not entries:
            continue
        rooms = entries[0]["rooms"]
        if len(entries) > 1:
            agg = across_seeds([e["success_mean"] for e in entries])
            mean, ci, how = agg["mean"], agg["ci95"], "interval across seeds"
        else:
            mean, ci, how = entries[0]["success_mean"], entries[0]["ci95"], "interval across rooms"
        lines.append(
            f"  - success over the {rooms} `{name}` rooms (mean of rooms): {_pct(mean, ci)} ({how})."
        )
    return lines


def paired_table(evals: list[tuple[Path, dict]]) -> list[str]:
    """Markdown: each evaluated policy against its own training domain, one row each, the
    paired success difference (other domain minus training domain) in each column."""
    rows, columns = [], []
    for path, data in evals:
        trained = str(_eval_config(data).get("domain", "?"))
        cells = {}
        for dom in data["domains"]:
            diff = None if dom == trained else _difference(data, dom, trained)
            if diff is not None:
                cells[dom] = _pct(diff[0], diff[1], True)
                columns += [dom] if dom not in columns else []
        if cells:
            where = f"{path.parent.name}/{path.name}" if path.parent.name else path.name
            rows.append((f"{_row_label(data)} ({where})", trained, cells))
    if not rows:
        return []
    lines = _table_section(
        "Paired differences against the training domain",
        "Success in each domain minus success in the policy's training domain, on the same "
        "episode seeds, with its 95% paired bootstrap interval.",
        ["policy", "trained on"],
        columns,
    )
    for label, trained, cells in rows:
        lines.append(f"| {label} | `{trained}` | " + " | ".join(cells.get(c, "-") for c in columns) + " |")
    return [*lines, ""]


def _png(fig: Any) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def _columns(data: dict[str, Any]) -> dict[str, tuple[float, list[float]]]:
    """An eval's columns: each domain's success and interval, with a group of rooms (the
    unseen test rooms, the validation rooms) as one column, its mean over rooms and the
    interval across rooms."""
    members = [ROOM_GROUPS[name] for name in data.get("groups", {}) if name in ROOM_GROUPS]
    grouped = {d for d in data["domains"] if any(d in m for m in members)}
    out = {d: (e["success_rate"], e["ci95"]) for d, e in data["domains"].items() if d not in grouped}
    for name, group in data.get("groups", {}).items():
        out[f"{name} ({group['rooms']} rooms)"] = (group["success_mean"], group["ci95"])
    return out


def _matrix(evals: list[tuple[Path, dict]]) -> tuple[list[str], list[str], np.ndarray, list[list[str]]]:
    columns: list[str] = []
    per_eval = [_columns(data) for _, data in evals]
    for cols in per_eval:
        columns += [d for d in cols if d not in columns]
    rows = [_row_label(data) for _, data in evals]
    values = np.full((len(rows), len(columns)), np.nan)
    cells = [["" for _ in columns] for _ in rows]
    for i, cols in enumerate(per_eval):
        for j, col in enumerate(columns):
            if col in cols:
                rate, (lo, hi) = cols[col]
                values[i, j] = rate
                cells[i][j] = f"{rate:.0%} [{lo:.0%}, {hi:.0%}]"
    return rows, columns, values, cells


def figures(runs: list[tuple[Path, dict]], evals: list[tuple[Path, dict]]) -> dict[str, bytes]:
    """The report's PNG figures by file name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out: dict[str, bytes] = {}
    if evals:
        out["transfer_matrix.png"] = _png(_matrix_figure(plt, evals))
        out["final_distance.png"] = _png(_distance_figure(plt, evals))
        out["success.png"] = _png(_success_figure(plt, evals))
    if runs:
        out["learning_curves.png"] = _png(_curves_figure(plt, runs))
    if evals:
        frames = _frames_png(evals)
        if frames is not None:
            out["frames.png"] = frames
    return out


def _matrix_figure(plt: Any, evals: list[tuple[Path, dict]]) -> Any:
    rows, columns, values, cells = _matrix(evals)
    fig, ax = plt.subplots(figsize=(1.8 + 1.9 * len(columns), 1.0 + 0.6 * len(rows)))
    ax.imshow(np.nan_to_num(values, nan=0.0), vmin=0, vmax=1, cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(columns)), columns, rotation=20, ha="right")
    ax.set_yticks(range(len(rows)), rows)
    for i in range(len(rows)):
        for j in range(len(columns)):
            ax.text(j, i, cells[i][j] or "-", ha="center", va="center", color="w", fontsize=8)
    ax.set_title("transfer matrix: greedy success rate [95% CI]")
    return fig


def _distance_figure(plt: Any, evals: list[tuple[Path, dict]]) -> Any:
    fig, ax = plt.subplots(figsize=(7, 3.5))
    labels, data = [], []
    for _, ev in evals:
        for name, entry in ev["domains"].items():
            labels.append(f"{_row_label(ev).split(' (')[0]}\n-> {name}")
            data.append([r["final_distance"] for r in entry["per_episode"]])
    ax.boxplot(data)
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=7, rotation=20)
    ax.set_ylabel("final distance (m)")
    ax.set_title("final distance to the target per evaluation domain")
    return fig


def _success_figure(plt: Any, evals: list[tuple[Path, dict]]) -> Any:
    rows, columns, values, _ = _matrix(evals)
    intervals = [_columns(data) for _, data in evals]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.2 * len(columns) * max(1, len(rows)) ** 0.5), 3.5))
    width = 0.8 / len(rows)
    for i, row in enumerate(rows):
        xs = np.arange(len(columns)) + (i - (len(rows) - 1) / 2) * width
        heights = np.nan_to_num(values[i], nan=0.0)
        cis = [intervals[i].get(c, (0.0, [0.0, 0.0]))[1] for c in columns]
        bounds = np.array(cis, dtype=float).reshape(-1, 2)
        err = np.stack([heights - bounds[:, 0], bounds[:, 1] - heights])
        ax.bar(xs, heights, width, yerr=np.clip(err, 0, None), capsize=3, label=row)
    ax.set_xticks(range(len(columns)), columns, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("greedy success")
    ax.set_ylim(0, 1.05)
    ax.set_title("success per evaluation domain, with 95% intervals")
    ax.legend(fontsize=7)
    return fig


def _curves_figure(plt: Any, runs: list[tuple[Path, dict]]) -> Any:
    """In-training greedy success of each policy's runs: one line for one seed, the mean
    and the range over seeds for several."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    by_key: dict[tuple[str, str, str, str], list[tuple[np.ndarray, np.ndarray]]] = {}
    for run, config in runs:
        points = [(r["step"], r["eval/success_rate"]) for r in _metrics(run) if "eval/success_rate" in r]
        if points:
            key = policy_key(config, _shipped_label(str(config.get("agent")), run))
            x, y = (np.array(v, dtype=float) for v in zip(*points, strict=True))
            by_key.setdefault(key, []).append((x, y))
    names = policy_names(list(by_key))
    for key, seeds in by_key.items():
        label = f"{names[key]} on {key[2]} ({key[1]})"
        if len(seeds) == 1:
            ax.plot(*seeds[0], marker="o", label=f"{label}, 1 seed")
            continue
        steps = np.unique(np.concatenate([x for x, _ in seeds]))
        ys = np.array([np.interp(steps, x, y, right=np.nan) for x, y in seeds])
        (line,) = ax.plot(steps, np.nanmean(ys, axis=0), label=f"{label}, mean of {len(seeds)} seeds")
        ax.fill_between(
            steps, np.nanmin(ys, axis=0), np.nanmax(ys, axis=0), alpha=0.25, color=line.get_color()
        )
    ax.set_xlabel("env steps")
    ax.set_ylabel("greedy success (held-out seeds)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title("learning curves")
    if ax.lines:
        ax.legend(fontsize=7)
    return fig


def _frames_png(evals: list[tuple[Path, dict]]) -> bytes | None:
    """A grid of observations of every evaluated domain, as PNG bytes."""
    import cv2

    from reach.vision.frames import FramesConfig, observation_grid

    task = _eval_config(evals[0][1]).get("task", "reach-3dof")
    domains = ",".join(dict.fromkeys(d for _, ev in evals for d in ev["domains"]))
    seed = int(evals[0][1]["seed"])
    grid = observation_grid(
        FramesConfig(out=Path("unused.png"), task=task, domains=domains, episodes=4, seed=seed)
    )
    ok, buf = cv2.imencode(".png", cv2.cvtColor(grid, cv2.COLOR_RGB2BGR))
    return buf.tobytes() if ok else None


def worst_episodes(evals: list[tuple[Path, dict]]) -> list[dict[str, Any]]:
    """Per eval and domain, the failed episodes that ended furthest from the target."""
    out = []
    for _, ev in evals:
        run = shipped_name(ev["run"]) or ev["run"]  # the name a user can type
        for name, entry in ev["domains"].items():
            failed = sorted(
                (r for r in entry["per_episode"] if not r["success"]), key=lambda r: -r["final_distance"]
            )
            for r in failed[:WORST]:
                out.append(
                    {
                        "run": run,
                        "domain": name,
                        "episode_seed": r["episode_seed"],
                        "final_distance": r["final_distance"],
                        "record": f"reach record {run} --domain {name} "
                        f"--episode-seeds {r['episode_seed']} --out worst-{r['episode_seed']}.rrd",
                    }
                )
    return out


def markdown(runs: list[tuple[Path, dict]], evals: list[tuple[Path, dict]], figs: dict[str, bytes]) -> str:
    """report.md."""
    lines = ["# reach report", ""]
    if evals:
        lines += findings(evals)
        lines += _seed_table(evals)
        rows, columns, _, cells = _matrix(evals)
        lines += [
            "## Transfer matrix",
            "",
            "Greedy success rate with its 95% Wilson interval; the same episode seeds in every column.",
            "",
            "| trained | " + " | ".join(columns) + " |",
            "|---|" + "---|" * len(columns),
        ]
        lines += [
            f"| {r} | " + " | ".join(c or "-" for c in row) + " |" for r, row in zip(rows, cells, strict=True)
        ]
        lines += ["", "![transfer matrix](transfer_matrix.png)", ""]
        lines += paired_table(evals)
        lines += perception_table(evals)
    if "learning_curves.png" in figs:
        lines += [
            "## Learning curves",
            "",
            "Greedy success on held-out seeds during training; with several seeds, their mean "
            "and a band from the lowest to the highest.",
            "",
            "![learning curves](learning_curves.png)",
            "",
        ]
    if "success.png" in figs:
        lines += ["## Success per domain", "", "![success per domain](success.png)", ""]
    if "final_distance.png" in figs:
        lines += ["## Final distance per domain", "", "![final distance](final_distance.png)", ""]
    if "frames.png" in figs:
        lines += ["## Example frames per evaluation domain", "", "![frames](frames.png)", ""]
    if evals:
        lines += [
            "## Worst episodes",
            "",
            "| run | domain | episode seed | final distance (m) | record it |",
            "|---|---|---:|---:|---|",
        ]
        for w in worst_episodes(evals):
            lines.append(
                f"| {w['run']} | {w['domain']} | {w['episode_seed']} | {w['final_distance']:.3f} | "
                f"`{w['record']}` |"
            )
        lines.append("")
    return "\n".join(lines)


def _inline(text: str) -> str:
    """Escaped text with `code spans` as <code> (domain names such as ``a~b - c~d`` are
    written as code in report.md: markdown would strike through between two tildes)."""
    return re.sub(r"`([^`]*)`", r"<code>\1</code>", html.escape(text))


def to_html(md: str, figs: dict[str, bytes]) -> str:
    """A self-contained HTML page of the markdown (images embedded as data URIs)."""
    body = []
    in_table = in_list = False
    for line in md.splitlines():
        item = line.lstrip(" ")
        if item.startswith("- "):
            if not in_list:
                body.append("<ul>")
                in_list = True
            sub = ' class="sub"' if line.startswith(" ") else ""
            body.append(f"<li{sub}>{_inline(item[2:])}</li>")
            continue
        if in_list:
            body.append("</ul>")
            in_list = False
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if set("".join(cells)) <= set("-:"):
                continue
            tag = "th" if not in_table else "td"
            if not in_table:
                body.append("<table>")
                in_table = True
            body.append(
                "<tr>" + "".join(f"<{tag}>{html.escape(c.strip('`'))}</{tag}>" for c in cells) + "</tr>"
            )
            continue
        if in_table:
            body.append("</table>")
            in_table = False
        if line.startswith("!["):
            alt, name = line[2:].split("](")
            data = base64.b64encode(figs[name.rstrip(")")]).decode()
            body.append(f'<p><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}"></p>')
        elif line.startswith("## "):
            body.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("# "):
            body.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line:
            body.append(f"<p>{_inline(line)}</p>")
    if in_table:
        body.append("</table>")
    if in_list:
        body.append("</ul>")
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:3px 8px;font-size:13px}img{max-width:100%}"
        "li.sub{margin-left:1.5em;list-style:circle}"
    )
    # Marks the page once loaded with how many figures decoded (read by the browser test).
    script = (
        "<script>addEventListener('load',function(){document.body.dataset.figures="
        "Array.prototype.filter.call(document.images,function(i){return i.complete&&i.naturalWidth>0})"
        ".length})</script>"
    )
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>reach report</title><style>{style}</style>"
        f"</head><body>{''.join(body)}{script}</body></html>"
    )


def write_report(cfg: ReportConfig) -> Path:
    """Validate the inputs, then write every file atomically."""
    runs, evals = collect(cfg.inputs)
    if cfg.out.exists() and not cfg.out.is_dir():
        raise FileExistsError(f"out: {cfg.out} exists and is not a folder")
    figs = figures(runs, evals)
    md = markdown(runs, evals, figs)
    for name, data in figs.items():
        atomic_write_bytes(cfg.out / name, data)
    atomic_write_text(cfg.out / "report.md", md)
    atomic_write_text(cfg.out / "report.html", to_html(md, figs))
    print(f"wrote {cfg.out}/report.md, report.html and {len(figs)} figures")
    return cfg.out
