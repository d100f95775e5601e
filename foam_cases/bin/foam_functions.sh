# shellcheck shell=bash
#------------------------------------------------------------------------------
# foam_functions.sh -- small helpers shared by the cfpd_foam bundled cases'
# Allrun / Allclean scripts (Debian's openfoam package has no RunFunctions).
#
# Source it from a script that has already cd'ed into its case directory:
#
#     cd "$(dirname "${BASH_SOURCE[0]}")" || exit 1
#     . ../bin/foam_functions.sh
#
# All functions work in the current directory (the case). They stop the
# calling script (exit 1) with a message on stderr when something is wrong.
#
#   foamSourceEnv                 source the OpenFOAM bashrc ($FOAM_BASHRC,
#                                 default /usr/share/openfoam/etc/bashrc) safely
#   runApp [-s sfx] [-o] [-np N] app args
#                                 run app, log to log.<app>[.<sfx>]; refuse if
#                                 that log exists (run ./Allclean, or -o to
#                                 overwrite); stop on failure naming the log.
#                                 -np N (N > 1): run it on N MPI ranks
#                                 (mpirun -np N app args -parallel)
#   writeDecomposeParDict N       write system/decomposeParDict (N slabs along x)
#   checkNp value                 stop unless value is a positive integer
#   cleanFoamCase                 remove the generated mesh, time dirs other
#                                 than 0, processor*, log.* and *.msh
#   setWallPatches patch...       set patches in constant/polyMesh/boundary to
#                                 type wall (and drop gmshToFoam's physicalType)
#   checkNoDefaultFaces           stop if gmshToFoam left a defaultFaces patch
#   checkPatches patch...         stop unless each listed patch exists with faces
#   checkMeshOK [log]             stop unless checkMesh printed "Mesh OK."
#   checkResiduals log field=tol...
#                                 stop unless the initial residuals of all the
#                                 given fields in the last time step of a
#                                 solver log are below their tolerances
#   latestTime                    print the latest time directory name (of
#                                 processor*/ when the case is decomposed and
#                                 not reconstructed)
#   meshStat key [log]            print e.g. "cells" or "points" from checkMesh
#   calc expr                     floating-point arithmetic (awk)
#   foamPython                    print the python to run the case utilities with
#   writeParabolicInlet patch U_mean R "centre" "direction"
#                                 Poiseuille profile on a circular patch, written to
#                                 constant/polyMesh/<patch>Profile (0/U includes it)
#------------------------------------------------------------------------------

foamLog() { printf '[%s] %s\n' "$(date +%H:%M:%S)" "$*"; }

foamDie() {
    printf '\n%s: ERROR: %s\n' "${0##*/}" "$*" >&2
    exit 1
}

calc() { awk "BEGIN { printf \"%.10g\n\", $* }"; }

# wall-clock seconds since the epoch, with a fraction
_foamNow() { date +%s.%N; }

#------------------------------------------------------------------------------
# Environment
#------------------------------------------------------------------------------

foamSourceEnv() {
    local bashrc=${FOAM_BASHRC:-/usr/share/openfoam/etc/bashrc}
    [ -f "$bashrc" ] || foamDie "OpenFOAM bashrc not found: $bashrc (set FOAM_BASHRC)"

    # The bashrc is not -e/-u clean and prints foamCleanPath noise: relax the
    # shell options, silence it, then restore the caller's options. (Do not
    # call this in a pipeline or $(...): the environment would be lost.)
    local savedOpts
    savedOpts=$(set +o)
    set +eu
    # shellcheck disable=SC1090
    . "$bashrc" >/dev/null 2>&1
    eval "$savedOpts"

    # without this, every binary dies with
    # "Could not find mandatory etc entry 'controlDict'"
    [ -n "${WM_PROJECT_DIR:-}" ] && [ -f "$WM_PROJECT_DIR/etc/controlDict" ] \
        || foamDie "sourcing $bashrc did not set up OpenFOAM (WM_PROJECT_DIR='${WM_PROJECT_DIR:-}')"
    command -v foamDictionary >/dev/null 2>&1 \
        || foamDie "OpenFOAM applications are not on PATH after sourcing $bashrc"
}

#------------------------------------------------------------------------------
# Running applications
#------------------------------------------------------------------------------

# Elapsed wall time [s] of the last runApp call
FOAM_LAST_ELAPSED=0

runApp() {
    local suffix="" overwrite=false np=1
    while [ $# -gt 0 ]; do
        case "$1" in
            -s | -suffix)
                [ $# -ge 2 ] || foamDie "runApp: $1 needs an argument"
                suffix=".$2"; shift 2 ;;
            -np)
                [ $# -ge 2 ] || foamDie "runApp: $1 needs an argument"
                checkNp "$2"; np=$2; shift 2 ;;
            -o | -overwrite)
                overwrite=true; shift ;;
            --) shift; break ;;
            -*) foamDie "runApp: unknown option '$1'" ;;
            *)  break ;;
        esac
    done
    [ $# -ge 1 ] || foamDie "runApp: no application given"

    local app=$1; shift
    local appName=${app##*/}
    local log="log.$appName$suffix"

    if [ -e "$log" ] && ! $overwrite; then
        foamDie "$appName already run in $PWD: $log exists." \
                "Run ./Allclean first (or use runApp -o to overwrite)."
    fi
    command -v "$app" >/dev/null 2>&1 || foamDie "$app: command not found"

    local cmd=("$app" "$@")
    if [ "$np" -gt 1 ]; then
        command -v mpirun >/dev/null 2>&1 || foamDie "mpirun: command not found (needed for -np $np)"
        # Open MPI refuses more ranks than cores, and running as root, unless told;
        # unbound ranks that yield when idle run ~3x faster on a loaded machine
        # (measured: 20 pipe steps, 2 ranks, load ~11 on 2 cores: 51 s -> 19 s)
        local mpiOpts=(--oversubscribe --bind-to none --mca mpi_yield_when_idle 1)
        [ "$(id -u)" -eq 0 ] && mpiOpts+=(--allow-run-as-root)
        cmd=(mpirun "${mpiOpts[@]}" -np "$np" "$app" "$@" -parallel)
    fi

    foamLog "Running ${cmd[*]}  (log: $log)"
    local t0 rc=0
    t0=$(_foamNow)
    "${cmd[@]}" > "$log" 2>&1 < /dev/null || rc=$?
    FOAM_LAST_ELAPSED=$(calc "$(_foamNow) - $t0")

    # OpenFOAM exits non-zero on a FatalError; also catch a FATAL that did not
    if [ "$rc" -eq 0 ] && grep -q 'FOAM FATAL' "$log"; then
        rc=1
    fi
    if [ "$rc" -ne 0 ]; then
        printf '%s\n' "----- last lines of $PWD/$log -----" >&2
        tail -n 25 "$log" >&2
        printf '%s\n' "-----" >&2
        foamDie "$appName failed (exit status $rc) after ${FOAM_LAST_ELAPSED} s;" \
                "see $PWD/$log"
    fi
    foamLog "    $appName done in $(printf '%.1f' "$FOAM_LAST_ELAPSED") s"
}

#------------------------------------------------------------------------------
# Cleaning (Allclean, and the start of every Allrun)
#------------------------------------------------------------------------------

# Only what Allrun generates is removed. In particular 0/, system/, the .geo,
# the READMEs and everything under postProcessing/ (e.g. postProcessing/cfpd/,
# written by the cfpd_foam tracker) are left alone; the Allrun scripts write no
# function-object output there (the min/max report goes to the log only).
cleanFoamCase() {
    local d
    [ -d system ] && [ -d 0 ] || foamDie "cleanFoamCase: $PWD does not look like a case (no system/ or 0/)"

    rm -rf constant/polyMesh
    for d in *; do
        [ -d "$d" ] || continue
        # time directories: 1, 0.5, 1.9995, 2e-05, ... but keep 0
        if [[ $d =~ ^[0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?$ ]] && [ "$d" != 0 ]; then
            rm -rf -- "$d"
        fi
    done
    rm -rf processor[0-9]*
    rm -f log.* ./*.msh
    if [ -f system/decomposeParDict ] && grep -q '^// Written by Allrun' system/decomposeParDict; then
        rm -f system/decomposeParDict
    fi
    # written into 0/ only if postProcess were run before the solver
    rm -f '0/grad(U)' '0/grad(U).gz'
    # written by writeParabolicInlet (writeCellCentres at time 0)
    rm -f 0/C 0/Cx 0/Cy 0/Cz 0/V
}

#------------------------------------------------------------------------------
# Mesh
#------------------------------------------------------------------------------

_foamBoundary=constant/polyMesh/boundary

# gmshToFoam makes every patch 'type patch; physicalType patch;'. The boundary
# file is a list, so the foamDictionary path of a patch is entry0/<name>.
setWallPatches() {
    local p t
    [ -f "$_foamBoundary" ] || foamDie "setWallPatches: no $_foamBoundary"
    for p in "$@"; do
        foamDictionary "$_foamBoundary" -entry "entry0/$p" -keywords >/dev/null 2>&1 \
            || foamDie "setWallPatches: no patch '$p' in $_foamBoundary" \
                       "(a physical surface of that name is missing in the .geo?)"
        foamDictionary "$_foamBoundary" -entry "entry0/$p/type" -set wall >/dev/null 2>&1 \
            || foamDie "setWallPatches: could not set $p to type wall"
        foamDictionary "$_foamBoundary" -entry "entry0/$p/physicalType" -remove >/dev/null 2>&1 || true
        t=$(foamDictionary "$_foamBoundary" -entry "entry0/$p/type" -value 2>/dev/null) || t=""
        [ "$t" = wall ] || foamDie "setWallPatches: patch $p is type '$t', not wall"
        foamLog "    patch $p: type wall"
    done
}

# gmshToFoam puts boundary faces that belong to no physical surface into a
# 'defaultFaces' patch (it prints "Found N undefined faces" even when it later
# drops the patch because it is empty).
checkNoDefaultFaces() {
    local n
    [ -f "$_foamBoundary" ] || foamDie "checkNoDefaultFaces: no $_foamBoundary"
    if foamDictionary "$_foamBoundary" -entry entry0/defaultFaces -keywords >/dev/null 2>&1; then
        n=$(foamDictionary "$_foamBoundary" -entry entry0/defaultFaces/nFaces -value 2>/dev/null) || n="?"
        foamDie "the mesh has a 'defaultFaces' patch with $n faces: boundary faces that are in" \
                "no physical surface of the .geo (the 0/ fields have no condition for it)"
    fi
}

# checkPatches patch...: stop unless every listed patch exists with faces.
# (A physical surface that selects nothing in the .geo does not make gmsh or
# checkMesh fail; its faces just end up in another patch, and the solver then
# ignores the boundaryField entry of the missing patch.)
checkPatches() {
    local p n
    [ -f "$_foamBoundary" ] || foamDie "checkPatches: no $_foamBoundary"
    for p in "$@"; do
        n=$(foamDictionary "$_foamBoundary" -entry "entry0/$p/nFaces" -value 2>/dev/null) \
            || foamDie "the mesh has no patch '$p' (patches: $(_foamPatchNames))"
        [ "$n" -gt 0 ] 2>/dev/null || foamDie "patch '$p' has no faces ($n)"
    done
    foamLog "    patches: $(_foamPatchNames)"
}

_foamPatchNames() {
    local p out=""
    for p in $(foamDictionary "$_foamBoundary" -entry entry0 -keywords 2>/dev/null); do
        out="$out $p($(foamDictionary "$_foamBoundary" -entry "entry0/$p/nFaces" -value 2>/dev/null) faces)"
    done
    printf '%s' "${out# }"
}

checkMeshOK() {
    local log=${1:-log.checkMesh}
    [ -f "$log" ] || foamDie "checkMeshOK: no $log"
    grep -q '^Mesh OK\.' "$log" \
        || foamDie "checkMesh did not report 'Mesh OK.'; see $PWD/$log:" \
                   "$(grep -E '\*\*\*|Failed' "$log" | head -5)"
}

# meshStat key [log]: a number from checkMesh's "Mesh stats", e.g. cells, points
meshStat() {
    local key=$1 log=${2:-log.checkMesh}
    awk -v k="$key:" '$1 == k { print $2; exit }' "$log"
}

latestTime() {
    local t
    t=$(foamListTimes -latestTime 2>/dev/null | tail -n 1)
    if [ -z "$t" ] && [ -d processor0 ]; then
        t=$(foamListTimes -processor -latestTime 2>/dev/null | tail -n 1)
    fi
    printf '%s\n' "$t"
}

#------------------------------------------------------------------------------
# Parallel runs
#------------------------------------------------------------------------------

checkNp() {
    [[ $1 =~ ^[1-9][0-9]*$ ]] || foamDie "-np must be a positive integer, got '$1'"
}

# writeDecomposeParDict N: system/decomposeParDict for N subdomains, N slabs
# along x (the flow axis of the bundled cases; 'hierarchical', because Debian's
# OpenFOAM loads a dummy scotch library). The file is generated: cleanFoamCase
# removes it again (only if it carries the "Written by Allrun" line).
writeDecomposeParDict() {
    checkNp "$1"
    [ -d system ] || foamDie "writeDecomposeParDict: no system/ in $PWD"
    cat > system/decomposeParDict <<EOF
FoamFile
{
    version     2.0;
    format      ascii;
    class       dictionary;
    object      decomposeParDict;
}
// Written by Allrun (-np $1); removed by Allclean.

numberOfSubdomains $1;

method          hierarchical;

coeffs
{
    n           ($1 1 1);
    order       xyz;
}
EOF
}

#------------------------------------------------------------------------------
# Convergence
#------------------------------------------------------------------------------

# checkResiduals log field=tol [field=tol ...]
#   Looks at the last time step (block after the last "Time = ") of a solver
#   log and takes, for each field, the largest "Initial residual" of all its
#   solves in that step (so p covers every PISO/non-orthogonal corrector; U
#   expands to Ux Uy Uz). Stops the script unless every one is below its
#   tolerance. Also prints the residuals and the first time at which all were
#   below the tolerances.
#   Sets FOAM_RESIDUALS ("Ux=... Uy=... ...") and FOAM_CONVERGED_AT.
FOAM_RESIDUALS=""
FOAM_CONVERGED_AT=""
checkResiduals() {
    local log=$1; shift
    [ -f "$log" ] || foamDie "checkResiduals: no $log"
    [ $# -ge 1 ] || foamDie "checkResiduals: no field=tol given"
    local specs="" s f
    for s in "$@"; do
        case "$s" in
            *=*) ;;
            *) foamDie "checkResiduals: '$s' is not field=tol" ;;
        esac
        f=${s%%=*}
        if [ "$f" = U ]; then
            specs="$specs Ux=${s#*=} Uy=${s#*=} Uz=${s#*=}"
        else
            specs="$specs $s"
        fi
    done

    local out rc=0
    out=$(awk -v specs="$specs" '
        BEGIN {
            n = split(specs, S, " ")
            for (i = 1; i <= n; i++) {
                split(S[i], kv, "="); F[i] = kv[1]; T[i] = kv[2] + 0
            }
            first = ""
        }
        function stepDone(   i, ok) {
            if (t == "") return
            ok = 1
            for (i = 1; i <= n; i++)
                if (!(F[i] in r) || r[F[i]] >= T[i]) ok = 0
            if (ok && first == "") first = t
            if (!ok) first = ""          # must stay converged until the end
        }
        /^Time = / {
            stepDone()
            split("", r); t = $3; nsteps++
            next
        }
        /Solving for / && /Initial residual = / {
            s = $0
            sub(/.*Solving for /, "", s); f = s; sub(/,.*/, "", f)
            v = s; sub(/.*Initial residual = /, "", v); sub(/,.*/, "", v)
            v += 0
            if (!(f in r) || v > r[f]) r[f] = v
        }
        END {
            stepDone()
            bad = 0; line = ""
            for (i = 1; i <= n; i++) {
                if (!(F[i] in r)) { line = line " " F[i] "=missing"; bad = 1; continue }
                line = line sprintf(" %s=%.3g", F[i], r[F[i]])
                if (r[F[i]] >= T[i]) bad = 1
            }
            printf "%s\n%s\n%s\n", (t == "" ? "none" : t), substr(line, 2), first
            exit bad
        }' "$log") || rc=$?

    local lastT
    lastT=$(printf '%s\n' "$out" | sed -n 1p)
    FOAM_RESIDUALS=$(printf '%s\n' "$out" | sed -n 2p)
    FOAM_CONVERGED_AT=$(printf '%s\n' "$out" | sed -n 3p)
    if [ "$rc" -ne 0 ]; then
        foamDie "not converged: initial residuals in the last time step ($lastT) of" \
                "$PWD/$log: $FOAM_RESIDUALS; required:$specs"
    fi
    foamLog "    converged: last step ($lastT) initial residuals $FOAM_RESIDUALS" \
            "(all below$specs since time $FOAM_CONVERGED_AT)"
}

#------------------------------------------------------------------------------
# Resolution options shared by the Allrun scripts
#------------------------------------------------------------------------------

# checkPositiveNumber name value
checkPositiveNumber() {
    [[ $2 =~ ^[0-9]*\.?[0-9]+([eE][-+]?[0-9]+)?$ ]] && awk "BEGIN { exit !($2 > 0) }" \
        || foamDie "$1 must be a positive number, got '$2'"
}

#------------------------------------------------------------------------------
# Inlet profiles
#------------------------------------------------------------------------------

# foamPython: $PYTHON if set, else the repository's .venv, else python3; it
# must import numpy and foamlib (the cfpd_foam environment has both)
foamPython() {
    local py=${PYTHON:-}
    local here
    here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
    if [ -z "$py" ]; then
        if [ -x "$here/../../.venv/bin/python" ]; then
            py="$here/../../.venv/bin/python"
        else
            py=python3
        fi
    fi
    "$py" -c 'import numpy, foamlib' >/dev/null 2>&1 \
        || foamDie "$py cannot import numpy and foamlib (needed for the inlet profile):" \
                   "set PYTHON to the cfpd_foam virtual environment's python"
    printf '%s' "$py"
}

# writeParabolicInlet patch U_mean R "cx cy cz" "nx ny nz"
#   Face centres of the patch from writeCellCentres (at time 0, removed after),
#   then bin/parabolic_inlet.py writes constant/polyMesh/<patch>Profile with
#   value nonuniform List<vector> u = 2 U_mean (1 - r^2/R^2) n.
writeParabolicInlet() {
    local patch=$1 umean=$2 radius=$3 centre=$4 dir=$5 py here
    here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
    py=$(foamPython) || exit 1
    runApp -s cellCentres postProcess -func writeCellCentres -time 0
    [ -f 0/C ] || foamDie "writeCellCentres wrote no $PWD/0/C"
    # shellcheck disable=SC2086
    "$py" "$here/parabolic_inlet.py" --C 0/C --patch "$patch" --mean "$umean" \
        --radius "$radius" --centre $centre --direction $dir \
        --out "constant/polyMesh/${patch}Profile" > "log.parabolicInlet.$patch" 2>&1 \
        || { cat "log.parabolicInlet.$patch" >&2; foamDie "parabolic_inlet.py failed (log.parabolicInlet.$patch)"; }
    rm -f 0/C 0/Cx 0/Cy 0/Cz 0/V
    foamLog "    $(cat "log.parabolicInlet.$patch")"
}

#------------------------------------------------------------------------------
