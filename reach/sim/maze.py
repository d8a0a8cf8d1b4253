"""The seed report's grid maze as a gymnasium env (``reach/Maze-v0``).

An explorer starts in a corner; entering heaven pays +1 and ends the episode, entering a
hell pays -1 and ends it; every other move pays 0. Moves into a wall leave the explorer
where it is. Layouts:

- ``report`` (4x4, the report's figure): start top-left, hells at (col 2, row 1) and
  (col 1, row 2), heaven at (2, 2). Every shortest safe path (6 moves) passes next to a hell.
- ``cliff`` (4x10): start bottom-left, heaven bottom-right, hells along the bottom row
  between them. The shortest path runs along the hells; a safer one keeps a row away.
  This is the layout on which Sarsa and Q-learning learn different paths.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from reach.sim.registry import refuse_unknown

ACTIONS = ("up", "down", "left", "right")
_MOVES = {0: (0, -1), 1: (0, 1), 2: (-1, 0), 3: (1, 0)}


@dataclass(frozen=True)
class MazeLayout:
    """A grid: ``(col, row)`` cells, row 0 at the top."""

    width: int
    height: int
    start: tuple[int, int]
    heaven: tuple[int, int]
    hells: tuple[tuple[int, int], ...]


LAYOUTS: dict[str, MazeLayout] = {
    "report": MazeLayout(4, 4, start=(0, 0), heaven=(2, 2), hells=((2, 1), (1, 2))),
    "cliff": MazeLayout(10, 4, start=(0, 3), heaven=(9, 3), hells=tuple((c, 3) for c in range(1, 9))),
}


class MazeEnv(gym.Env):
    """Grid maze with a heaven and hells.

    Args:
        layout: ``report`` or ``cliff`` (see the module docstring).
        max_steps: episode cap (``truncated``); the report's maze has none, so the default
            is generous.
        render_mode: ``None`` or ``rgb_array`` (cells of 40 pixels).

    Observations are the cell index ``row * width + col`` (``Discrete``); actions are
    up, down, left, right.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}
    CELL = 40

    def __init__(self, layout: str = "report", max_steps: int = 1000, render_mode: str | None = None):
        if layout not in LAYOUTS:
            raise refuse_unknown("maze layout", layout, list(LAYOUTS))
        if max_steps < 1:
            raise ValueError(f"max_steps must be at least 1, got {max_steps}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.layout = LAYOUTS[layout]
        self.layout_name = layout
        self.max_steps = max_steps
        self.render_mode = render_mode
        self.observation_space = spaces.Discrete(self.layout.width * self.layout.height)
        self.action_space = spaces.Discrete(4)
        self.pos = self.layout.start
        self._steps = 0

    def state_of(self, cell: tuple[int, int]) -> int:
        """The observation index of a ``(col, row)`` cell."""
        return cell[1] * self.layout.width + cell[0]

    def cell_of(self, state: int) -> tuple[int, int]:
        """The ``(col, row)`` cell of an observation index."""
        return (int(state) % self.layout.width, int(state) // self.layout.width)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[int, dict]:
        """Put the explorer on the start cell."""
        super().reset(seed=seed)
        self.pos = self.layout.start
        self._steps = 0
        return self.state_of(self.pos), {"cell": self.pos}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict]:
        """Move one cell (walls stop the move); heaven +1 and hells -1 end the episode."""
        if not self.action_space.contains(np.int64(action)):
            raise ValueError(f"action {action!r} is outside {self.action_space}")
        dx, dy = _MOVES[int(action)]
        col = min(max(self.pos[0] + dx, 0), self.layout.width - 1)
        row = min(max(self.pos[1] + dy, 0), self.layout.height - 1)
        self.pos = (col, row)
        self._steps += 1
        if self.pos == self.layout.heaven:
            reward, terminated = 1.0, True
        elif self.pos in self.layout.hells:
            reward, terminated = -1.0, True
        else:
            reward, terminated = 0.0, False
        truncated = not terminated and self._steps >= self.max_steps
        return self.state_of(self.pos), reward, terminated, truncated, {"cell": self.pos}

    def hell_distance(self, cell: tuple[int, int]) -> int:
        """Manhattan distance from a cell to the nearest hell."""
        return min(abs(cell[0] - h[0]) + abs(cell[1] - h[1]) for h in self.layout.hells)

    def render(self) -> np.ndarray | None:
        """The grid: white cells, black hells, yellow heaven, red explorer."""
        if self.render_mode is None:
            return None
        c = self.CELL
        lay = self.layout
        img = np.full((lay.height * c, lay.width * c, 3), 255, np.uint8)
        for i in range(lay.width + 1):
            cv2.line(img, (i * c, 0), (i * c, lay.height * c), (0, 0, 0), 1)
        for j in range(lay.height + 1):
            cv2.line(img, (0, j * c), (lay.width * c, j * c), (0, 0, 0), 1)
        for col, row in lay.hells:
            cv2.rectangle(img, (col * c + 5, row * c + 5), (col * c + c - 5, row * c + c - 5), (0, 0, 0), -1)
        hc, hr = lay.heaven
        cv2.circle(img, (hc * c + c // 2, hr * c + c // 2), c // 2 - 5, (240, 200, 0), -1)
        pc, pr = self.pos
        cv2.rectangle(img, (pc * c + 5, pr * c + 5), (pc * c + c - 5, pr * c + c - 5), (220, 30, 30), -1)
        return img
