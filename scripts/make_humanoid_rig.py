"""Regenerate the humanoid's JSON rig in the package data from the code that builds it.

Usage::

    python scripts/make_humanoid_rig.py [--out src/animkit/data/humanoid.rig.json]

Writes :func:`animkit.characters.humanoid_skeleton` as a JSON rig (:func:`animkit.io.rigjson.dump_rig_json`,
named "animkit humanoid") to :func:`animkit.characters.humanoid_rig_path` unless ``--out`` says otherwise.
``tests/characters/test_humanoid.py`` checks that the shipped file matches the code.  (A script, not a function
of :mod:`animkit.characters`: the character sits below :mod:`animkit.io` in the layers of docs/design.md.)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from animkit._fileio import atomic_write
from animkit.characters import humanoid_rig_path, humanoid_skeleton
from animkit.io.rigjson import dump_rig_json


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=humanoid_rig_path(), help="where to write (default: package data)")
    args = ap.parse_args(argv)
    doc = {"name": "animkit humanoid", **dump_rig_json(humanoid_skeleton())}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(args.out, "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=1)
        fh.write("\n")
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
