"""Device, thread and optimiser helpers the deep agents and the supervised fits share: the
core count, the torch device, fused Adam, target and averaged-weight updates, schedules."""

from __future__ import annotations

import torch
from torch import nn

from reach.cores import usable_cores


def pick_device(requested: str = "auto") -> torch.device:
    """CUDA when present (``auto``), else CPU; ``cpu``/``cuda`` force one."""
    if requested == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if requested not in ("cpu", "cuda"):
        raise ValueError(f"device: auto, cpu or cuda, got {requested!r}")
    if requested == "cuda" and not torch.cuda.is_available():
        raise ValueError("device: cuda requested but no CUDA device is available")
    return torch.device(requested)


def set_threads(num_envs_workers: int = 0) -> int:
    """Use the cores left after env workers (at least 1) for torch's intra-op threads
    (:func:`usable_cores`)."""
    threads = max(1, usable_cores() - num_envs_workers)
    torch.set_num_threads(threads)
    return threads


def linear_schedule(start: float, end: float, frac: float) -> float:
    """``start`` moved linearly to ``end`` as ``frac`` goes from 0 to 1, ``end`` after that
    (the agents' exploration and step-size schedules)."""
    return start + min(1.0, frac) * (end - start)


@torch.no_grad()
def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """Polyak averaging: ``target = (1 - tau) * target + tau * source`` (tau 1: hard copy)."""
    targets, sources = list(target.parameters()), list(source.parameters())
    if len(targets) != len(sources):
        raise ValueError(f"soft_update: {len(targets)} target parameters for {len(sources)} source ones")
    torch._foreach_lerp_(targets, sources, tau)  # one call for all tensors: no per-tensor dispatch


def update_average(average: nn.Module, source: nn.Module, tau: float, updates: int) -> None:
    """The agents' averaged greedy weights (``ema_tau``) after their ``updates``-th update:
    :func:`soft_update` by ``max(tau, 1 / updates)``, a plain mean of every update so far until
    ``1 / updates`` falls to ``tau``, an exponential average after that."""
    soft_update(average, source, max(tau, 1.0 / updates))


def adam(params, lr: float) -> torch.optim.Adam:
    """Adam with the fused kernel (CPU and CUDA): one pass over all parameters per step.

    The default single-tensor Adam dispatches about ten small ops per parameter tensor;
    on a CPU that costs more than the backward pass of networks this small.
    """
    return torch.optim.Adam(params, lr=lr, fused=True)
