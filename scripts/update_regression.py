"""Recompute the stored regression figures of the bundled cases.

    .venv/bin/python scripts/update_regression.py [pipe channel]

Writes tests/regression/<case>.json.  Run it only when a change of behaviour is intended,
and say in the commit message why the figures moved.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from regression_figures import figures  # noqa: E402


def main(argv: list[str]) -> int:
    for name in argv or ["pipe", "channel"]:
        fig = figures(ROOT / "foam_cases" / name)
        out = ROOT / "tests" / "regression" / f"{name}.json"
        out.write_text(json.dumps(fig, indent=2) + "\n")
        print(f"{out}: {fig}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
