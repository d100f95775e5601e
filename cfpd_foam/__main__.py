"""``python -m cfpd_foam COMMAND ...``: track, report, export.

Commands:
  track CASE [options]     track particles through a solved OpenFOAM case (writes a run
                           folder CASE/postProcessing/cfpd/<run>/ and its report)
  report RUN_DIR [options] (re)write the report of a finished run: report.md, PNG plots,
                           deposition.vtp, deposition_axial.csv
  export RUN_DIR [options] per-particle results (and tracks) of a finished run as CSV

``python -m cfpd_foam COMMAND --help`` gives each command's options.
Exit codes (every command): 0 ok, 2 usage error (bad option or input: the message says
what to change), 1 failure (the command could not complete; the message says why).
"""

from __future__ import annotations

import sys
from collections.abc import Callable

PROG = "python -m cfpd_foam"


def _track(argv: list[str]) -> int:
    from .track import main

    return main(argv)


def _report(argv: list[str]) -> int:
    from .report.cli import main

    return main(argv, prog=f"{PROG} report")


def _export(argv: list[str]) -> int:
    from .export import main

    return main(argv, prog=f"{PROG} export")


COMMANDS: dict[str, Callable[[list[str]], int]] = {
    "track": _track, "report": _report, "export": _export,
}


def main(argv: list[str] | None = None) -> int:
    """Dispatch to a command; returns its exit code (0 ok, 2 usage error, 1 failure)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(f"usage: {PROG} {{{','.join(COMMANDS)}}} ...\n\n{__doc__}", end="")
        return 0 if args else 2
    cmd, rest = args[0], args[1:]
    if cmd not in COMMANDS:
        print(f"usage: {PROG} {{{','.join(COMMANDS)}}} ...\n"
              f"{PROG}: error: unknown command {cmd!r}; expected one of "
              f"{', '.join(COMMANDS)} ({PROG} --help lists them)", file=sys.stderr)
        return 2
    try:
        return COMMANDS[cmd](rest)
    except SystemExit as exc:  # argparse: --help (0) and usage errors (2)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except KeyboardInterrupt:
        print(f"{PROG} {cmd}: interrupted", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
