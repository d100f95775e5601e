#!/usr/bin/env bash
# Set everything up, solve the default case (foam_cases/pipe) and track particles in it.
#   bash scripts/demo.sh [extra options for python -m cfpd_foam.track]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
if ! .venv/bin/python -c 'import sys; sys.path.insert(0, "tests"); from conftest import is_solved; from pathlib import Path; sys.exit(0 if is_solved(Path("foam_cases/pipe")) else 1)'; then
    bash foam_cases/pipe/Allrun
fi
.venv/bin/python -m cfpd_foam.track foam_cases/pipe "$@"
