"""scripts/average_checkpoints.py: the mean of a run's last K periodic DQN or DDPG checkpoints."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import torch

from reach.runs.checkpoint import load_checkpoint, save_checkpoint

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "average_checkpoints.py"


def _script():
    spec = importlib.util.spec_from_file_location("average_checkpoints", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(tmp_path: Path) -> Path:
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    for step in (5, 10, 20, 100):  # 100 sorts after 20 by number, before it by name
        q = {"w": torch.full((2,), float(step)), "count": torch.tensor([step])}
        save_checkpoint(
            {"agent_state": {"q": q, "step": step}, "step": step}, run / "checkpoints" / f"step_{step}.pt"
        )
    save_checkpoint({"agent_state": {"q": {}}, "step": 0}, run / "checkpoints" / "latest.pt")
    return run


def test_the_last_k_online_networks_are_averaged_into_the_newest_checkpoint(tmp_path: Path) -> None:
    mod = _script()
    run = _run(tmp_path)
    out = tmp_path / "avg.pt"
    assert mod.main([str(run), "3", str(out)]) == 0
    saved = load_checkpoint(out)
    torch.testing.assert_close(saved["agent_state"]["q"]["w"], torch.full((2,), (10 + 20 + 100) / 3))
    assert saved["agent_state"]["q"]["count"].tolist() == [100]  # integers are the newest's
    assert saved["step"] == 100
    before = out.read_bytes()
    assert mod.main([str(run), "2", str(out)]) == 2  # an existing file is never overwritten
    assert out.read_bytes() == before
    for k in ("0", "5"):
        assert mod.main([str(run), k, str(tmp_path / f"k{k}.pt")]) == 2
        assert not (tmp_path / f"k{k}.pt").exists()


def test_in_a_run_with_averaged_weights_the_mean_replaces_them(tmp_path: Path) -> None:
    mod = _script()
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    for step in (1, 2):
        state = {"q": {"w": torch.full((2,), float(step))}, "q_ema": {"w": torch.zeros(2)}}
        save_checkpoint({"agent_state": state, "step": step}, run / "checkpoints" / f"step_{step}.pt")
    payload, _ = mod.average_last(run, 1)
    torch.testing.assert_close(payload["agent_state"]["q_ema"]["w"], torch.full((2,), 2.0))
    payload, _ = mod.average_last(run, 2)
    torch.testing.assert_close(payload["agent_state"]["q_ema"]["w"], torch.full((2,), 1.5))


def test_ddpg_encoder_and_actor_are_averaged_and_replace_the_averaged_policy(tmp_path: Path) -> None:
    mod = _script()
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    for step in (1, 2, 3):
        state = {
            "encoder": {"w": torch.full((2,), float(step))},
            "actor": {"b": torch.full((1,), 10.0 * step)},
            "critic": {"c": torch.full((1,), float(step))},
            "policy_ema": {"encoder.w": torch.zeros(2), "actor.b": torch.zeros(1)},
        }
        save_checkpoint({"agent_state": state, "step": step}, run / "checkpoints" / f"step_{step}.pt")
    payload, _ = mod.average_last(run, 2)
    agent = payload["agent_state"]
    torch.testing.assert_close(agent["encoder"]["w"], torch.full((2,), 2.5))
    torch.testing.assert_close(agent["actor"]["b"], torch.full((1,), 25.0))
    torch.testing.assert_close(agent["critic"]["c"], torch.full((1,), 3.0))  # not the policy: the newest
    assert set(agent["policy_ema"]) == {"encoder.w", "actor.b"}
    torch.testing.assert_close(agent["policy_ema"]["encoder.w"], torch.full((2,), 2.5))
    torch.testing.assert_close(agent["policy_ema"]["actor.b"], torch.full((1,), 25.0))


def test_a_checkpoint_of_another_agent_is_refused(tmp_path: Path) -> None:
    mod = _script()
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    save_checkpoint({"agent_state": {"actor": {}}, "step": 1}, run / "checkpoints" / "step_1.pt")
    with pytest.raises(mod.CheckpointError, match="neither a DQN nor a DDPG checkpoint"):
        mod.average_last(run, 1)
