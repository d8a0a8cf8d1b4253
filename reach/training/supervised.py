"""Labelled frames for supervised learning: rendered camera images with the simulator's state
and a teacher's action for each, collected in parallel worker processes.

Two drivers, one worker (:func:`collect_chunk`):

- the teacher drives (perception data, the behaviour-cloning start): each episode is played
  in a state env by the teacher (with a share ``explore`` of uniform random actions, so the
  frames also show states off the teacher's path), then replayed and only the kept frames
  are rendered;
- the student drives (DAgger): a pixel env, the student acting on its own images (the
  teacher's action taken instead with probability ``beta``), every visited frame labelled
  with the teacher's action on the true state.

Frames arrive in chunks of :data:`CHUNK` episodes and are copied into one preallocated
uint8 array as each chunk finishes; the chunk's own copy is dropped then. A chunk is a pure
function of its seeds, so the frames are the same for any number of workers.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reach.lifetime import die_with_parent
from reach.vision.synthetic import keypoint_pixels

CHUNK = 20
"""Episodes per worker task."""
SUPERVISED_SEED_LOW = 2**31
"""Episodes of supervised data draw their reset seeds from ``[2**31, 2**32)``."""


@dataclass
class Frames:
    """Labelled frames: images ``(N, H, W, 3)`` uint8, true states ``(N, 2n + 4)``, the
    teacher's actions (``(N,)`` ints or ``(N, n)`` floats), each frame's episode index, the
    pixel positions ``(N, n + 2, 2)`` (x right, y down) of the arm's joints, fingertip and
    the target in the frame's camera, per episode whether it succeeded, and each frame's
    target colour."""

    images: np.ndarray
    states: np.ndarray
    actions: np.ndarray
    episode: np.ndarray
    pixels: np.ndarray
    success: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    colors: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.float32))
    """Each frame's target colour as the task names it (``info["target_color"]``)."""

    def __len__(self) -> int:
        return len(self.images)

    def extend(self, other: Frames) -> Frames:
        """These frames followed by ``other``'s (episode indices of ``other`` shifted on)."""
        offset = int(self.episode.max()) + 1 if len(self) else 0
        return Frames(
            np.concatenate([self.images, other.images]),
            np.concatenate([self.states, other.states]),
            np.concatenate([self.actions, other.actions]),
            np.concatenate([self.episode, other.episode + offset]),
            np.concatenate([self.pixels, other.pixels]),
            np.concatenate([self.success, other.success]),
            np.concatenate([self.colors, other.colors]),
        )


@dataclass(frozen=True)
class Chunk:
    """One worker task: episodes on ``seeds`` in ``domain`` of ``task``."""

    task: str
    env_kwargs: dict[str, Any]
    seeds: tuple[int, ...]
    frames: int
    """Frames kept per episode (fewer when an episode is shorter)."""
    explore: float
    rng_seed: int
    teacher: str = "oracle"
    """``--transfer.teacher``: ``oracle`` or a state-observation run directory."""
    student: tuple[dict[str, Any], dict[str, Any]] | None = None
    """The driving student's network (constructor arguments, state dict), or the teacher."""
    beta: float = 0.0
    """With a student: the chance that the teacher's action is taken at a step."""


_CACHE: dict[str, Any] = {}


def _cached(key: str, build: Callable[[], Any]) -> Any:
    if key not in _CACHE:
        _CACHE[key] = build()
    return _CACHE[key]


def _random_action(env: Any, rng: np.random.Generator) -> Any:
    space = env.action_space
    if hasattr(space, "n"):
        return int(rng.integers(int(space.n)))
    return rng.uniform(-1.0, 1.0, size=space.shape).astype(np.float32)


def _chunk_env(chunk: Chunk) -> Any:
    """The worker's env for a chunk (kept between chunks): a state env that renders on
    demand for the teacher's episodes, a pixel env for the student's."""
    from reach.sim import make_env

    kwargs = chunk.env_kwargs
    key = repr((chunk.task, sorted(kwargs.items()), chunk.student is None))
    if chunk.student is None:
        extra = {"obs_mode": "state", "render_mode": "rgb_array"}
    else:
        extra = {"obs_mode": "pixels"}
    return _cached(key, lambda: make_env(chunk.task, **{**kwargs, **extra}))


def _render_kept(
    env: Any, seed: int, actions: list[Any], keep: np.ndarray, images: np.ndarray, n: int
) -> int:
    """Replay a teacher's episode, rendering only its kept frames into ``images[n:]``;
    returns the next free index."""
    env.reset(seed=seed)
    wanted = set(keep.tolist())
    for i in range(int(keep[-1]) + 1):
        if i in wanted:
            images[n] = env.render()
            n += 1
        if i < keep[-1]:
            env.step(actions[i])
    return n


def collect_chunk(chunk: Chunk) -> Frames:
    """The labelled frames of one chunk (runs in a worker; see the module)."""
    import reach  # noqa: F401  (GL backend in a spawned worker)
    from reach.agents.teachers import state_of_info
    from reach.runs.teachers import load_teacher

    kwargs = chunk.env_kwargs
    teach = load_teacher(chunk.teacher, chunk.task, kwargs["action_mode"])
    rng = np.random.default_rng(chunk.rng_seed)
    env = _chunk_env(chunk)
    size = kwargs["image_size"]
    cap = len(chunk.seeds) * chunk.frames
    images = np.empty((cap, size, size, 3), dtype=np.uint8)
    states, labels, owners, successes, pixels, colors = [], [], [], [], [], []
    policy = None if chunk.student is None else _student_policy(chunk.student)
    kept_shape = (env.unwrapped.physics.n_joints + 2, 2)
    n = 0
    for e, seed in enumerate(chunk.seeds):
        obs, info = env.reset(seed=int(seed))
        seen_states, seen_labels, seen_images, seen_pixels, actions = [], [], [], [], []
        done = False
        while not done:
            state = state_of_info(info)
            seen_pixels.append(keypoint_pixels(env))
            label = teach(state[None])[0]
            seen_states.append(state)
            seen_labels.append(label)
            if policy is not None:
                seen_images.append(obs)
                action = label if rng.random() < chunk.beta else policy(obs, info)
            else:
                action = _random_action(env, rng) if rng.random() < chunk.explore else label
            actions.append(action)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        successes.append(bool(info["success"]))
        keep = np.sort(rng.choice(len(seen_states), size=min(chunk.frames, len(seen_states)), replace=False))
        if policy is not None:
            for i in keep:
                images[n] = seen_images[i]
                n += 1
        else:
            n = _render_kept(env, int(seed), actions, keep, images, n)
        states.extend(seen_states[i] for i in keep)
        labels.extend(seen_labels[i] for i in keep)
        pixels.extend(seen_pixels[i] for i in keep)
        owners.extend([e] * len(keep))
        colors.extend([info["target_color"]] * len(keep))  # one room per episode
    return Frames(
        images[:n],
        np.array(states, dtype=np.float32),
        np.array(labels),
        np.array(owners),
        np.array(pixels, dtype=np.float32).reshape(-1, *kept_shape),
        np.array(successes),
        np.array(colors, dtype=np.float32).reshape(-1, 3),
    )


def _student_policy(
    student: tuple[dict[str, Any], dict[str, Any]],
) -> Callable[[np.ndarray, dict[str, Any]], Any]:
    """The greedy action function ``(obs, info)`` of a student network (one torch thread per
    worker); of ``info`` it reads the target's colour alone."""
    import torch

    from reach.agents.student import StudentPolicy

    torch.set_num_threads(1)
    policy = StudentPolicy.from_state(*student)
    return policy


def collect_frames(
    task: str,
    env_kwargs: dict[str, Any],
    seeds: Sequence[int],
    frames: int,
    explore: float,
    rng_seed: int,
    workers: int,
    teacher: str = "oracle",
    student: tuple[dict[str, Any], dict[str, Any]] | None = None,
    beta: float = 0.0,
    done: Callable[[int], None] = lambda n: None,
) -> Frames:
    """Labelled frames of episodes on ``seeds`` (see the module), ``frames`` kept per
    episode, in ``workers`` processes (in this one for 1); ``done(episodes)`` as chunks
    finish. The result is the same for any number of workers."""
    seeds = [int(s) for s in seeds]
    size = int(env_kwargs["image_size"])
    sequence = np.random.SeedSequence(rng_seed)
    chunks = [
        Chunk(task, env_kwargs, tuple(seeds[i : i + CHUNK]), frames, explore, int(s), teacher, student, beta)
        for i, s in zip(
            range(0, len(seeds), CHUNK), sequence.generate_state(len(seeds) // CHUNK + 1), strict=False
        )
    ]
    images = np.empty((len(seeds) * frames, size, size, 3), dtype=np.uint8)
    parts: list[Frames] = []
    n = 0

    def put(part: Frames, count: int) -> None:
        nonlocal n
        images[n : n + len(part)] = part.images
        n += len(part)
        part.images = part.images[:0]  # the chunk's copy is dropped; the frames live in ``images``
        parts.append(part)
        done(count)

    if workers <= 1:
        import torch

        threads = torch.get_num_threads()
        try:
            for chunk in chunks:
                put(collect_chunk(chunk), len(chunk.seeds))
        finally:  # a student or learned teacher sets one thread, as in a worker; the fits keep theirs
            torch.set_num_threads(threads)
    else:
        spawn = mp.get_context("spawn")
        pool = ProcessPoolExecutor(workers, mp_context=spawn, initializer=die_with_parent)
        try:
            futures = [pool.submit(collect_chunk, chunk) for chunk in chunks]
            for future, chunk in zip(futures, chunks, strict=True):  # in order: placement fixed
                put(future.result(), len(chunk.seeds))
        finally:  # on a stop, the chunks not yet started are dropped, not rendered
            pool.shutdown(wait=True, cancel_futures=True)
    offsets = np.cumsum([0] + [len(c.seeds) for c in chunks[:-1]])
    return Frames(
        images[:n],
        np.concatenate([p.states for p in parts]),
        np.concatenate([p.actions for p in parts]),
        np.concatenate([p.episode + o for p, o in zip(parts, offsets, strict=True)]),
        np.concatenate([p.pixels for p in parts]),
        np.concatenate([p.success for p in parts]),
        np.concatenate([p.colors for p in parts]),
    )


def episode_seeds_for(rng_seed: int, episodes: int, stream: int) -> np.ndarray:
    """Reset seeds of ``episodes`` supervised episodes, from ``[2**31, 2**32)`` (apart from the
    training resets and ``reach train``'s evaluation seeds), drawn from ``(rng_seed, stream)``."""
    rng = np.random.default_rng([rng_seed, stream])
    return rng.integers(SUPERVISED_SEED_LOW, 2**32, size=episodes)
