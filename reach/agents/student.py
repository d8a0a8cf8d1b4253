"""The distilled pixel student: a policy that acts from camera images alone, through the
action head of a :class:`reach.agents.perception.PerceptionNet`, trained by imitation of a
teacher that sees the true state (:mod:`reach.training.distill`)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from reach.agents.perception import PerceptionConfig, PerceptionNet


def build_network(kwargs: dict[str, Any]) -> Any:
    """The network of :func:`reach.agents.transfer.network_arguments`: a
    :class:`PerceptionNet`, or a :class:`reach.agents.heatmaps.HeatmapNet`."""
    if kwargs.get("network") == "heatmaps":
        from reach.agents.heatmaps import HeatmapNet

        return HeatmapNet(kwargs["image_size"], kwargs["n_joints"])
    perception = {**kwargs["perception"], "channels": tuple(kwargs["perception"]["channels"])}
    return PerceptionNet(
        kwargs["image_size"], kwargs["n_joints"], PerceptionConfig(**perception), kwargs["actions"]
    )


class StudentPolicy:
    """Greedy actions of a perception network's action head: the argmax of its logits for
    discrete actions, the tanh of its outputs for continuous ones. Its state head's
    estimate and named keypoints of the last image are kept (``last_estimate``,
    ``last_keypoints``) for the perception error."""

    def __init__(self, net: PerceptionNet, discrete: bool) -> None:
        if net.action_head is None:
            raise ValueError("the student acts through an action head; this network has none")
        self.net, self.discrete = net.eval(), discrete
        self.last_estimate: np.ndarray | None = None
        self.last_keypoints: np.ndarray | None = None

    @classmethod
    def from_state(cls, kwargs: dict[str, Any], state: dict[str, Any]) -> StudentPolicy:
        """A student from :func:`reach.agents.transfer.network_arguments` and a state dict."""
        net = build_network(kwargs)
        net.load_state_dict(state)
        return cls(net, kwargs["discrete"])

    @torch.no_grad()
    def act(self, obs: np.ndarray, eval_mode: bool = True) -> np.ndarray:
        """Actions for a batch of uint8 images ``(B, H, W, 3)``."""
        estimate, out, points = self.net(torch.as_tensor(obs))
        self.last_estimate = estimate[-1].double().numpy()
        self.last_keypoints = self.net.to_pixels(points[-1, : self.net.named].numpy())
        if self.discrete:
            return out.argmax(dim=1).numpy().astype(np.int64)
        return torch.tanh(out).numpy().astype(np.float32)

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        return self.act(np.asarray(obs)[None])[0]
