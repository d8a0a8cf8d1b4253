"""Replay: frames stored once, n-step arithmetic, episode boundaries (termination versus
truncation), ring overwrite, frame stacking."""

from __future__ import annotations

import numpy as np
import pytest

from reach.agents.replay import ReplayBuffer


def _buf(capacity: int = 64, n_step: int = 3, num_envs: int = 1, frame_stack: int = 1) -> ReplayBuffer:
    return ReplayBuffer(capacity, (1,), np.float32, (), np.int64, num_envs, n_step, 0.5, frame_stack)


def _episode(buf: ReplayBuffer, first: float, rewards: list[float], end: str) -> None:
    """Obs values first, first+1, ...; the step leading to obs first+len ends as `end`."""
    for i, r in enumerate(rewards):
        last = i == len(rewards) - 1
        buf.add(
            np.array([[first + i]]),
            np.array([i]),
            np.array([r]),
            np.array([[first + i + 1]]),
            np.array([last and end == "terminated"]),
            np.array([last and end == "truncated"]),
        )


def _by_first_obs(buf: ReplayBuffer) -> dict[float, tuple[float, float, float]]:
    valid = np.flatnonzero(buf._valid_starts())
    b = buf._gather(valid)
    return {
        float(o[0]): (float(r), float(d), float(n[0]))
        for o, r, d, n in zip(b.obs, b.reward, b.discount, b.next_obs, strict=True)
    }


def test_n_step_hand_computed_inside_an_episode() -> None:
    buf = _buf()
    _episode(buf, 0.0, [1.0, 2.0, 4.0, 8.0, 16.0], "truncated")
    out = _by_first_obs(buf)
    # from obs 0: 1 + 0.5*2 + 0.25*4 = 3, bootstrap gamma^3 from obs 3
    assert out[0.0] == (3.0, 0.125, 3.0)
    assert out[1.0] == (2 + 0.5 * 4 + 0.25 * 8, 0.125, 4.0)


def test_termination_stops_bootstrap_and_truncation_keeps_it() -> None:
    term, trunc = _buf(), _buf()
    _episode(term, 0.0, [1.0, 1.0], "terminated")
    _episode(trunc, 0.0, [1.0, 1.0], "truncated")
    # from obs 0, the window ends with the episode after 2 steps at the final obs 2
    assert _by_first_obs(term)[0.0] == (1.5, 0.0, 2.0)
    assert _by_first_obs(trunc)[0.0] == (1.5, 0.25, 2.0)
    assert _by_first_obs(term)[1.0] == (1.0, 0.0, 2.0)
    assert _by_first_obs(trunc)[1.0] == (1.0, 0.5, 2.0)


def test_windows_never_cross_into_the_next_episode() -> None:
    buf = _buf()
    _episode(buf, 0.0, [1.0, 1.0], "truncated")  # obs 0, 1, final 2
    _episode(buf, 10.0, [5.0, 5.0, 5.0], "terminated")  # obs 10, 11, 12, final 13
    out = _by_first_obs(buf)
    assert set(out) == {0.0, 1.0, 10.0, 11.0, 12.0}, "a final observation starts no transition"
    assert out[1.0] == (1.0, 0.5, 2.0)
    assert out[10.0] == (5 + 2.5 + 1.25, 0.0, 13.0)


def test_every_frame_is_stored_once_plus_one_per_episode() -> None:
    buf = _buf(capacity=100, n_step=1)
    _episode(buf, 0.0, [0.0] * 10, "truncated")
    _episode(buf, 20.0, [0.0] * 5, "terminated")
    assert buf.steps_added == 15
    assert np.count_nonzero(buf.episode >= 0) == 15 + 2
    assert len(buf) == 15


def test_ring_overwrite_drops_broken_chains() -> None:
    buf = _buf(capacity=8, n_step=2)
    _episode(buf, 0.0, [1.0] * 20, "truncated")
    out = _by_first_obs(buf)
    # 8 slots hold obs 13..20; the oldest slot's successor is intact, but obs 20 has no action
    assert set(out) == {13.0, 14.0, 15.0, 16.0, 17.0, 18.0, 19.0}
    assert out[18.0] == (1.5, 0.25, 20.0)
    assert out[19.0] == (1.0, 0.5, 20.0)


def test_parallel_envs_keep_their_own_sequences() -> None:
    buf = ReplayBuffer(40, (1,), np.float32, (), np.int64, num_envs=2, n_step=2, gamma=0.5)
    for i in range(4):
        buf.add(
            np.array([[i], [100 + i]]),
            np.array([0, 1]),
            np.array([1.0, 2.0]),
            np.array([[i + 1], [101 + i]]),
            np.array([False, i == 1]),
            np.array([False, False]),
        )
    out = _by_first_obs(buf)
    assert out[0.0] == (1.5, 0.25, 2.0)
    assert out[100.0] == (3.0, 0.0, 102.0)  # env 1 terminated after 2 steps


def test_sampling_and_memory() -> None:
    buf = ReplayBuffer(1000, (64, 64, 3), np.uint8, (), np.int64, n_step=3)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="empty"):
        buf.sample(4, rng)
    for i in range(50):
        frame = np.full((1, 64, 64, 3), i, np.uint8)
        buf.add(frame, np.array([i % 9]), np.array([0.1]), frame + 1, np.array([False]), np.array([i == 49]))
    batch = buf.sample(32, rng)
    assert batch.obs.shape == (32, 64, 64, 3) and batch.obs.dtype == np.uint8
    assert np.all(batch.next_obs[:, 0, 0, 0].astype(int) - batch.obs[:, 0, 0, 0] <= 3)
    # one uint8 frame per slot: about half of two copies
    assert buf.nbytes < 1000 * 64 * 64 * 3 * 1.01


def test_frame_stack_stays_inside_the_episode() -> None:
    buf = _buf(frame_stack=3, n_step=1)
    _episode(buf, 0.0, [0.0] * 3, "terminated")
    _episode(buf, 10.0, [0.0] * 3, "terminated")
    valid = np.flatnonzero(buf._valid_starts())
    b = buf._gather(valid)
    stacks = {tuple(o) for o in b.obs}
    assert (10.0, 10.0, 10.0) in stacks and (10.0, 10.0, 11.0) in stacks and (10.0, 11.0, 12.0) in stacks
    assert not any(2.0 in s or 3.0 in s for s in stacks if 10.0 in s)


@pytest.mark.parametrize("length", [5, 7, 40])  # episodes shorter than the ring, and one longer
def test_frame_stacks_after_the_ring_wraps_are_the_frames_the_env_showed(length: int) -> None:
    """Once the ring has overwritten an episode's first frames, a stack must not take the
    newest frames (or a repeat of the oldest held one) for the lost ones: every sampled
    stack is the one the env showed, (v-2, v-1, v) padded with the episode's first frame."""
    buf = _buf(capacity=16, n_step=2, frame_stack=3)
    first = {}  # value -> its episode's first value
    if length < 16:
        for j in range(60 // length):
            f = 100.0 * j
            first.update({f + i: f for i in range(length + 1)})
            _episode(buf, f, [0.0] * length, "truncated")
    else:  # one episode, still running, longer than the ring
        first.update({float(i): 0.0 for i in range(length + 1)})
        for i in range(length):
            no = np.zeros(1, dtype=bool)
            buf.add(np.array([[i]]), np.array([0]), np.array([0.0]), np.array([[i + 1]]), no, no)
    assert buf.written[0] == buf.segment, "the ring has wrapped"
    batch = buf.sample(500, np.random.default_rng(0))
    for stacks in (batch.obs, batch.next_obs):
        for s in stacks:
            v = float(s[-1])
            f = first[v]
            assert tuple(s) == (max(v - 2, f), max(v - 1, f), v), f"stack {tuple(s)} was never shown"
    assert len({float(o[-1]) for o in batch.obs}) >= 9, "the other held transitions are still sampled"


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="too small"):
        ReplayBuffer(4, (1,), np.float32, (), np.int64, n_step=3)
    with pytest.raises(ValueError, match="num_envs"):
        ReplayBuffer(40, (1,), np.float32, (), np.int64, num_envs=0)


@pytest.mark.parametrize("fill", [5, 200])  # partly filled, and wrapped around
def test_state_arrays_round_trip(fill: int) -> None:
    buf = _buf(capacity=64, num_envs=2)
    for i in range(fill):
        end = i % 7 == 6
        buf.add(
            np.array([[i], [100 + i]]),
            np.array([i % 3, i % 2]),
            np.array([0.5 * i, -i]),
            np.array([[i + 1], [101 + i]]),
            np.array([end, False]),
            np.array([False, i % 11 == 10]),
        )
    arrays = buf.state_arrays()
    assert len(arrays["replay/obs"]) == int(buf.written.sum()) <= 64, "only written slots are saved"
    copy = _buf(capacity=64, num_envs=2)
    copy.load_state_arrays(arrays)
    assert _by_first_obs(copy) == _by_first_obs(buf)
    a, b = buf.sample(16, np.random.default_rng(1)), copy.sample(16, np.random.default_rng(1))
    assert np.array_equal(a.obs, b.obs) and np.array_equal(a.reward, b.reward)
    with pytest.raises(ValueError, match="capacity"):
        _buf(capacity=32, num_envs=2).load_state_arrays(arrays)


def test_labels_follow_their_frames_across_episode_ends_and_resume() -> None:
    """aux labels (here: the frame's value and its negative) stay with their frame: through
    an autoreset step that adds nothing (valid False), the ring and a state round trip."""

    def lab(x: np.ndarray) -> np.ndarray:
        return np.concatenate([x, -x], axis=1).astype(np.float32)

    buf = ReplayBuffer(40, (1,), np.float32, (), np.int64, num_envs=2, n_step=2, gamma=0.5, aux_dim=2)
    obs = np.array([[0.0], [100.0]])
    valid = np.array([True, True])
    for i in range(60):
        nxt = obs + 1
        end = np.array([i % 5 == 4, i % 7 == 6])
        buf.add(obs, np.array([0, 1]), np.zeros(2), nxt, end, np.zeros(2, bool), valid, lab(obs), lab(nxt))
        # an ended env's next step is its autoreset: a new first frame, no transition
        obs, valid = np.where(end[:, None], nxt + 1000, nxt), ~end
    b = buf._gather(np.flatnonzero(buf._valid_starts()))
    assert b.aux is not None and len(b.aux) > 20
    assert np.array_equal(b.aux, lab(b.obs)), "every sampled frame has its own labels"
    copy = ReplayBuffer(40, (1,), np.float32, (), np.int64, num_envs=2, n_step=2, gamma=0.5, aux_dim=2)
    copy.load_state_arrays(buf.state_arrays())
    a, c = buf.sample(16, np.random.default_rng(3)), copy.sample(16, np.random.default_rng(3))
    assert np.array_equal(a.aux, c.aux) and np.array_equal(a.obs, c.obs)
    assert buf.nbytes - _buf(capacity=40, num_envs=2).nbytes == 40 * 2 * 4
    with pytest.raises(ValueError, match="pass aux and next_aux"):
        buf.add(obs, np.array([0, 1]), np.zeros(2), obs, np.zeros(2, bool), np.zeros(2, bool))
    unlabelled = _buf(capacity=40, num_envs=2)
    unlabelled.add(obs, np.array([0, 1]), np.zeros(2), obs + 1, np.zeros(2, bool), np.zeros(2, bool))
    assert unlabelled.sample(4, np.random.default_rng(0)).aux is None
    with pytest.raises(ValueError, match="no aux array"):
        copy.load_state_arrays(unlabelled.state_arrays())


def test_stacks_sampled_from_single_frames_are_the_ones_the_env_showed() -> None:
    """The loop stores each step's newest frame; the replay's stacks at sample time must be
    the env's own (gymnasium's FrameStackObservation, padded with the first frame), at
    episode starts, across autoresets and for every env."""
    from reach.sim.vector import make_vector_env

    kw = {"obs_mode": "pixels", "image_size": 16, "frame_stack": 3, "max_steps": 5}
    envs = make_vector_env("reach-3dof", 2, "sync", **kw)
    buf = ReplayBuffer(400, (16, 16, 3), np.uint8, (), np.uint8, num_envs=2, n_step=1, frame_stack=3)
    seen: dict[bytes, list[np.ndarray]] = {}

    def note(stacks: np.ndarray) -> None:
        for s in stacks:
            seen.setdefault(s[..., -3:].tobytes(), []).append(s)

    obs, _ = envs.reset(seed=0)
    note(obs)
    autoreset = np.zeros(2, dtype=bool)
    rng = np.random.default_rng(1)
    for _ in range(40):
        actions = rng.integers(0, 9, 2)
        next_obs, reward, terminated, truncated, _ = envs.step(actions)
        note(next_obs)
        buf.add(obs[..., -3:], actions, reward, next_obs[..., -3:], terminated, truncated, ~autoreset)
        autoreset = terminated | truncated
        obs = next_obs
    envs.close()
    batch = buf.sample(200, rng)
    for stacks in (batch.obs, batch.next_obs):
        for s in stacks:
            shown = seen[s[..., -3:].tobytes()]
            assert any(np.array_equal(s, t) for t in shown), "a stack the env never showed"
