"""Memory a run needs, estimated before it starts, against what the machine has.

A run of 10^9 particles used to end in a ``MemoryError`` traceback after minutes of
reading and injection.  ``check_run_memory`` refuses it at once with the estimate and the
available memory.  The estimate is per particle (``BYTES_PER_PARTICLE``: the particle
state, the drivers' per-particle tables, the injection and output temporaries) plus the
recorded tracks (``BYTES_PER_TRACK_POINT`` per tracked particle and output time, held
until the end and expanded once more when written).  The per-particle figure is the
growth of the peak resident memory of ``python -m cfpd_foam.track foam_cases/pipe`` (model
brownian, 22 output times, kernels cached) from 405 MB at 2 000 particles to 612 MB at
400 000: 0.49 kB per particle once the tracks are taken off, doubled for the temporaries
that depend on the injection kind.
"""

from __future__ import annotations

import math
import os

from .settings_types import ConfigError

# measured peak-RSS growth per particle (0.49 kB, see above), times 2
BYTES_PER_PARTICLE = 1000
# per tracked particle and output time: float32 r, v and int8 fate while recording (25 B),
# float64 points, velocities, times and speeds when tracks.vtp is written (64 B)
BYTES_PER_TRACK_POINT = 90


def run_memory_bytes(n_particles: int, n_tracked: int, n_outputs: int) -> int:
    """Estimated peak memory [bytes] a run adds to the loaded case: ``n_particles``
    particles, ``n_tracked`` of them recorded at ``n_outputs`` output times."""
    return int(BYTES_PER_PARTICLE * n_particles
               + BYTES_PER_TRACK_POINT * n_tracked * max(n_outputs, 1))


def available_memory_bytes() -> int | None:
    """The memory [bytes] available to a new process (``MemAvailable`` of /proc/meminfo,
    else free physical pages), None if the system does not say."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check_run_memory(n_particles: int, n_tracked: int, n_outputs: int, where: str,
                     available: int | None = None) -> int:
    """Raise ConfigError when the run's estimate exceeds the available memory.

    Args:
        n_particles, n_tracked, n_outputs: as ``run_memory_bytes``.
        where: the source of nParticles for the message (file or command-line option).
        available: available memory [bytes]; default ``available_memory_bytes()``.
    Returns:
        The estimate [bytes].
    """
    need = run_memory_bytes(n_particles, n_tracked, n_outputs)
    have = available_memory_bytes() if available is None else available
    if have is not None and need > have:
        fit = max(1, int((have - BYTES_PER_TRACK_POINT * n_tracked * max(n_outputs, 1))
                         / BYTES_PER_PARTICLE))
        raise ConfigError(
            f"{where}: entry 'nParticles' ({n_particles:,}): the run needs about "
            f"{_gb(need)} of memory ({BYTES_PER_PARTICLE} bytes per particle"
            + (f" + {_gb(need - BYTES_PER_PARTICLE * n_particles)} of recorded tracks"
               if n_tracked else "")
            + f") but this machine has {_gb(have)} available. Use at most about "
            f"{_round_down(fit):,} particles (or fewer tracked particles and output times: "
            "output.maxTrackParticles, writeInterval), or split the injection over several "
            "runs with different seeds."
        )
    return need


def _gb(b: float) -> str:
    if b >= 1e12:
        return f"{b / 1e12:,.3g} TB"
    return f"{b / 1e9:.3g} GB" if b >= 1e8 else f"{b / 1e6:.3g} MB"


def _round_down(n: int) -> int:
    """n rounded down to two significant digits (a figure to quote, not a promise)."""
    if n < 100:
        return n
    k = 10 ** (int(math.log10(n)) - 1)
    return n // k * k
