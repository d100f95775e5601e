#!/usr/bin/env bash
# Set up a fresh Debian machine for cfpd_foam: Debian's openfoam and gmsh (when missing),
# GNU time (benchmarks), and a venv .venv with the package and its test tools.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

need_apt=()
[ -f /usr/share/openfoam/etc/bashrc ] || need_apt+=(openfoam)
command -v gmsh >/dev/null 2>&1 || need_apt+=(gmsh)
# OpenFOAM's tutorials (tests/test_tutorials.py runs some of them)
[ -d /usr/share/doc/openfoam-examples/examples ] || need_apt+=(openfoam-examples)
[ -x /usr/bin/time ] || need_apt+=(time)
command -v pvpython >/dev/null 2>&1 || need_apt+=(paraview)   # the outputs' real client (tests)
python3 -c 'import venv, ensurepip' >/dev/null 2>&1 || need_apt+=(python3-venv)
if [ ${#need_apt[@]} -gt 0 ]; then
    SUDO=""
    [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    echo "[setup] apt-get install ${need_apt[*]}"
    $SUDO apt-get update -q
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q "${need_apt[@]}"
fi

if [ ! -x .venv/bin/python ]; then
    echo "[setup] python3 -m venv .venv"
    python3 -m venv .venv
fi
if ! .venv/bin/python -c 'import cfpd_foam, numba, pyvista, foamlib, h5py, pytest' >/dev/null 2>&1 \
   || [ pyproject.toml -nt .venv/.cfpd_installed ]; then
    echo "[setup] pip install -e .[test]"
    .venv/bin/python -m pip install -q --upgrade pip
    .venv/bin/python -m pip install -q -e '.[test]'
    touch .venv/.cfpd_installed
fi
echo "[setup] ready: $(.venv/bin/python --version), OpenFOAM $(dpkg-query -W -f='${Version}' openfoam 2>/dev/null || echo '?'), gmsh $(gmsh --version 2>&1 | tail -1)"
