"""The distilled pixel student: a policy that acts from camera images alone, through the
action head of a :class:`reach.agents.perception.PerceptionNet` or of a
:class:`reach.agents.heatmaps.HeatmapNet` (which is also told the target's colour, as the
task names it), trained by imitation of a teacher that sees the true state
(:mod:`reach.training.distill`)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from reach.agents.heatmaps import HeatmapConfig, HeatmapNet
from reach.agents.perception import PerceptionConfig, PerceptionNet


def build_network(kwargs: dict[str, Any]) -> Any:
    """The network of :func:`reach.agents.transfer.network_arguments`: a
    :class:`PerceptionNet`, or a :class:`reach.agents.heatmaps.HeatmapNet`."""
    if kwargs.get("network") == "heatmaps":
        shape = HeatmapConfig(tuple(kwargs.get("channels", HeatmapConfig.channels)))
        return HeatmapNet(kwargs["image_size"], kwargs["n_joints"], shape, actions=kwargs.get("actions", 0))
    perception = {**kwargs["perception"], "channels": tuple(kwargs["perception"]["channels"])}
    return PerceptionNet(
        kwargs["image_size"], kwargs["n_joints"], PerceptionConfig(**perception), kwargs["actions"]
    )


class StudentPolicy:
    """Greedy actions of a perception network's action head: the argmax of its logits for
    discrete actions, the tanh of its outputs for continuous ones. The named keypoints of
    the last image are kept (``last_keypoints``) for the perception error, and a
    :class:`PerceptionNet`'s state estimate (``last_estimate``)."""

    def __init__(self, net: Any, discrete: bool) -> None:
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
    def act(self, obs: np.ndarray, colors: np.ndarray | None = None) -> np.ndarray:
        """Actions for a batch of uint8 images ``(B, H, W, 3)``, with their target colours
        ``(B, 3)`` for a heatmaps network."""
        images = torch.as_tensor(obs)
        if isinstance(self.net, PerceptionNet):
            estimate, out, points = self.net(images)
            self.last_estimate = estimate[-1].double().numpy()
            self.last_keypoints = self.net.to_pixels(points[-1, : self.net.named].numpy())
        else:
            if colors is None:
                raise ValueError("a heatmaps student is told the target's colour; none was given")
            _, cells, out = self.net.act_outputs(images, torch.as_tensor(colors, dtype=torch.float32))
            self.last_keypoints = self.net.to_pixels(cells[-1])
        if self.discrete:
            return out.argmax(dim=1).numpy().astype(np.int64)
        return torch.tanh(out).numpy().astype(np.float32)

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        """One action from one image; of ``info`` only the target's colour is read."""
        colors = None
        if not isinstance(self.net, PerceptionNet):
            colors = np.asarray(info["target_color"], dtype=np.float32)[None]
        return self.act(np.asarray(obs)[None], colors)[0]
