"""Recompute the stored regression figures of the bundled cases.

    .venv/bin/python scripts/update_regression.py [pipe channel bend]

Writes tests/regression/<case>.json.  The bend is solved at its CI setting (``./Allrun -res
ci``) in a copy under scripts/work/, as the test does (tests/conftest.py, bend_ci_case).
Run it only when a change of behaviour is intended, and say in the commit message why
the figures moved.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from regression_figures import figures  # noqa: E402


def _bend_ci() -> Path:
    import shutil
    import subprocess

    root = ROOT / "scripts" / "work" / "regression" / "foam_cases"
    shutil.rmtree(root, ignore_errors=True)
    shutil.copytree(ROOT / "foam_cases" / "bin", root / "bin")
    shutil.copytree(ROOT / "foam_cases" / "bend", root / "bend", ignore=shutil.ignore_patterns(
        ".cfpd_cache", "postProcessing", "[1-9]*", "0.[0-9]*", "log.*", "*.msh", "polyMesh"))
    subprocess.run(["bash", str(root / "bend" / "Allrun"), "-res", "ci"], check=True)
    return root / "bend"


def main(argv: list[str]) -> int:
    for name in argv or ["pipe", "channel", "bend"]:
        case = _bend_ci() if name == "bend" else ROOT / "foam_cases" / name
        fig = figures(case)
        out = ROOT / "tests" / "regression" / f"{name}.json"
        out.write_text(json.dumps(fig, indent=2) + "\n")
        print(f"{out}: {fig}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
