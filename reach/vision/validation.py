"""The validation rooms: ``validation-00`` to ``validation-11``, fixed rooms for choosing
designs and settings, from a generator of their own
(:class:`reach.vision.rooms.RoomGenerator`): their own palettes, texture kinds
(:data:`VALIDATION_KINDS`: waves, cells, speckle and photographs no other room uses) and
seed, under the solvability rule (:mod:`reach.vision.rule`).

Every choice of the sim-to-real pipeline is made on these rooms; the unseen rooms,
``realistic``, ``dim-room`` and ``moved-camera`` only report. In a list of domains,
``validation`` stands for all of them.
"""

from __future__ import annotations

from reach.vision.rooms import Palette, RoomGenerator
from reach.vision.textures import VALIDATION_KINDS

VALIDATION_ROOMS = 12
VALIDATION_GROUP = "validation"
"""The name that stands for every validation room in a list of domains."""
VALIDATION_SEED = 0x7A1_1D00

PALETTES: dict[str, Palette] = {
    "harbour": (
        (0.20, 0.30, 0.45),
        (0.80, 0.82, 0.85),
        (0.60, 0.15, 0.12),
        (0.95, 0.80, 0.30),
        (0.35, 0.35, 0.30),
    ),
    "bakery": (
        (0.90, 0.80, 0.65),
        (0.55, 0.30, 0.15),
        (0.98, 0.95, 0.90),
        (0.70, 0.20, 0.30),
        (0.30, 0.50, 0.35),
    ),
    "forest": (
        (0.15, 0.30, 0.15),
        (0.45, 0.35, 0.20),
        (0.75, 0.75, 0.55),
        (0.90, 0.55, 0.15),
        (0.55, 0.65, 0.80),
    ),
    "hospital": (
        (0.92, 0.95, 0.95),
        (0.55, 0.75, 0.75),
        (0.25, 0.35, 0.60),
        (0.85, 0.30, 0.30),
        (0.40, 0.40, 0.45),
    ),
    "arcade": (
        (0.05, 0.05, 0.10),
        (0.85, 0.15, 0.75),
        (0.10, 0.85, 0.40),
        (0.95, 0.90, 0.15),
        (0.20, 0.40, 0.95),
    ),
    "desert": (
        (0.85, 0.70, 0.50),
        (0.65, 0.45, 0.30),
        (0.30, 0.50, 0.65),
        (0.95, 0.92, 0.85),
        (0.45, 0.25, 0.20),
    ),
}
"""One palette per room, in turn; none of them is the unseen rooms'."""
GENERATOR = RoomGenerator(VALIDATION_GROUP, VALIDATION_ROOMS, VALIDATION_SEED, PALETTES, VALIDATION_KINDS)
VALIDATION = GENERATOR.rooms()
"""Every validation room by name (each generated when first read)."""
