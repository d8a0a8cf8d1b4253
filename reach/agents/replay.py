"""Replay memory that stores every frame once, for any number of parallel envs.

Each env owns a contiguous segment of a preallocated ring. A segment holds the sequence
of observations as they arrive; the transition that starts at slot ``t`` has its next
observation in slot ``t + 1``. When an episode ends, its final observation takes one slot
of its own (flagged: no action leaves it) and the next episode starts in the slot after:
one extra frame per episode instead of a second copy of every frame (SB3's
``ReplayBuffer`` keeps ``observations`` and ``next_observations``).

Termination and truncation stay distinct: an n-step target stops at the first episode
end inside its window, and bootstraps from the observation there unless the episode
*terminated* (the bug class of SB3 #934 and CleanRL #460: a time-limit end is not a
terminal state). Frame stacking, if used, happens at sample time and never reaches into
the previous episode, nor back across the ring's write point (an overwritten frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class Batch:
    """Sampled n-step transitions (NumPy; the agent moves them to its device)."""

    obs: np.ndarray
    """``(B, *obs_shape)``; uint8 images stay uint8."""
    action: np.ndarray
    """``(B,)`` int64 or ``(B, action_dim)`` float32."""
    reward: np.ndarray
    """``(B,)`` float32: ``sum_i gamma^i r_{t+i}`` up to the window end or episode end."""
    discount: np.ndarray
    """``(B,)`` float32: ``gamma^k`` for the k steps summed, 0 where the episode terminated."""
    next_obs: np.ndarray
    """``(B, *obs_shape)``: the observation to bootstrap from."""
    aux: np.ndarray | None = None
    """``(B, aux_dim)`` float32 labels of ``obs`` (e.g. the simulator's fingertip and target
    positions) when the buffer keeps them, else None."""


OBS_ONLY, STEP, TERMINATED, TRUNCATED = 0, 1, 2, 3


class ReplayBuffer:
    """Preallocated n-step replay.

    Args:
        capacity: total slots (frames) across all envs.
        obs_shape: shape of one observation, e.g. ``(64, 64, 3)``.
        obs_dtype: ``np.uint8`` for images, ``np.float32`` for vectors.
        action_shape: ``()`` for discrete actions, ``(n,)`` for continuous ones.
        action_dtype: ``np.int64`` or ``np.float32``.
        num_envs: envs writing in parallel (each gets ``capacity // num_envs`` slots).
        n_step: transitions span up to this many steps.
        gamma: discount of the n-step sums.
        frame_stack: observations stacked on the last axis at sample time (1: none).
        aux_dim: float32 labels kept per frame (0: none), returned as ``Batch.aux`` for the
            sampled observations: training targets that only a simulator knows, such as
            positions for an auxiliary loss.
    """

    def __init__(
        self,
        capacity: int,
        obs_shape: tuple[int, ...],
        obs_dtype: np.dtype | type,
        action_shape: tuple[int, ...],
        action_dtype: np.dtype | type,
        num_envs: int = 1,
        n_step: int = 1,
        gamma: float = 0.99,
        frame_stack: int = 1,
        aux_dim: int = 0,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}")
        if n_step < 1 or frame_stack < 1:
            raise ValueError("n_step and frame_stack must be at least 1")
        if aux_dim < 0:
            raise ValueError(f"aux_dim must be >= 0, got {aux_dim}")
        seg = capacity // num_envs
        if seg < n_step + 2:
            raise ValueError(f"capacity {capacity} is too small for {num_envs} envs and n_step {n_step}")
        self.num_envs, self.segment, self.capacity = num_envs, seg, seg * num_envs
        self.n_step, self.gamma, self.frame_stack = n_step, gamma, frame_stack
        self.obs_shape = tuple(obs_shape)
        self.obs = np.zeros((self.capacity, *obs_shape), dtype=obs_dtype)
        self.aux_dim = aux_dim
        self.aux = np.zeros((self.capacity, aux_dim), dtype=np.float32) if aux_dim else None
        self.action = np.zeros((self.capacity, *action_shape), dtype=action_dtype)
        self.reward = np.zeros(self.capacity, dtype=np.float32)
        # What left each slot: OBS_ONLY (a final or the newest frame), STEP (the episode went
        # on), TERMINATED or TRUNCATED. One byte instead of three flags.
        self.kind = np.zeros(self.capacity, dtype=np.uint8)
        # Episode id per slot (-1: empty); a chain t, t+1, ... is usable only within one id.
        self.episode = np.full(self.capacity, -1, dtype=np.int32)
        self.written = np.zeros(num_envs, dtype=np.int64)  # slots ever written per env (capped)
        self.cursor = np.full(num_envs, -1, dtype=np.int64)  # slot of each env's current obs
        self._next_episode = 0
        self._current_episode = np.full(num_envs, -1, dtype=np.int64)
        self.steps_added = 0

    # -- memory ---------------------------------------------------------------------------------
    @property
    def nbytes(self) -> int:
        """Bytes held by the preallocated arrays."""
        return int(sum(getattr(self, name).nbytes for name in self._arrays))

    # -- exact resume -------------------------------------------------------------------------
    @property
    def _arrays(self) -> tuple[str, ...]:
        return ("obs", "action", "reward", "kind", "episode") + (("aux",) if self.aux_dim else ())

    def _written_rows(self, written: np.ndarray) -> np.ndarray:
        """Slots holding data: each env's segment fills from its start before it wraps."""
        return np.concatenate(
            [np.arange(e * self.segment, e * self.segment + written[e]) for e in range(self.num_envs)]
        )

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The written slots and the write positions as plain arrays (for an ``.npz``)."""
        rows = self._written_rows(self.written)
        out = {f"replay/{name}": getattr(self, name)[rows] for name in self._arrays}
        out["replay/written"] = self.written.copy()
        out["replay/cursor"] = self.cursor.copy()
        out["replay/current_episode"] = self._current_episode.copy()
        counters = [self._next_episode, self.steps_added, self.capacity]
        out["replay/counters"] = np.array(counters, dtype=np.int64)
        return out

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_arrays` output into a buffer of the same shape and capacity."""
        next_episode, steps_added, capacity = (int(v) for v in arrays["replay/counters"])
        written = np.asarray(arrays["replay/written"], dtype=np.int64)
        if capacity != self.capacity or written.shape != self.written.shape:
            raise ValueError(
                f"replay state: saved for capacity {capacity} x {len(written)} envs, "
                f"this buffer is {self.capacity} x {self.num_envs}"
            )
        rows = self._written_rows(written)
        for name in self._arrays:
            target = getattr(self, name)
            if f"replay/{name}" not in arrays:
                raise ValueError(f"replay state: no {name} array (saved by a buffer without it)")
            values = arrays[f"replay/{name}"]
            if values.shape[1:] != target.shape[1:] or values.dtype != target.dtype:
                raise ValueError(f"replay state: {name} has shape/dtype {values.shape}/{values.dtype}")
            target[rows] = values
        self.written[:] = written
        self.cursor[:] = arrays["replay/cursor"]
        self._current_episode[:] = arrays["replay/current_episode"]
        self._next_episode, self.steps_added = next_episode, steps_added

    # -- writing --------------------------------------------------------------------------------
    def _slot(self, env: int, offset: int) -> int:
        return env * self.segment + int(offset) % self.segment

    def _advance(self, env: int) -> int:
        base = env * self.segment
        cur = self.cursor[env]
        nxt = base if cur < 0 else self._slot(env, cur - base + 1)
        self.cursor[env] = nxt
        self.written[env] = min(self.segment, self.written[env] + 1)
        return nxt

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        valid: np.ndarray | None = None,
        aux: np.ndarray | None = None,
        next_aux: np.ndarray | None = None,
    ) -> None:
        """Record one step of every env (arrays with a leading ``num_envs`` axis).

        ``next_obs`` is the observation the action led to: for an episode that just ended,
        its *final* observation (not the reset one). ``valid`` masks out envs whose step was
        a vector env's autoreset (no transition happened there). ``aux`` and ``next_aux`` are
        the labels of ``obs`` and ``next_obs``, required when the buffer has ``aux_dim``.
        """
        if self.aux_dim and (aux is None or next_aux is None):
            raise ValueError(f"this replay keeps {self.aux_dim} labels per frame: pass aux and next_aux")
        for e in range(self.num_envs):
            if valid is not None and not valid[e]:
                continue
            if self._current_episode[e] < 0:  # a new episode starts with obs
                self._current_episode[e] = self._next_episode
                self._next_episode += 1
                t = self._advance(e)
                self._write_obs(t, obs[e], e, None if aux is None else aux[e])
            t = int(self.cursor[e])
            self.action[t] = action[e]
            self.reward[t] = reward[e]
            self.kind[t] = TERMINATED if terminated[e] else TRUNCATED if truncated[e] else STEP
            self._write_obs(self._advance(e), next_obs[e], e, None if next_aux is None else next_aux[e])
            if terminated[e] or truncated[e]:
                self._current_episode[e] = -1
            self.steps_added += 1

    def _write_obs(self, t: int, obs: np.ndarray, env: int, aux: np.ndarray | None) -> None:
        self.obs[t] = obs
        if self.aux is not None:
            self.aux[t] = aux
        self.kind[t] = OBS_ONLY
        self.episode[t] = self._current_episode[env]

    def __len__(self) -> int:
        """Usable transitions (slots with an action whose next frame is still held); O(capacity)."""
        return int(np.count_nonzero(self._valid_starts()))

    def _is_valid(self, t: np.ndarray) -> np.ndarray:
        seg = self.segment
        env, off = t // seg, t % seg
        nxt = env * seg + (off + 1) % seg
        ok = (self.kind[t] != OBS_ONLY) & (self.episode[nxt] == self.episode[t]) & (self.episode[t] >= 0)
        if self.frame_stack > 1:
            # Once a segment has wrapped, its oldest frames lost their predecessors: a stack
            # for one of the first frame_stack - 1 slots after the write point would take the
            # newest frames in their place (or pad with a frame the env never showed twice).
            # Those few starts are not sampled, unless their episode begins after the oldest
            # slot (then the stack ends at that episode's first frame, as the env's did).
            oldest_off = (self.cursor[env] + 1 - env * seg) % seg
            lost = (self.written[env] == seg) & ((off - oldest_off) % seg < self.frame_stack - 1)
            ok &= ~(lost & (self.episode[env * seg + oldest_off] == self.episode[t]))
        return ok

    def _valid_starts(self) -> np.ndarray:
        return self._is_valid(np.arange(self.capacity))

    def can_sample(self, batch_size: int) -> bool:
        """Whether at least ``batch_size`` transitions have been added (O(1))."""
        return self.steps_added >= batch_size

    # -- sampling -------------------------------------------------------------------------------
    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """``batch_size`` n-step transitions drawn uniformly from the usable ones.

        Candidates are drawn from the written slots and the few unusable ones (final
        observations, each env's newest frame) redrawn: O(batch), not O(capacity).
        """
        if batch_size < 1:
            raise ValueError(f"batch_size must be at least 1, got {batch_size}")
        total = int(self.written.sum())
        if self.steps_added == 0 or total == 0:
            raise ValueError("replay is empty: add transitions before sampling")
        start = np.empty(batch_size, dtype=np.int64)
        todo = np.arange(batch_size)
        cum = np.cumsum(self.written)
        for _ in range(64):
            k = rng.integers(total, size=len(todo))
            env = np.searchsorted(cum, k, side="right")
            offset = k - (cum[env] - self.written[env])
            cand = env * self.segment + offset
            ok = self._is_valid(cand)
            start[todo[ok]] = cand[ok]
            todo = todo[~ok]
            if len(todo) == 0:
                return self._gather(start)
        valid = np.flatnonzero(self._valid_starts())  # pathological: almost nothing usable
        if len(valid) == 0:
            raise ValueError("replay holds no usable transition yet")
        start[todo] = valid[rng.integers(len(valid), size=len(todo))]
        return self._gather(start)

    def _gather(self, start: np.ndarray) -> Batch:
        seg = self.segment
        base = (start // seg) * seg
        off = start - base
        reward = np.zeros(len(start), dtype=np.float64)
        discount = np.ones(len(start), dtype=np.float64)
        alive = np.ones(len(start), dtype=np.bool_)  # still inside the window and episode
        last = start.copy()  # slot of the observation to bootstrap from
        for k in range(self.n_step):
            t = base + (off + k) % seg
            kind = self.kind[t]
            usable = alive & (kind != OBS_ONLY) & (self.episode[t] == self.episode[start])
            nxt = base + (off + k + 1) % seg
            usable &= self.episode[nxt] == self.episode[start]
            reward += np.where(usable, discount * self.reward[t], 0.0)
            discount = np.where(usable, discount * self.gamma, discount)
            last = np.where(usable, nxt, last)
            discount = np.where(usable & (kind == TERMINATED), 0.0, discount)
            alive = usable & (kind == STEP)
        return Batch(
            obs=self._stacked(start),
            action=self.action[start],
            reward=reward.astype(np.float32),
            discount=discount.astype(np.float32),
            next_obs=self._stacked(last),
            aux=None if self.aux is None else self.aux[start],
        )

    def _stacked(self, slots: np.ndarray) -> np.ndarray:
        """The observations at ``slots`` with their ``frame_stack - 1`` predecessors in the
        same episode, oldest first, side by side on the last axis."""
        if self.frame_stack == 1:
            return self.obs[slots]
        seg, k = self.segment, self.frame_stack
        base = (slots // seg) * seg
        levels = [slots]  # newest first
        current = slots
        for _ in range(k - 1):
            prev = base + (current - base - 1) % seg
            # Stay on the episode's first frame rather than reach into another episode.
            same = (self.episode[prev] == self.episode[slots]) & (prev != slots)
            current = np.where(same, prev, current)
            levels.append(current)
        frames = [self.obs[idx] for idx in reversed(levels)]
        if self.obs.ndim == 4 and self.obs.dtype == np.uint8:
            # OpenCV's channel merge of the frames as (B * H, W, C) images: faster than
            # np.concatenate(axis=-1), whose copy is byte-wise and strided (BENCHMARKS.md has
            # the measurement). The same bytes.
            b, h, w, c = frames[0].shape
            return cv2.merge([f.reshape(b * h, w, c) for f in frames]).reshape(b, h, w, c * k)
        return np.concatenate(frames, axis=-1)
