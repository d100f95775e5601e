"""The time plan of a run: output times and the steps between them, computed here only.

A run goes from the injection time ``t0`` to ``end`` [s].  Outputs are at
``t0 + k * writeInterval`` for every such time before ``end``, and at ``end`` itself, so
the run always ends exactly at ``endTime`` and every output is exactly at its write time.
Each output interval is covered by whole steps of ``deltaT``; when the interval is not a
whole number of steps (``deltaT`` 3 ms with writeInterval 10 ms, or endTime 1 s with
deltaT 0.4 s), its **last step is shortened** to end on the output time.  A step is taken
as whole when it is within ``TOL`` (relative) of ``deltaT``, so that round-off in
``writeInterval / deltaT`` never makes a sliver of a step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TOL = 1e-6  # relative tolerance of "a whole number of steps / intervals"


@dataclass(frozen=True)
class Schedule:
    """Output times and steps of a run (SI units; K output intervals).

    Attributes:
        dt: the time step deltaT [s].
        times: (K + 1,) float64 output times [s]; times[0] = t0, times[-1] = end.
        n_steps: (K,) int64 steps in interval k (from times[k] to times[k + 1]), >= 1.
        last_dt: (K,) float64 length of the last step of interval k [s] (== dt when the
            interval is a whole number of steps, shorter otherwise).
    """

    dt: float
    times: np.ndarray
    n_steps: np.ndarray
    last_dt: np.ndarray

    @property
    def n_intervals(self) -> int:
        """Number of output intervals K (outputs: K + 1, the initial one included)."""
        return int(self.n_steps.shape[0])

    @property
    def total_steps(self) -> int:
        """Steps of the whole run (shortened ones included)."""
        return int(self.n_steps.sum())

    @property
    def steps_done(self) -> np.ndarray:
        """(K + 1,) int64 steps done at each output time (0 at times[0])."""
        return np.concatenate([[0], np.cumsum(self.n_steps)]).astype(np.int64)

    def shortened(self, k: int) -> bool:
        """Whether interval k ends with a shortened step."""
        return bool(self.last_dt[k] != self.dt)


def n_intervals(duration: float, write_interval: float) -> int:
    """Number of output intervals of a run of ``duration`` [s] written every
    ``write_interval`` [s]: ceil(duration / write_interval), a remainder below TOL of an
    interval not counted."""
    return max(1, math.ceil(duration / write_interval - TOL))


def make_schedule(t0: float, end: float, dt: float, write_interval: float) -> Schedule:
    """The output times and steps of a run from ``t0`` to ``end`` [s] with step ``dt`` [s]
    and outputs every ``write_interval`` [s] (see the module docstring).

    Raises ValueError unless 0 < dt, 0 < write_interval and end > t0.
    """
    if not (dt > 0 and write_interval > 0 and end > t0 and math.isfinite(end - t0)):
        raise ValueError(f"schedule needs dt > 0, writeInterval > 0 and endTime > t0; got "
                         f"dt={dt!r}, writeInterval={write_interval!r}, t0={t0!r}, "
                         f"endTime={end!r}")
    duration = end - t0
    k = n_intervals(duration, write_interval)
    times = t0 + write_interval * np.arange(k + 1, dtype=np.float64)
    times[-1] = end
    length = np.diff(times)
    n = np.maximum(1, np.ceil(length / dt - TOL)).astype(np.int64)
    last = length - (n - 1) * dt
    last = np.where(np.abs(last - dt) <= TOL * dt, dt, last)
    return Schedule(dt=float(dt), times=times, n_steps=n, last_dt=last)
