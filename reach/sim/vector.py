"""Vector envs over registered tasks.

``sync`` is gymnasium's ``SyncVectorEnv``. ``async`` is :class:`BatchedAsyncVectorEnv`:
worker processes that each step a *group* of envs per message, with observations in
shared memory. gymnasium's ``AsyncVectorEnv`` pays two pipe wake-ups per env per step
(about 0.3 ms here), which is as long as a whole 64x64 step of our env (0.4 ms), so on 2
cores it ran *slower* than one env (0.94x, `reach bench env`); a group of envs per message
spreads that cost. Same autoreset rule as gymnasium (``NEXT_STEP``), same info layout.

Workers build their own envs (and so their own GL contexts, lazily) from picklable
factories: nothing rendered in the parent crosses a fork or a pickle.
"""

from __future__ import annotations

import contextlib
import functools
import itertools
import multiprocessing as mp
import os
import signal
import traceback
from collections.abc import Callable, Sequence
from multiprocessing import shared_memory
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from reach.cores import core_ids, machine_cores
from reach.lifetime import die_with_parent
from reach.sim.registry import get_task
from reach.sim.stack import make_stacked, restore_stack

DEFAULT_CONTEXT = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
"""Start method of env workers when none is given."""

EnvFn = Callable[[], gym.Env]


def _make(gym_id: str, kwargs: dict[str, Any]) -> gym.Env:
    return make_stacked(gym_id, kwargs)


def _group_info(infos: list[dict[str, Any]]) -> dict[str, Any]:
    """Stack per-env info dicts gymnasium-style: ``key`` arrays plus ``_key`` masks."""
    out: dict[str, Any] = {}
    n = len(infos)
    for i, info in enumerate(infos):
        for key, value in info.items():
            if key not in out:
                if isinstance(value, np.ndarray):
                    out[key] = np.zeros((n, *value.shape), dtype=value.dtype)
                elif isinstance(value, (bool, int, float, np.number)):
                    out[key] = np.zeros(n, dtype=type(value))
                else:
                    out[key] = np.full(n, None, dtype=object)
                out[f"_{key}"] = np.zeros(n, dtype=np.bool_)
            out[key][i] = value
            out[f"_{key}"][i] = True
    return out


def _concat_info(parts: list[dict[str, Any]], sizes: list[int]) -> dict[str, Any]:
    """Join worker info groups into one, filling groups that lack a key with a False mask."""
    keys = {k for part in parts for k in part if not k.startswith("_")}
    out: dict[str, Any] = {}
    for key in keys:
        template = next(p[key] for p in parts if key in p)
        chunks, masks = [], []
        for part, size in zip(parts, sizes, strict=True):
            if key in part:
                chunks.append(part[key])
                masks.append(part[f"_{key}"])
            else:
                chunks.append(np.zeros((size, *template.shape[1:]), dtype=template.dtype))
                masks.append(np.zeros(size, dtype=np.bool_))
        out[key] = np.concatenate(chunks)
        out[f"_{key}"] = np.concatenate(masks)
    return out


def _read_states(envs: Sequence[gym.Env], autoreset: Sequence[bool]) -> list[dict[str, Any]]:
    """Each env's ``RenderedEnv.get_state`` with its pending-autoreset flag."""
    pairs = zip(envs, autoreset, strict=True)
    return [{**env.unwrapped.get_state(), "autoreset": bool(flag)} for env, flag in pairs]


def _check_states(num_envs: int, states: Sequence[Any], obs: np.ndarray | None) -> None:
    """One state per env, and one observation per env when ``obs`` is given."""
    if len(states) != num_envs:
        raise ValueError(f"states: {num_envs} needed, got {len(states)}")
    if obs is not None and len(obs) != num_envs:
        raise ValueError(f"obs: {num_envs} observations needed, got {len(obs)}")


def _write_states(
    envs: Sequence[gym.Env], states: Sequence[dict[str, Any]], obs: np.ndarray | None = None
) -> list[bool]:
    """Restore :func:`_read_states` output, and each env's frame stack from ``obs`` (the
    observations the envs last returned) if given; returns the autoreset flags."""
    for i, (env, state) in enumerate(zip(envs, states, strict=True)):
        env.unwrapped.set_state(state)
        if obs is not None:
            restore_stack(env, obs[i])
    return [bool(state["autoreset"]) for state in states]


def _worker(
    pipe: mp.connection.Connection,
    env_fns: list[EnvFn],
    shm_name: str,
    offset: int,
    shape: tuple[int, ...],
    dtype: str,
    cpu: int | None,
) -> None:
    die_with_parent()
    # Ctrl-C reaches the whole process group: the parent stops the run and closes the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if cpu is not None:
        # Pinned: the scheduler otherwise migrates renderers between cores at each wake-up.
        os.sched_setaffinity(0, {cpu})
    shm = shared_memory.SharedMemory(name=shm_name)
    obs_buf = np.ndarray(shape, dtype=np.dtype(dtype), buffer=shm.buf)
    envs: list[gym.Env] = []
    try:
        envs = [fn() for fn in env_fns]
        need_reset = [False] * len(envs)
        while True:
            command, data = pipe.recv()
            if command == "reset":
                seeds, options = data
                infos = []
                for i, env in enumerate(envs):
                    obs, info = env.reset(seed=seeds[i], options=options)
                    obs_buf[offset + i] = obs
                    infos.append(info)
                    need_reset[i] = False
                pipe.send(("ok", _group_info(infos)))
            elif command == "step":
                n = len(envs)
                rewards = np.zeros(n, dtype=np.float64)
                terms = np.zeros(n, dtype=np.bool_)
                truncs = np.zeros(n, dtype=np.bool_)
                infos = []
                for i, env in enumerate(envs):
                    if need_reset[i]:
                        obs, info = env.reset()
                    else:
                        obs, rewards[i], terms[i], truncs[i], info = env.step(data[i])
                    need_reset[i] = bool(terms[i] or truncs[i])
                    obs_buf[offset + i] = obs
                    infos.append(info)
                pipe.send(("ok", (rewards, terms, truncs, _group_info(infos))))
            elif command == "get_state":
                pipe.send(("ok", _read_states(envs, need_reset)))
            elif command == "set_state":
                need_reset = _write_states(envs, *data)
                pipe.send(("ok", None))
            elif command == "close":
                pipe.send(("ok", None))
                return
            else:
                raise RuntimeError(f"unknown command {command!r}")
    except (KeyboardInterrupt, EOFError, BrokenPipeError, ConnectionResetError):
        return  # the parent is gone or stopping: nothing to answer
    except Exception:
        pipe.send(("error", traceback.format_exc()))
    finally:
        for env in envs:
            env.close()
        del obs_buf
        shm.close()


class BatchedAsyncVectorEnv(VectorEnv):
    """Envs stepped in worker processes, a contiguous group of envs per worker.

    Args:
        env_fns: picklable factories, one per env; envs ``[i*k, (i+1)*k)`` live in worker ``i``.
        num_workers: worker processes (at most ``len(env_fns)``).
        pin_workers: pin worker ``i`` to core ``i mod cores`` when workers <= cores (Linux).
        context: multiprocessing start method (default ``forkserver``: each worker is forked
            from a clean server process, never from the caller, whose GL context and
            renderer threads a fork would copy mid-use and leave the worker deadlocked).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        env_fns: Sequence[EnvFn],
        num_workers: int,
        pin_workers: bool = True,
        context: str | None = None,
    ) -> None:
        if not env_fns:
            raise ValueError("env_fns: at least one env is needed")
        if not 1 <= num_workers <= len(env_fns):
            raise ValueError(f"num_workers must be in 1..{len(env_fns)}, got {num_workers}")
        self.num_envs = len(env_fns)
        probe = env_fns[0]()  # spaces only; envs render lazily, so no GL context is made here
        self.single_observation_space = probe.observation_space
        self.single_action_space = probe.action_space
        self.metadata = {**probe.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self.render_mode = None
        probe.close()
        space = self.single_observation_space
        if not isinstance(space, gym.spaces.Box):
            raise TypeError(f"BatchedAsyncVectorEnv needs a Box observation space, got {space}")
        self.observation_space = batch_space(space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        shape = (self.num_envs, *space.shape)
        self._shm = shared_memory.SharedMemory(
            create=True, size=max(1, int(np.prod(shape)) * space.dtype.itemsize)
        )
        self._obs = np.ndarray(shape, dtype=space.dtype, buffer=self._shm.buf)
        bounds = np.linspace(0, self.num_envs, num_workers + 1).round().astype(int)
        self._slices = [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        cpus = core_ids()
        pin = pin_workers and 0 < num_workers <= len(cpus)
        ctx = mp.get_context(context or DEFAULT_CONTEXT)
        self._pipes: list[mp.connection.Connection] = []
        self._procs: list[mp.Process] = []
        for i, part in enumerate(self._slices):
            parent, child = ctx.Pipe()
            proc = ctx.Process(
                target=_worker,
                args=(
                    child,
                    list(env_fns[part]),
                    self._shm.name,
                    part.start,
                    shape,
                    space.dtype.str,
                    cpus[i] if pin else None,
                ),
                daemon=True,
                name=f"reach-env-{i}",
            )
            proc.start()
            child.close()
            self._pipes.append(parent)
            self._procs.append(proc)
        self._closed = False

    def _gather(self) -> list[Any]:
        results = []
        for i, pipe in enumerate(self._pipes):
            try:
                status, payload = pipe.recv()
            except (EOFError, ConnectionResetError):
                raise RuntimeError(f"env worker {i} died (exit code {self._procs[i].exitcode})") from None
            if status == "error":
                raise RuntimeError(f"env worker {i} failed:\n{payload}")
            results.append(payload)
        return results

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env; an int seed gives env ``i`` the seed ``seed + i``."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: {self.num_envs} seeds needed, got {len(seeds)}")
        for pipe, part in zip(self._pipes, self._slices, strict=True):
            pipe.send(("reset", (seeds[part], options)))
        infos = self._gather()
        return self._obs.copy(), _concat_info(infos, [s.stop - s.start for s in self._slices])

    def step_async(self, actions: Any) -> None:
        """Send the actions; the workers step while the caller does other work."""
        actions = np.asarray(actions)
        if len(actions) != self.num_envs:
            raise ValueError(f"actions: {self.num_envs} actions needed, got {len(actions)}")
        for pipe, part in zip(self._pipes, self._slices, strict=True):
            pipe.send(("step", actions[part]))

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Collect the results of :meth:`step_async`."""
        results = self._gather()
        rewards = np.concatenate([r[0] for r in results])
        terms = np.concatenate([r[1] for r in results])
        truncs = np.concatenate([r[2] for r in results])
        info = _concat_info([r[3] for r in results], [s.stop - s.start for s in self._slices])
        return self._obs.copy(), rewards, terms, truncs, info

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every env (an env whose episode ended last step is reset instead)."""
        self.step_async(actions)
        return self.step_wait()

    def get_env_states(self) -> list[dict[str, Any]]:
        """Each env's :meth:`~reach.sim.common.RenderedEnv.get_state` plus its autoreset flag."""
        for pipe in self._pipes:
            pipe.send(("get_state", None))
        return [state for group in self._gather() for state in group]

    def set_env_states(self, states: Sequence[dict[str, Any]], obs: np.ndarray | None = None) -> None:
        """Restore :meth:`get_env_states` output (and the frame stacks from ``obs``, see
        :func:`set_env_states`)."""
        _check_states(self.num_envs, states, obs)
        for pipe, part in zip(self._pipes, self._slices, strict=True):
            pipe.send(("set_state", (list(states[part]), None if obs is None else obs[part])))
        self._gather()

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the workers and free the shared observation buffer."""
        if self._closed:
            return
        self._closed = True
        for pipe in self._pipes:
            with contextlib.suppress(BrokenPipeError, OSError):
                pipe.send(("close", None))
        for proc, pipe in zip(self._procs, self._pipes, strict=True):
            try:
                if pipe.poll(5):
                    pipe.recv()
            except (EOFError, OSError):
                pass
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
            pipe.close()
        del self._obs
        self._shm.close()
        self._shm.unlink()


def make_vector_env(
    task: str,
    num_envs: int,
    mode: Literal["sync", "async"] = "async",
    num_workers: int | None = None,
    pin_workers: bool = True,
    context: str | None = None,
    **env_kwargs: Any,
) -> VectorEnv:
    """``num_envs`` copies of ``task``'s env, stepped in lockstep.

    Args:
        task: registered task name.
        num_envs: number of envs.
        mode: ``async`` (worker processes: rendering overlaps the caller's work) or ``sync``.
        num_workers: ``async`` worker processes (default: one per core, at most ``num_envs``).
        pin_workers: pin each worker to its own core when there are no more workers than cores.
        context: multiprocessing start method for ``async``.
        **env_kwargs: passed to each env (``obs_mode``, ``domain``, ``image_size``, ...).
    """
    if num_envs < 1:
        raise ValueError(f"num_envs must be at least 1, got {num_envs}")
    if mode not in ("sync", "async"):
        raise ValueError(f"mode must be 'sync' or 'async', got {mode!r}")
    gym_id = get_task(task).gym_id
    fns = [functools.partial(_make, gym_id, dict(env_kwargs)) for _ in range(num_envs)]
    if mode == "sync":
        return gym.vector.SyncVectorEnv(fns)
    workers = num_workers or min(num_envs, machine_cores())
    return BatchedAsyncVectorEnv(fns, num_workers=workers, pin_workers=pin_workers, context=context)


def get_env_states(envs: VectorEnv) -> list[dict[str, Any]]:
    """Every env's exact state (see ``RenderedEnv.get_state``) with its autoreset flag."""
    if isinstance(envs, BatchedAsyncVectorEnv):
        return envs.get_env_states()
    if isinstance(envs, gym.vector.SyncVectorEnv):
        return _read_states(envs.envs, envs._autoreset_envs)
    raise TypeError(f"cannot read env states of {type(envs).__name__}")


def set_env_states(envs: VectorEnv, states: Sequence[dict[str, Any]], obs: np.ndarray | None = None) -> None:
    """Restore :func:`get_env_states` output into envs made with the same arguments; with
    ``obs`` (the batch of observations they last returned), their frame stacks too."""
    if isinstance(envs, BatchedAsyncVectorEnv):
        envs.set_env_states(states, obs)
        return
    if not isinstance(envs, gym.vector.SyncVectorEnv):
        raise TypeError(f"cannot set env states of {type(envs).__name__}")
    _check_states(envs.num_envs, states, obs)
    envs._autoreset_envs[:] = _write_states(envs.envs, states, obs)
