"""Write docs/rooms/randomized-wide-lit.yaml: ``randomized-wide`` with its lighting drawn
near ``realistic``'s measured lighting (BENCHMARKS.md).

Every lighting range becomes ``realistic``'s value +- 15% of the ``randomized-wide`` range's
width, clipped to that range; 2-3 lights. Every other field is ``randomized-wide``'s. It
answers: once the lighting of the target room is known (the factor that
``reach eval RUN --domains 'realistic~*'`` found costs most), does the rest transfer?

    python scripts/make_room_wide_lit.py [--out docs/rooms/randomized-wide-lit.yaml]
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from reach.vision.appearance import Range, dump_appearance, span
from reach.vision.presets import RANDOMIZED_WIDE, REALISTIC

SHARE = 0.15


def wide_lit() -> object:
    """The spec written to the file."""
    changed: dict[str, object] = {"count": (2, 3)}
    for f in dataclasses.fields(RANDOMIZED_WIDE.lighting):
        wide, real = getattr(RANDOMIZED_WIDE.lighting, f.name), getattr(REALISTIC.lighting, f.name)
        if isinstance(wide, Range):
            lo, hi, value = np.array(wide.low), np.array(wide.high), np.array(real.low)
            pad = SHARE * (hi - lo)
            low = np.round(np.maximum(value - pad, lo), 4)
            high = np.round(np.minimum(value + pad, hi), 4)
            changed[f.name] = span(tuple(low.tolist()), tuple(high.tolist()))
    lighting = dataclasses.replace(RANDOMIZED_WIDE.lighting, **changed)
    return dataclasses.replace(RANDOMIZED_WIDE, name="randomized-wide-lit", lighting=lighting)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/rooms/randomized-wide-lit.yaml"))
    args = parser.parse_args()
    header = "Written by scripts/make_room_wide_lit.py: randomized-wide, lighting near realistic's."
    path = dump_appearance(wide_lit(), args.out, header=header)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
