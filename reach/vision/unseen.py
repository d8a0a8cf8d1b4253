"""The unseen test rooms: ``unseen-00`` to ``unseen-19``, fixed evaluation rooms from a
generator that no training distribution uses (:class:`reach.vision.rooms.RoomGenerator`).

Each room is one fixed appearance, every value drawn once from the room's own seed under
the solvability rule (:mod:`reach.vision.rule`), from material training never shows: its own
texture kinds (:data:`HELD_OUT_KINDS`: marble, plaid, dots, tiles and crops of photographs
held out of training) and its own colour palettes, one palette per room.

In a list of domains, ``unseen`` stands for all of them; reports give their mean success
over rooms with an interval across rooms.
"""

from __future__ import annotations

from reach.vision.appearance import AppearanceSpec
from reach.vision.rooms import Palette, RoomGenerator
from reach.vision.textures import HELD_OUT_KINDS

UNSEEN_ROOMS = 20
UNSEEN_GROUP = "unseen"
"""The name that stands for every unseen room in a list of domains."""
UNSEEN_SEED = 0x5EE_0000

PALETTES: dict[str, Palette] = {
    "kitchen": (
        (0.93, 0.90, 0.82),
        (0.55, 0.38, 0.24),
        (0.20, 0.35, 0.30),
        (0.85, 0.55, 0.20),
        (0.15, 0.15, 0.15),
    ),
    "laboratory": (
        (0.85, 0.87, 0.88),
        (0.40, 0.45, 0.50),
        (0.10, 0.30, 0.60),
        (0.95, 0.95, 0.95),
        (0.60, 0.10, 0.10),
    ),
    "workshop": (
        (0.45, 0.40, 0.35),
        (0.75, 0.60, 0.30),
        (0.20, 0.20, 0.22),
        (0.90, 0.70, 0.10),
        (0.30, 0.45, 0.20),
    ),
    "nursery": (
        (0.98, 0.85, 0.88),
        (0.75, 0.90, 0.98),
        (0.95, 0.95, 0.70),
        (0.70, 0.90, 0.75),
        (0.90, 0.70, 0.95),
    ),
    "studio": (
        (0.10, 0.10, 0.12),
        (0.30, 0.30, 0.35),
        (0.95, 0.30, 0.55),
        (0.20, 0.80, 0.85),
        (0.98, 0.98, 0.98),
    ),
    "garden": (
        (0.35, 0.55, 0.25),
        (0.55, 0.40, 0.25),
        (0.85, 0.80, 0.40),
        (0.90, 0.45, 0.35),
        (0.25, 0.30, 0.55),
    ),
    "office": (
        (0.70, 0.70, 0.68),
        (0.30, 0.32, 0.36),
        (0.15, 0.25, 0.45),
        (0.85, 0.85, 0.80),
        (0.65, 0.20, 0.15),
    ),
    "sunset": (
        (0.98, 0.70, 0.40),
        (0.85, 0.35, 0.30),
        (0.45, 0.20, 0.40),
        (0.98, 0.90, 0.60),
        (0.20, 0.15, 0.30),
    ),
}


GENERATOR = RoomGenerator(UNSEEN_GROUP, UNSEEN_ROOMS, UNSEEN_SEED, PALETTES, HELD_OUT_KINDS)


def unseen_room(index: int) -> AppearanceSpec:
    """Room ``index`` (0-based): the same room on every call."""
    return GENERATOR.room(index)


UNSEEN = GENERATOR.rooms()
"""Every unseen room by name (each generated when first read)."""
