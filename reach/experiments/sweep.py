"""``reach sweep``: a study grid (agents x tasks x training domains x seeds) run on Ray.

Each trial trains one run, then evaluates it on every evaluation domain with the sweep's
shared episode seeds. Results::

    DIR/sweep.json            the resolved sweep (what ``reach report DIR`` aggregates)
    DIR/<trial>/              a normal run directory (config.json, metrics.jsonl, ...)
    DIR/<trial>/eval.json     the trial's eval JSON (every evaluation domain)
    DIR/<trial>/trial.json    state, attempt, worker pid and host, last error
    DIR/<trial>/trial.log     the trial's own output

Ray (the ``reach[ray]`` extra) schedules the trials: without ``--address`` an embedded
local Ray uses this machine's cores; with it the sweep joins a running cluster (``ray
start --head``), whose nodes must see DIR at the same path. A trial that raises or whose
worker dies is retried ``max_retries`` times by Ray and resumes from its checkpoint
(``exact_resume``, on by default here, makes the resumed trial the same as an
uninterrupted one). Running the same sweep again skips finished trials and resumes
unfinished ones; a trial folder that holds a run with other settings is refused, never
overwritten.

Sweep file (TOML)::

    agents = ["dqn"]                      # dqn, ddpg
    tasks = ["reach-3dof"]
    train_domains = ["synthetic", "randomized"]
    eval_domains = ["synthetic", "sim", "realistic"]   # also files, BASE~FIELD, BASE~*, readings:WORLD
    seeds = [0, 1, 2]
    steps = 150000                        # training steps per trial
    eval_episodes = 100                   # per evaluation domain
    eval_seed = 0                         # episode seeds shared by every trial
    max_retries = 2                       # retries of a crashed trial
    exact_resume = true

    [resources]                           # per trial
    cpus = 1
    gpu = 0.0                             # a fraction of a GPU, e.g. 0.25

    [train]                               # any `reach train` option, read by tyro as
    reward = "progress"                   # the command line reads it (--reward progress)
    eval_every = 25000
    time_limit = 1200                     # optional: seconds of training per attempt

    [train.dqn]                           # any --dqn.* option
    learning_rate = 0.0005

or, with the command line's own syntax, before the first table::

    train = "--reward progress --eval-every 25000 --dqn.learning-rate 5e-4"

A trial is finished once it has its ``eval.json``. With ``time_limit`` a trial that stops
on its budget before ``steps`` is evaluated there and is finished: running the sweep again
does not train it further. A retried attempt (after a crash) gets the budget afresh.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import socket
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from reach.cores import machine_cores
from reach.io import atomic_write_json
from reach.progress import progress_bar
from reach.runs.config import AGENT_CONFIGS, TrainConfig, changed_fields, option_args
from reach.runs.rundir import RunDir
from reach.training.loop import train
from reach.training.resume import is_finished

DEFAULT_RETRIES = 2
"""Retries of a crashed trial (Ray's ``max_retries``) unless the sweep file says otherwise."""
_RESERVED = {"out", "task", "agent", "domain", "steps", "seed", "resume", "exact_resume"}
_RESERVED |= {"progress", "quiet", "connect"}  # the sweep's own output decides these
_STATES = ("pending", "running", "done", "failed")


class SweepError(ValueError):
    """A sweep file or sweep folder that cannot be run, with the reason."""


@dataclass(frozen=True)
class SweepConfig:
    """Run a grid of trials (agents x tasks x train domains x seeds) on Ray: train, then evaluate each."""

    config: Path
    """Sweep file (TOML; see reach.experiments.sweep for the keys)."""
    out: Path
    """Sweep folder: one run directory per trial, plus sweep.json."""
    address: str | None = None
    """Ray cluster to join (e.g. 127.0.0.1:6379 after `ray start --head`); default: start
    an embedded local Ray on this machine."""
    num_cpus: int | None = None
    """CPUs of the embedded local Ray (default: this machine's cores)."""
    progress: bool = True
    """Show the live trial states and overall ETA."""
    quiet: bool = False
    """Print nothing but errors: no progress, no summary (files are written as usual)."""


@dataclass(frozen=True)
class Resources:
    """What one trial asks of Ray."""

    cpus: float = 1.0
    gpu: float = 0.0


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file."""

    agents: tuple[str, ...]
    tasks: tuple[str, ...]
    train_domains: tuple[str, ...]
    eval_domains: tuple[str, ...]
    seeds: tuple[int, ...]
    steps: int
    eval_episodes: int = 100
    eval_seed: int = 0
    max_retries: int = DEFAULT_RETRIES
    exact_resume: bool = True
    resources: Resources = field(default_factory=Resources)
    train: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """JSON-able form (also what sweep.json holds)."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> SweepSpec:
        """Inverse of :meth:`to_json`."""
        data = dict(data)
        data["resources"] = Resources(**data.get("resources", {}))
        for key in ("agents", "tasks", "train_domains", "eval_domains", "seeds"):
            data[key] = tuple(data[key])
        return cls(**data)


@dataclass(frozen=True)
class Trial:
    """One cell of the grid."""

    agent: str
    task: str
    domain: str
    seed: int

    @property
    def name(self) -> str:
        """Folder name: agent-task-domain-sSEED, the domain made path-safe (an appearance
        file by its stem, ``BASE~FIELDS`` as ``BASE_FIELDS``)."""
        from reach.vision.domains import split_canonical

        split = split_canonical(self.domain)
        base, fields = split if split is not None else (self.domain, [])
        domain = Path(base).stem if "/" in base or "." in base else base
        safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in "_".join([domain, *fields]))
        return f"{self.agent}-{self.task}-{safe}-s{self.seed}"


# --- the sweep file ----------------------------------------------------------------------------


def _fail(path: Path, message: str) -> SweepError:
    return SweepError(f"sweep file {path}: {message}")


def _strings(path: Path, data: dict[str, Any], key: str) -> tuple[str, ...]:
    value = data.get(key)
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise _fail(path, f"{key} must be a non-empty list of strings, got {value!r}")
    if len(set(value)) != len(value):
        raise _fail(path, f"{key} lists an entry twice: {value}")
    return tuple(value)


def _domains(path: Path, data: dict[str, Any], key: str) -> tuple[str, ...]:
    """The domains listed under ``key``: appearance files named relative to the sweep file made
    absolute (workers run elsewhere), each ``BASE~*`` expanded to one ``BASE~GROUP`` per
    appearance group in which BASE differs from ``sim`` (as ``reach eval`` does)."""
    from reach.vision.domains import expand_domains, is_path

    absolute = [
        str((path.parent / name).resolve()) if is_path(name) and not Path(name).is_absolute() else name
        for name in _strings(path, data, key)
    ]
    try:
        names = expand_domains(absolute)
    except ValueError as exc:
        raise _fail(path, f"{key}: {exc}") from exc
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise _fail(path, f"{key} lists {twice[0]} twice once each BASE~* is expanded")
    return tuple(names)


def _tyro_message(text: str) -> str:
    """The one line that says what is wrong in tyro's boxed error."""
    lines = [line.strip() for line in text.splitlines() if line.strip().strip("-─━ ")]
    return lines[1] if len(lines) > 1 else (lines[0] if lines else "not valid reach train options")


def load_sweep(path: Path) -> SweepSpec:
    """Read and validate a sweep file; every trial's training settings are checked too."""
    data = _read_toml(path)
    known = {f.name for f in dataclasses.fields(SweepSpec)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise _fail(path, f"unknown keys {unknown}; valid: {sorted(known)}")
    required = ("agents", "tasks", "train_domains", "eval_domains", "seeds", "steps")
    missing = [k for k in required if k not in data]
    if missing:
        raise _fail(path, f"missing keys {missing}")
    agents = _strings(path, data, "agents")
    bad = [a for a in agents if a not in AGENT_CONFIGS]
    if bad:
        raise _fail(path, f"agents: unknown {bad}; valid: {', '.join(sorted(AGENT_CONFIGS))}")
    exact = data.get("exact_resume", True)
    if not isinstance(exact, bool):
        raise _fail(path, f"exact_resume must be true or false, got {exact!r}")
    spec = SweepSpec(
        agents=agents,
        tasks=_strings(path, data, "tasks"),
        train_domains=_domains(path, data, "train_domains"),
        eval_domains=_domains(path, data, "eval_domains"),
        seeds=_seeds(path, data),
        exact_resume=exact,
        resources=_resources(path, data),
        train=_train_overrides(path, data),
        **_counts(path, data),
    )
    _check_trials(path, spec)
    return spec


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SweepError(f"sweep file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise _fail(path, f"not valid TOML: {exc}") from exc


def _seeds(path: Path, data: dict[str, Any]) -> tuple[int, ...]:
    seeds = data["seeds"]
    if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) and s >= 0 for s in seeds):
        raise _fail(path, f"seeds must be a non-empty list of integers >= 0, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise _fail(path, f"seeds lists a seed twice: {seeds}")
    return tuple(seeds)


def _counts(path: Path, data: dict[str, Any]) -> dict[str, int]:
    """The sweep's integer keys, each at least its bound."""
    ints = {}
    for key, low in (("steps", 1), ("eval_episodes", 1), ("eval_seed", 0), ("max_retries", 0)):
        value = data.get(key, getattr(SweepSpec, key, None))
        if not isinstance(value, int) or isinstance(value, bool) or value < low:
            raise _fail(path, f"{key} must be an integer >= {low}, got {value!r}")
        ints[key] = value
    return ints


def _resources(path: Path, data: dict[str, Any]) -> Resources:
    table = data.get("resources", {})
    if not isinstance(table, dict) or set(table) - {"cpus", "gpu"}:
        raise _fail(path, f"[resources] must be a table of cpus and gpu, got {table!r}")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in table.values()):
        raise _fail(path, f"resources: cpus and gpu must be numbers, got {table!r}")
    resources = Resources(**{k: float(v) for k, v in table.items()})
    if not (resources.cpus > 0 and resources.gpu >= 0 and math.isfinite(resources.cpus + resources.gpu)):
        raise _fail(path, f"resources: cpus must be finite and > 0, gpu finite and >= 0, got {resources}")
    return resources


def _train_overrides(path: Path, data: dict[str, Any]) -> dict[str, Any]:
    """What ``[train]`` sets (a table, with ``[train.AGENT]`` tables, or a string of ``reach
    train`` options as typed on the command line), read by tyro as the CLI reads it: the
    fields it changes from the defaults, agents' as ``{agent: {field: value}}``."""
    import io
    import shlex

    import tyro

    given = data.get("train", {})
    if isinstance(given, str):
        args = shlex.split(given)
    elif isinstance(given, dict):
        args = option_args(given)  # tyro reads them as it reads the command line
    else:
        raise _fail(path, f"[train] must be a table or a string of reach train options, got {given!r}")
    for arg in args:
        name = arg[2:].split("=")[0].replace("-", "_") if arg.startswith("--") else ""
        if name in _RESERVED or name.removeprefix("no_") in _RESERVED:
            raise _fail(
                path,
                f"[train]: --{name.replace('_', '-')} is the sweep's own (reserved: {sorted(_RESERVED)})",
            )
    text = io.StringIO()
    try:
        with contextlib.redirect_stderr(text), contextlib.redirect_stdout(text):
            cfg = tyro.cli(TrainConfig, args=["--out", "unused", *args], prog="[train]")
    except SystemExit:
        raise _fail(path, f"[train]: {_tyro_message(text.getvalue())}") from None
    return changed_fields(cfg, TrainConfig(out=Path("unused")))


def _check_trials(path: Path, spec: SweepSpec) -> None:
    """Refuse an evaluation domain that does not exist, two trials sharing a folder, and a
    trial whose training settings are invalid."""
    from reach.vision.domains import check_domain

    for domain in spec.eval_domains:
        try:
            check_domain(domain)
        except ValueError as exc:
            raise _fail(path, f"eval_domains: {exc}") from exc
    names = [t.name for t in trials(spec)]
    clash = sorted({n for n in names if names.count(n) > 1})
    if clash:
        raise _fail(path, f"two trials would share the folder {clash[0]} (domains with the same file name?)")
    for trial in trials(spec):
        try:
            train_config(spec, trial, Path("unused")).validate()
        except ValueError as exc:
            raise _fail(path, f"trial {trial.name}: {exc}") from exc


def trials(spec: SweepSpec) -> list[Trial]:
    """The grid, in a fixed order (agent, task, domain, seed)."""
    return [
        Trial(agent, task, domain, seed)
        for agent in spec.agents
        for task in spec.tasks
        for domain in spec.train_domains
        for seed in spec.seeds
    ]


def train_config(spec: SweepSpec, trial: Trial, run: Path, resume: bool = False) -> TrainConfig:
    """The ``reach train`` configuration of one trial."""
    train = dict(spec.train)
    agents = {k: cls(**train.pop(k, {})) for k, cls in AGENT_CONFIGS.items()}
    return TrainConfig(
        out=run,
        task=trial.task,
        agent=trial.agent,  # type: ignore[arg-type]
        domain=trial.domain,
        steps=spec.steps,
        seed=trial.seed,
        resume=resume,
        progress=False,
        exact_resume=spec.exact_resume,
        **train,
        **agents,
    )


# --- one trial ---------------------------------------------------------------------------------


def _comparable(config: dict[str, Any]) -> dict[str, Any]:
    """A trial's settings less those that do not change what it trains (and may be absent
    from runs written before they existed)."""
    skip = ("out", "resume", "progress", "quiet", "connect", "pretrain_workers", "schema_version")
    return {k: v for k, v in config.items() if k not in skip}


def check_trial_folder(spec: SweepSpec, trial: Trial, run: Path) -> None:
    """Refuse a trial folder holding a run (or evaluation) with other settings."""
    if RunDir(run).config.is_file():
        saved = _comparable(RunDir(run).read_config())
        wanted = _comparable(train_config(spec, trial, run).to_json())
        diffs = [
            f"{k}: {saved.get(k)!r} there, {wanted.get(k)!r} now" for k in wanted if saved.get(k) != wanted[k]
        ]
        if diffs:
            raise SweepError(
                f"{run} holds a run with other settings ({'; '.join(diffs[:3])}); "
                "use another --out or remove that folder"
            )
    eval_path = run / "eval.json"
    if eval_path.is_file():
        data = json.loads(eval_path.read_text(encoding="utf-8"))
        same = (
            list(data.get("domains", {})) == list(spec.eval_domains)
            and data.get("episodes") == spec.eval_episodes
            and data.get("seed") == spec.eval_seed
        )
        if not same:
            raise SweepError(
                f"{eval_path} was evaluated with other domains, episodes or seed; "
                "use another --out or remove that file"
            )


def trial_state(run: Path) -> dict[str, Any]:
    """``trial.json`` (``{}`` when the trial never started)."""
    try:
        return json.loads((run / "trial.json").read_text(encoding="utf-8"))
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def run_trial(spec_json: dict[str, Any], trial_json: dict[str, Any], out: str) -> dict[str, Any]:
    """Train (or resume) one trial, then evaluate it; safe to call again after a crash.

    Runs in a Ray worker (or in-process: the sequential baseline of ``reach bench sweep``).
    """
    from reach.eval.harness import EvalConfig, evaluate_run

    spec, trial = SweepSpec.from_json(spec_json), Trial(**trial_json)
    run = Path(out) / trial.name
    run.mkdir(parents=True, exist_ok=True)
    os.environ["OMP_NUM_THREADS"] = str(max(1, int(spec.resources.cpus)))  # torch threads = the trial's CPUs
    attempt = int(trial_state(run).get("attempt", 0)) + 1
    info = {"trial": trial.name, "attempt": attempt, "pid": os.getpid(), "host": socket.gethostname()}
    atomic_write_json(run / "trial.json", {**info, "state": "running", "started": time.time()})
    eval_path = run / "eval.json"
    try:
        with (
            (run / "trial.log").open("a", encoding="utf-8") as log,
            contextlib.redirect_stdout(log),
            contextlib.redirect_stderr(log),
        ):
            print(f"== attempt {attempt} on {info['host']} (pid {info['pid']})", flush=True)
            if not eval_path.is_file() and not is_finished(train_config(spec, trial, run)):
                resume = RunDir(run).resumable  # a checkpoint, or a run killed before its first
                train(train_config(spec, trial, run, resume=resume))
            if not eval_path.is_file():
                evaluate_run(
                    EvalConfig(
                        run=run,
                        out=eval_path,
                        domains=",".join(spec.eval_domains),
                        episodes=spec.eval_episodes,
                        seed=spec.eval_seed,
                        workers=1,
                        progress=False,
                    )
                )
    except BaseException as exc:
        error = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        atomic_write_json(run / "trial.json", {**info, "state": "failed", "error": error})
        raise
    result = json.loads(eval_path.read_text(encoding="utf-8"))
    summary = {d: e["success_rate"] for d, e in result["domains"].items()}
    atomic_write_json(run / "trial.json", {**info, "state": "done", "success": summary})
    return {"trial": trial.name, "success": summary}


# --- the sweep ---------------------------------------------------------------------------------


class Board:
    """The live view: a line per trial state change, a bar over all training steps (ETA)."""

    def __init__(self, names: list[str], steps: int, runs: dict[str, Path], enabled: bool) -> None:
        self.runs, self.steps, self.enabled = runs, steps, enabled
        self.state = dict.fromkeys(names, "pending")
        # Attempts made before this sweep started: a trial shows as running only once it
        # has started an attempt of its own.
        self.attempt = {name: int(trial_state(runs[name]).get("attempt", 0)) for name in names}
        self.start = time.perf_counter()
        self.bar = progress_bar(total=steps * len(names), desc="sweep", unit="step", disable=not enabled)

    def set(self, name: str, state: str, note: str = "") -> None:
        """Record a state, printing a line when it changed."""
        if self.state[name] != state or note:
            self.state[name] = state
            elapsed = time.perf_counter() - self.start
            line = f"[{elapsed:7.1f}s] {name}: {state}" + (f" ({note})" if note else "")
            if self.enabled:
                tqdm.write(line)
            else:
                print(line, flush=True)

    def poll(self) -> None:
        """Read each trial's trial.json and progress."""
        done_steps = 0
        for name, run in self.runs.items():
            state = trial_state(run)
            if self.state[name] in ("done", "failed"):
                done_steps += self.steps if self.state[name] == "done" else 0
                continue
            attempt = int(state.get("attempt", 0))
            if state.get("state") == "running" and attempt > self.attempt[name]:
                self.attempt[name] = attempt
                note = f"attempt {attempt}, resuming" if attempt > 1 else ""
                self.set(name, "running", note)
            done_steps += (
                min(self.steps, RunDir(run).last_logged_step()) if self.state[name] == "running" else 0
            )
        self.bar.n = done_steps
        counts = {s: sum(v == s for v in self.state.values()) for s in _STATES}
        self.bar.set_postfix_str(", ".join(f"{counts[s]} {s}" for s in _STATES), refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        """Close the bar."""
        self.bar.close()


def _start_ray(cfg: SweepConfig) -> Any:
    try:
        import ray
    except ImportError:
        raise SweepError("reach sweep needs Ray: pip install 'reach[ray]'") from None
    import logging

    kwargs: dict[str, Any] = {
        "include_dashboard": False,
        "logging_level": logging.WARNING,
        "log_to_driver": False,  # each trial writes its own trial.log
    }
    if cfg.address:
        ray.init(address=cfg.address, **kwargs)
    else:
        ray.init(num_cpus=cfg.num_cpus or machine_cores(), **kwargs)
    return ray


def _run_on_ray(
    cfg: SweepConfig, spec: SweepSpec, todo: list[Trial], runs: dict[str, Path], board: Board
) -> dict[str, Any]:
    """Each trial of ``todo`` run as a Ray task (retried by Ray), the board updated as they
    end; every trial's outcome. The board is closed and Ray shut down on the way out."""
    outcome: dict[str, Any] = {}
    ray = _start_ray(cfg)
    try:
        remote = ray.remote(run_trial).options(
            num_cpus=spec.resources.cpus,
            num_gpus=spec.resources.gpu,
            max_retries=spec.max_retries,
            retry_exceptions=True,
        )
        spec_json = spec.to_json()
        out = str(cfg.out.resolve())
        refs = {remote.remote(spec_json, dataclasses.asdict(t), out): t for t in todo}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=len(pending), timeout=0.5)
            board.poll()
            for ref in ready:
                name = refs[ref].name
                try:
                    result = ray.get(ref)
                    outcome[name] = {"state": "done", **result}
                    rates = ", ".join(f"{d} {s:.0%}" for d, s in result["success"].items())
                    board.set(name, "done", rates)
                except Exception as exc:  # retries exhausted
                    error = trial_state(runs[name]).get("error") or str(exc).splitlines()[0]
                    outcome[name] = {"state": "failed", "error": error}
                    board.set(name, "failed", error)
        board.poll()
    finally:
        board.close()
        ray.shutdown()
    return outcome


def run_sweep(cfg: SweepConfig) -> dict[str, Any]:
    """Validate, skip finished trials, run the rest on Ray; returns each trial's outcome."""
    spec = load_sweep(cfg.config)
    if cfg.out.exists() and not cfg.out.is_dir():
        raise SweepError(f"out: {cfg.out} exists and is not a folder")
    if cfg.num_cpus is not None and cfg.num_cpus < 1:
        raise SweepError(f"num_cpus: must be at least 1, got {cfg.num_cpus}")
    grid = trials(spec)
    out = cfg.out.resolve()
    runs = {t.name: out / t.name for t in grid}
    for t in grid:
        check_trial_folder(spec, t, runs[t.name])
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "sweep.json", spec.to_json())
    finished = [t for t in grid if (runs[t.name] / "eval.json").is_file()]
    todo = [t for t in grid if t not in finished]
    print(
        f"reach sweep: {len(grid)} trials ({len(finished)} finished, {len(todo)} to run), "
        f"{spec.steps} steps each, {spec.resources.cpus:g} CPU(s) and {spec.resources.gpu:g} GPU per trial, "
        f"up to {spec.max_retries} retries; results in {out}"
    )
    board = Board([t.name for t in grid], spec.steps, runs, cfg.progress)
    for t in finished:
        board.set(t.name, "done", "finished earlier")
    outcome: dict[str, Any] = {t.name: {"state": "done"} for t in finished}
    if todo:
        outcome |= _run_on_ray(cfg, spec, todo, runs, board)
    else:
        board.close()
    failed = [name for name, o in outcome.items() if o["state"] == "failed"]
    print(
        f"sweep: {len(grid) - len(failed)} of {len(grid)} trials done; "
        f"report: reach report {cfg.out} --out REPORT"
    )
    if failed:
        raise SweepError(
            f"{len(failed)} trial(s) failed (up to {spec.max_retries} retries each): {', '.join(failed)} "
            f"(see DIR/<trial>/trial.log); run the sweep again to retry them"
        )
    return outcome
