"""The run directory: the only code that knows its layout.

::

    RUN/config.json        the resolved configuration, every field, with its schema_version
    RUN/metrics.jsonl      one JSON object per line, always with "step"
    RUN/checkpoints/       latest.pt and step_N.pt (written atomically; exact_N.npz with
                           --exact-resume)
    RUN/samples/           observation frames logged during training (PNG)
    RUN/train.rrd          rerun recording of the scalars and sample frames, rebuilt from
                           metrics.jsonl and samples/ at each checkpoint
    RUN/.lock              the writer's lock (an OS file lock the kernel drops when its
                           holder ends, however it ends) with the holder's pid

One writer at a time: ``reach train`` (and ``--resume``, the study's runs, sweep trials)
holds the lock while it writes; a second writer is refused naming the holder's pid, while
readers (``eval``, ``report``, ``record``) never take it.

Old runs: config.json carries ``schema_version``. A run written before it existed is
version 1 and is read through :func:`migrate`, which fills each field a version-1 run
could lack with the value it meant then (not today's default, which would build another
network than the one in its checkpoints). A run of a newer version than this code knows is
refused, naming both versions.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections import deque
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from reach.io import atomic_write_json, atomic_write_npz, atomic_write_text
from reach.runs.checkpoint import CheckpointError, load_checkpoint, save_checkpoint

SCHEMA_VERSION = 5
"""The version of config.json this code writes."""

_V1_RUN_VALUES: dict[str, Any] = {"frame_stack": 1, "action_repeat": None}
_V1_AGENT_VALUES: dict[str, dict[str, Any]] = {
    "dqn": {
        "munchausen_alpha": 0.0,
        "encoder": "conv",
        "feature_dim": 0,
        "aux_weight": 0.0,
        "aux_links": False,
        "pretrain_episodes": 0,
        "ema_tau": 0.0,
        "input_norm": False,
    },
    "ddpg": {"ema_tau": 0.0, "encoder": "conv", "aux_weight": 0.0, "input_norm": False},
}
"""What a version-1 run meant by the fields it may lack: one frame, the task's preset
action repeat; DQN without Munchausen targets, the flattened conv encoder without a trunk,
no auxiliary loss, no supervised start, a constant step size, no averaged weights, images
not standardized; DDPG with the conv encoder, no averaged weights, no auxiliary loss."""


_V2_REMOVED: dict[str, dict[str, Any]] = {"dqn": {"freeze_encoder": False, "lr_end_factor": 1.0}}
"""Experiment switches that versions 1 and 2 had and version 3 dropped, with the value at
which they changed nothing. A run that set one otherwise still loads and evaluates (neither
touches the greedy policy), but it cannot be resumed: this code would train it differently."""


_V3_REMOVED: dict[str, dict[str, Any]] = {
    "": {"step_cost": None, "idle_penalty": None},
    "dqn": {"shift_pad": 0},
}
"""Switches that versions 1 to 3 had and version 4 dropped (measured to give nothing, used by
no recipe; ``""`` holds the run's own fields), with the value at which they changed nothing:
the arm's extra reward terms (a run that set one was trained on another reward, which
evaluation does not read) and DQN's random shift (training only)."""


_V4_REMOVED: dict[str, dict[str, Any]] = {
    "dqn": {
        "feature_dim": 0,
        "munchausen_clip": -1.0,
        "eps_start": 1.0,
        "double": True,
        "pretrain_frames": 15,
        "pretrain_lr": 5e-4,
    },
}
"""DQN switches that versions 1 to 4 had and version 5 dropped (used by no recipe; the trunk
measured to give nothing, the others fixed where the field fixes them), with the value at
which they changed nothing. All but the trunk touch training only; a run with a trunk has
another network, so it is refused by name where it would be built (:data:`NETWORK_REMOVED`)."""

NETWORK_REMOVED = ("dqn.feature_dim",)
"""Removed switches that shaped the network: a run that set one cannot be rebuilt."""


def _drop_removed(config: dict[str, Any], removed_fields: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """``config`` without ``removed_fields``; a switch that was set away from its neutral
    value is listed under ``removed``."""
    config, removed = dict(config), dict(config.get("removed", {}))
    for agent, fields in removed_fields.items():
        if agent and not isinstance(config.get(agent), dict):
            continue
        kept = dict(config[agent]) if agent else config
        for name, neutral in fields.items():
            value = kept.pop(name, neutral)
            if value != neutral:
                removed[f"{agent}.{name}" if agent else name] = value
        if agent:
            config[agent] = kept
    if removed:
        config["removed"] = removed
    return config


def removed_flags(removed: dict[str, Any]) -> str:
    """Removed switches (a migrated config's ``removed``, or part of it) as the flags that
    set them, for refusals: ``--dqn.eps-start 0.5, --step-cost 0.05``."""
    return ", ".join(f"--{k.replace('_', '-')} {v}" for k, v in removed.items())


def migrate(config: dict[str, Any], source: Path) -> dict[str, Any]:
    """A configuration of any known schema version as the current version reads it. A run
    that set a removed switch is marked with ``removed`` (the switches and their values)."""
    version = config.get("schema_version", 1)
    if not isinstance(version, int) or not 1 <= version <= SCHEMA_VERSION:
        raise CheckpointError(
            f"{source}: schema version {version!r}; this reach reads versions 1 to {SCHEMA_VERSION}"
        )
    if version == 1:
        agent = config.get("agent")
        config = {**_V1_RUN_VALUES, **config}
        if agent in _V1_AGENT_VALUES and isinstance(config.get(agent, {}), dict):
            config[agent] = {**_V1_AGENT_VALUES[agent], **config.get(agent, {})}
    if version <= 2:
        config = _drop_removed(config, _V2_REMOVED)
    if version <= 3:
        config = _drop_removed(config, _V3_REMOVED)
    if version <= 4:
        config = _drop_removed(config, _V4_REMOVED)
    return {**config, "schema_version": SCHEMA_VERSION}


_REQUIRED: dict[str, tuple[type, ...] | tuple[str, ...]] = {
    "task": (str,),
    "agent": ("dqn", "ddpg", "sac", "transfer"),
    "domain": (str,),
    "obs_mode": ("pixels", "state"),
    "image_size": (int,),
    "frame_stack": (int,),
    "steps": (int,),
}
"""The fields every reader of a run relies on, with their types or allowed values."""


def check_config(config: dict[str, Any], source: Path) -> None:
    """Refuse a run configuration that lacks a field its readers rely on, or holds one of
    the wrong kind, naming the file and the field."""
    for key, allowed in _REQUIRED.items():
        if key not in config:
            raise ValueError(f"{source}: field {key!r} is missing")
        value = config[key]
        if isinstance(allowed[0], type):
            ok = isinstance(value, allowed) and not isinstance(value, bool)
            ok = ok and (not isinstance(value, int) or value >= 1)
            want = "a positive integer" if allowed == (int,) else "a string"
        else:
            ok, want = value in allowed, f"one of {', '.join(map(str, allowed))}"
        if not ok:
            raise ValueError(f"{source}: field {key!r} must be {want}, got {str(value)[:40]!r}")
    if not isinstance(config.get(config["agent"]), dict):
        raise ValueError(f"{source}: field {config['agent']!r} must be an object of its hyperparameters")


class RunLockedError(FileExistsError):
    """Another process is writing this run directory."""


_HELD: dict[Path, int] = {}
"""File descriptors of the run locks this process holds, by run directory."""


class RunDir:
    """The files of one run directory."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.config = self.root / "config.json"
        self.metrics = self.root / "metrics.jsonl"
        self.checkpoints = self.root / "checkpoints"
        self.samples = self.root / "samples"
        self.recording = self.root / "train.rrd"
        self.live: Any = None
        """A :class:`reach.recording.LiveStream` each metrics record and sample frame also
        goes to, when the run streams to a viewer."""

    # -- the writer's lock -------------------------------------------------------------------
    @property
    def lock_path(self) -> Path:
        """The lock file."""
        return self.root / ".lock"

    def acquire(self) -> None:
        """Take the writer's lock, creating the folder; refused naming the holder's pid."""
        import fcntl

        key = self.root.resolve()
        if key in _HELD:
            return
        self.root.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            os.close(fd)
            raise RunLockedError(
                f"out: {self.root} is being written by another reach process (pid {holder}); "
                "wait for it to end or choose another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        _HELD[key] = fd
        self.remove_stale_temp_files()

    def remove_stale_temp_files(self) -> None:
        """Remove the temp files of atomic writes cut short by a kill (``.NAME.*.tmp``, up to
        the replay memory's size with --exact-resume); safe only under the writer's lock."""
        for folder in (self.root, self.checkpoints, self.samples):
            for path in folder.glob(".*.tmp") if folder.is_dir() else ():
                path.unlink(missing_ok=True)

    @contextlib.contextmanager
    def discard_on_failed_start(self, resume: bool) -> Iterator[None]:
        """Around the set-up of a new run (not a resumed one): if it fails, remove what it
        wrote, only the layout's own files, and the folder when that leaves it empty, so
        the same command can be retried."""
        try:
            yield
        except BaseException:
            if not resume:
                self.release()
                for path in (self.config, self.metrics, self.recording, self.lock_path):
                    path.unlink(missing_ok=True)
                for folder in (self.samples, self.checkpoints):
                    if folder.is_dir() and not any(folder.iterdir()):
                        folder.rmdir()
                if self.root.is_dir() and not any(self.root.iterdir()):
                    self.root.rmdir()
            raise

    def stream(self, url: str | None) -> None:
        """Also send each metrics record and sample frame to the rerun viewer at ``url``
        (``None``: do not), until :meth:`release`."""
        if url is not None:
            from reach.recording import LiveStream

            self.live = LiveStream(url)

    def release(self) -> None:
        """End a live stream, and drop the writer's lock if this process holds it."""
        if self.live is not None:
            live, self.live = self.live, None
            live.close()
        fd = _HELD.pop(self.root.resolve(), None)
        if fd is not None:
            os.close(fd)  # closing the descriptor releases the lock

    # -- configuration ------------------------------------------------------------------------
    def write_config(self, config: dict[str, Any]) -> None:
        """Write config.json atomically, stamped with :data:`SCHEMA_VERSION`."""
        atomic_write_json(self.config, {"schema_version": SCHEMA_VERSION, **config})

    def read_config(self) -> dict[str, Any]:
        """config.json, migrated to the current schema; refused clearly when missing or bad."""
        if not self.config.is_file():
            raise FileNotFoundError(f"{self.root} is not a run directory (no config.json)")
        try:
            config = json.loads(self.config.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{self.config} is not valid JSON: {exc}") from exc
        if not isinstance(config, dict):
            raise ValueError(f"{self.config}: expected a JSON object")
        config = migrate(config, self.config)
        check_config(config, self.config)
        return config

    # -- checkpoints --------------------------------------------------------------------------
    @property
    def latest(self) -> Path:
        """The newest checkpoint."""
        return self.checkpoints / "latest.pt"

    @property
    def resumable(self) -> bool:
        """Whether ``--resume`` has something to continue: a checkpoint, or the config.json
        of a run killed before its first one."""
        return self.latest.exists() or self.config.exists()

    @property
    def started(self) -> bool:
        """Whether the folder already holds (part of) a run."""
        return self.config.exists() or self.metrics.exists() or self.checkpoints.exists()

    def periodic(self) -> list[Path]:
        """The periodic checkpoints ``step_N.pt``, oldest step first."""
        return sorted(self.checkpoints.glob("step_*.pt"), key=lambda p: int(p.stem.split("_")[1]))

    def exact(self, step: int) -> Path:
        """The ``--exact-resume`` state saved with the checkpoint of ``step``."""
        return self.checkpoints / f"exact_{step}.npz"

    def load(self, path: Path) -> dict[str, Any]:
        """A checkpoint's payload, verified, its ``config`` migrated."""
        state = load_checkpoint(path)
        if isinstance(state.get("config"), dict):
            state["config"] = migrate(state["config"], path)
        state["path"] = str(path)  # for messages about it
        return state

    def load_latest(self) -> dict[str, Any]:
        """The newest checkpoint's payload (its ``config`` migrated)."""
        return self.load(self.latest)

    def newest_good(self) -> tuple[Path, dict[str, Any]]:
        """The newest checkpoint that passes verification: ``latest.pt``, or when it is
        damaged the newest periodic one that is whole (said in one line); refused by name
        when none is."""
        try:
            return self.latest, self.load_latest()
        except CheckpointError as damaged:
            for path in reversed(self.periodic()):
                try:
                    state = self.load(path)
                except CheckpointError:
                    continue
                print(f"reach: {damaged}; resuming from {path.name}, the newest whole checkpoint")
                return path, state
            raise CheckpointError(f"{damaged}; no whole checkpoint to resume from") from None

    def require_resumable(self) -> None:
        """Refuse ``--resume`` of a folder with neither a checkpoint nor a config.json."""
        if not self.resumable:
            raise CheckpointError(f"nothing to resume: {self.latest} does not exist")

    def latest_step(self) -> int | None:
        """The step of the newest checkpoint, ``None`` without one."""
        return int(load_checkpoint(self.latest)["step"]) if self.latest.is_file() else None

    def save(
        self, payload: dict[str, Any], step: int, keep: int, exact: dict[str, Any] | None = None
    ) -> None:
        """Write ``step_N.pt`` and ``latest.pt`` (and the exact state first, so that a kill in
        between leaves the previous pair whole), keep the newest ``keep`` periodic
        checkpoints and the newest exact state, and rebuild train.rrd."""
        self.checkpoints.mkdir(parents=True, exist_ok=True)
        if exact is not None:
            atomic_write_npz(self.exact(step), exact)
        save_checkpoint(payload, self.checkpoints / f"step_{step}.pt", self.latest)
        for old in self.checkpoints.glob("exact_*.npz"):
            if old != self.exact(step):
                old.unlink(missing_ok=True)
        periodic = self.periodic()
        for old in periodic[: max(0, len(periodic) - keep)]:
            old.unlink(missing_ok=True)
        write_recording(self)

    # -- metrics ------------------------------------------------------------------------------
    def log(self, record: dict[str, Any]) -> None:
        """Append one metrics line (flushed: a kill loses at most the line being written)."""
        with self.metrics.open("a", encoding="utf-8") as handle:
            handle.write(json.dumps(record) + "\n")
            handle.flush()
        if self.live is not None:
            self.live.scalars(record)

    def write_sample(self, step: int, png: bytes) -> None:
        """Save the observation frame logged at ``step`` (PNG bytes)."""
        self.sample_path(step).write_bytes(png)
        if self.live is not None:
            self.live.frame(step, png)

    def read_metrics(self) -> list[dict[str, Any]]:
        """Every whole metrics record with an integer ``step`` (a line cut by a kill, or one
        written by hand without its step, is skipped)."""
        return list(self.iter_metrics())

    def iter_metrics(self) -> Iterator[dict[str, Any]]:
        """:meth:`read_metrics` one record at a time, reading the file line by line (the
        rebuild of train.rrd at every checkpoint holds no copy of the whole file)."""
        if not self.metrics.exists():
            return
        with self.metrics.open(encoding="utf-8") as handle:
            for line in handle:
                try:
                    record = json.loads(line)
                except json.JSONDecodeError:
                    continue
                step = record.get("step") if isinstance(record, dict) else None
                if isinstance(step, int) and not isinstance(step, bool):
                    yield record

    def last_logged_step(self) -> int:
        """The newest ``step`` in metrics.jsonl, read from the file's tail (0 before any)."""
        try:
            with self.metrics.open("rb") as handle:
                handle.seek(0, os.SEEK_END)
                handle.seek(max(0, handle.tell() - 4096))
                lines = handle.read().decode("utf-8", "replace").splitlines()
        except FileNotFoundError:
            return 0
        for line in reversed(lines):
            try:
                return int(json.loads(line)["step"])
            except (json.JSONDecodeError, KeyError, TypeError, ValueError):
                continue
        return 0

    def truncate_metrics(self, step: int) -> None:
        """Keep only whole records with ``step <= step`` (drops what followed the checkpoint)."""
        if not self.metrics.exists():
            return
        kept = [r for r in self.read_metrics() if r["step"] <= step]
        atomic_write_text(self.metrics, "".join(f"{json.dumps(r)}\n" for r in kept))

    def progress_history(self) -> tuple[list[bool], float | None]:
        """The last 100 training episodes' success and the last greedy success rate logged
        (None before any evaluation): what a resumed run's progress bar goes on from."""
        successes: deque[bool] = deque(maxlen=100)
        evaluated = None
        for record in self.read_metrics():
            if "train/success" in record and not record.get("train/demo"):
                successes.append(bool(record["train/success"]))
            if "eval/success_rate" in record:
                evaluated = float(record["eval/success_rate"])
        return list(successes), evaluated

    def sample_path(self, step: int) -> Path:
        """Where the observation frame logged at ``step`` goes."""
        return self.samples / f"step_{step}.png"


def write_recording(run: RunDir) -> None:
    """Rebuild train.rrd from metrics.jsonl and samples/: scalars on a ``step`` timeline, each
    metric sent as one column (this runs at every checkpoint over the whole file, through
    one stream per process: see :mod:`reach.recording`)."""
    from array import array

    import numpy as np

    from reach.recording import scalar_items, write_series

    # Compact columns (8 bytes a number) filled while the file streams by: the memory this
    # takes is the data's own, freed whole, so it does not ratchet up over a long run.
    columns: dict[str, tuple[array, array]] = {}
    for record in run.iter_metrics():
        step = int(record["step"])
        for key, value in scalar_items(record):
            if key not in columns:
                columns[key] = (array("q"), array("d"))
            steps, values = columns[key]
            steps.append(step)
            values.append(value)
    series = {k: (np.frombuffer(s, np.int64), np.frombuffer(v, np.float64)) for k, (s, v) in columns.items()}
    frames = sorted(run.samples.glob("step_*.png"), key=lambda p: int(p.stem.split("_")[1]))
    write_series(run.recording, "reach-train", series, [str(p) for p in frames])
