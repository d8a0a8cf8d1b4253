"""Which rooms break the solvability rule (:mod:`reach.vision.rule`), and how: each fixed
room (a preset, an unseen or validation room, an appearance file) checked on the probe
episodes of :func:`reach.vision.rooms.rule_breaks`, one line per room.

    python scripts/room_rule.py unseen validation realistic dim-room moved-camera
    python scripts/room_rule.py --json-out rooms.json PATH.yaml ...
"""

from __future__ import annotations

import argparse
import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("domains", nargs="+", help="fixed rooms: names, groups (unseen, validation) or files")
    parser.add_argument("--json-out", help="also write {room: [breaks]} here")
    args = parser.parse_args()

    from reach.vision.domains import appearance_of, expand_domains
    from reach.vision.rooms import rule_breaks

    out = {}
    for name in expand_domains(args.domains):
        spec = appearance_of(name)
        out[name] = rule_breaks(spec, every_point=True)
        print(f"{name}: {'; '.join(out[name]) or 'meets the rule'}", flush=True)
    broken = [n for n, b in out.items() if b]
    print(f"{len(broken)} of {len(out)} rooms break the rule")
    if args.json_out:
        from reach.io import atomic_write_text

        atomic_write_text(args.json_out, json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
