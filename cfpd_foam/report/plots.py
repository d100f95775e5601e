"""PNG plots of the run report (matplotlib's object interface with the Agg canvas: no
display and no global pyplot state)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..io.deposition import AxialProfile

FATE_COLOURS = {"deposited": "#c0392b", "escaped": "#2e86c1", "active": "#7f8c8d"}


def _figure(w: float = 6.4, h: float = 4.0):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=110)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(1, 1, 1)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def plot_efficiency(path: str | Path, rows: Sequence[tuple[str, str, int, float, float, float]],
                    n_injected: int) -> Path:
    """Bar chart of the fraction of injected particles per (fate, patch) with its 95 %
    Wilson interval as error bars.

    Args:
        rows: (fate, patch, count, fraction, ci_low, ci_high) per bar.
    """
    fig, ax = _figure()
    labels = [f"{f}\n{p}" if p else f for f, p, *_ in rows]
    frac = np.array([r[3] for r in rows], dtype=float)
    lo = np.array([r[4] for r in rows], dtype=float)
    hi = np.array([r[5] for r in rows], dtype=float)
    x = np.arange(len(rows))
    ax.bar(x, frac, color=[FATE_COLOURS.get(r[0], "#555555") for r in rows],
           yerr=np.maximum(np.vstack([frac - lo, hi - frac]), 0.0), capsize=5, ecolor="black")
    for xi, (_, _, c, f, _, h) in zip(x, rows, strict=True):
        ax.text(xi, h + 0.01, f"{c}\n{100 * f:.1f} %", ha="center", va="bottom", fontsize=8)
    ax.set_xticks(x, labels)
    ax.set_ylim(0, min(1.0, max(hi.max() if hi.size else 0.0, 0.05) * 1.25 + 0.02))
    ax.set_ylabel("fraction of injected particles")
    ax.set_title(f"Fates of {n_injected} particles (error bars: 95 % Wilson interval)",
                 fontsize=10)
    return _save(fig, Path(path))


def plot_residence(path: str | Path, times: Mapping[str, np.ndarray], t_max: float,
                   bins: int = 40) -> Path:
    """Stacked histogram of the time from injection to the end of each track [s] per fate;
    active particles (still in the domain at the end: right-censored) in the last bin."""
    fig, ax = _figure()
    names = [k for k in ("deposited", "escaped", "active") if times.get(k) is not None
             and np.size(times[k])]
    hi = max([t_max] + [float(np.max(times[k])) for k in names]) if names else 1.0
    edges = np.linspace(0.0, hi if hi > 0 else 1.0, bins + 1)
    data = [np.minimum(np.asarray(times[k], float), edges[-1]) for k in names]
    if data:
        ax.hist(data, bins=edges, stacked=True, label=[
            f"{k} ({np.size(times[k])})" + (" - censored at run end" if k == "active" else "")
            for k in names], color=[FATE_COLOURS[k] for k in names])
        ax.legend(fontsize=8)
    ax.set_xlabel("time from injection to deposition / escape [s]")
    ax.set_ylabel("particles per bin")
    ax.set_title("Residence-time distribution", fontsize=10)
    return _save(fig, Path(path))


def plot_axial(path: str | Path, prof: AxialProfile) -> Path:
    """Deposited fraction of the injected particles per wall area [m^-2] against the axial
    coordinate s [m], one step line per mapped patch (and all patches together)."""
    fig, ax = _figure()
    s = prof.edges
    scale = 1e-3 if (s[-1] - s[0]) < 0.5 else 1.0
    unit = "mm" if scale == 1e-3 else "m"
    for i, name in enumerate(prof.patches):
        if name == "all" and len(prof.patches) == 2:
            continue  # one patch: 'all' is the same line
        y = np.nan_to_num(prof.fraction_per_area[i]) * 1e-6
        ax.stairs(y, s / scale, label=f"{name} ({int(prof.count[i].sum())})",
                  color="black" if name == "all" else f"C{i % 10}",
                  linewidth=2.0 if name == "all" else 1.3)
    ax.set_xlabel(f"axial coordinate s [{unit}]")
    ax.set_ylabel("deposited fraction per area [mm$^{-2}$]")
    ax.set_title("Deposition along the flow axis", fontsize=10)
    ax.legend(fontsize=8, title="patch (particles)", title_fontsize=8)
    ax.set_ylim(bottom=0)
    return _save(fig, Path(path))
