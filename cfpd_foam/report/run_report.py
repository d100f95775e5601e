"""The report of a finished run: ``report.md`` with its PNG plots, the deposition map
(``deposition.vtp``) and the deposition against the flow axis (``deposition_axial.csv``).

Everything is read from the run folder (``summary.json`` and the trajectory file, through
``io.run_reader``) so that a report can be made again later for any finished run; the
mesh comes from the case named in the summary (from its cache), unless the caller passes
it.  A run without a trajectory file (``output.hdf5 false``) gets the sections the
summary alone gives (fates, efficiencies, dimensionless numbers).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..io.deposition import (
    AxialProfile,
    DepositionMap,
    axial_profile,
    deposition_map,
    flow_axis,
    write_axial_csv,
    write_deposition_vtp,
)
from ..io.run_reader import ParticleTable, check_run_dir, read_particles, read_summary, read_tracks
from ..mesh import TetMesh
from . import plots
from .stats import dimensionless, residence_times, time_stats, wilson_interval

log = logging.getLogger(__name__)

REPORT_FILE = "report.md"


@dataclass
class Report:
    """What ``write_report`` made: the files (name -> path) and the notes on what was left
    out (e.g. no trajectory file) or how a figure was made."""

    path: Path
    files: dict[str, Path] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    fate_rows: list[tuple[str, str, int, float, float, float]] = field(default_factory=list)


def fate_rows(summary: dict[str, Any]) -> list[tuple[str, str, int, float, float, float]]:
    """(fate, patch, count, fraction, Wilson 95 % low, high) for every patch that collected
    or let out particles, then the active ones, from a run summary."""
    n = int(summary["injected"])
    rows = []
    for fate in ("deposited", "escaped"):
        for patch, c in summary[fate]["per_patch"].items():
            rows.append((fate, patch, int(c), c / n if n else float("nan"),
                         *wilson_interval(int(c), n)))
    a = int(summary["active"])
    rows.append(("active", "", a, a / n if n else float("nan"), *wilson_interval(a, n)))
    return rows


def _g(x: Any, fmt: str = ".4g") -> str:
    return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, fmt)


def _table(head: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    out += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
    return out


def _load_mesh(summary: dict[str, Any]) -> tuple[TetMesh, np.ndarray]:
    from ..foam import load_case

    case = summary.get("case")
    if not case or not Path(case).is_dir():
        raise FileNotFoundError(f"the run's case {case!r} is not there any more")
    lc = load_case(case, summary.get("flow_time"))
    n_run = summary.get("n_tets")
    if n_run is not None and int(n_run) != lc.mesh.n_tets:
        raise ValueError(f"the case's mesh has {lc.mesh.n_tets} tets, the run's had {n_run}: "
                         "it changed after the run")
    return lc.mesh, lc.U_vert


def _fates_section(summary: dict[str, Any], rows) -> list[str]:
    n = int(summary["injected"])
    times = {"deposited": summary.get("deposition_time", {}),
             "escaped": summary.get("transit_time", {})}
    body = []
    for fate, patch, c, f, lo, hi in rows:
        t = times.get(fate, {}).get(patch) or {}
        body.append([fate, patch or "-", str(c), f"{100 * f:.2f} %" if n else "-",
                     f"{100 * lo:.2f} – {100 * hi:.2f} %" if n else "-",
                     _g(t.get("mean")), _g(t.get("median"))])
    a, d, e = summary["active"], summary["deposited"]["total"], summary["escaped"]["total"]
    lines = ["## Fates", ""]
    lines += _table(["fate", "patch", "particles", "share", "95 % CI (Wilson)",
                     "mean t [s]", "median t [s]"], body)
    lines += ["", f"Check: injected {n} = active {a} + deposited {d} + escaped {e}"
              + (" — ok." if n == a + d + e else " — **MISMATCH**."), "",
              "The share of a patch is its capture (or escape) efficiency: particles on it / "
              "injected.  The interval is the Wilson score interval at 95 % (z = 1.960): "
              "the particles do not interact, so each is an independent Bernoulli trial.  "
              "t is the time from injection to the fate."]
    if a:
        lines.append(f"  {a} particles were still in the domain when the run ended, so the "
                     "efficiencies are those reached by then.")
    return lines


def _residence_section(table: ParticleTable, summary: dict[str, Any], out: Path,
                       rep: Report) -> list[str]:
    t_end = float(summary.get("end_time_s", np.nan))
    times = residence_times(table, t_end)
    body = []
    for k in ("deposited", "escaped", "active"):
        s = time_stats(times[k])
        body.append([k + (" (censored)" if k == "active" else ""), str(s["count"]),
                     _g(s["mean"]), _g(s["median"]), _g(s["p10"]), _g(s["p90"]),
                     _g(s["max"])])
    span = t_end - float(table.t_inject.min()) if table.n else 1.0
    rep.files["residence_time.png"] = plots.plot_residence(out / "residence_time.png", times,
                                                           span)
    lines = ["## Residence times", ""]
    lines += _table(["fate", "particles", "mean [s]", "median [s]", "10 % [s]", "90 % [s]",
                     "max [s]"], body)
    lines += ["", "Time from injection to deposition or escape (the engine records each "
              "particle's fate time within its step); a particle still active at the end "
              f"of the run (t = {_g(t_end)} s) counts with t_end - t_inject, a lower bound.",
              "", "![residence times](residence_time.png)"]
    return lines


def _deposition_section(mesh: TetMesh, U_vert: np.ndarray | None, table: ParticleTable,
                        summary: dict[str, Any], out: Path, rep: Report,
                        axis: np.ndarray | None, bins: int
                        ) -> tuple[list[str], DepositionMap, np.ndarray]:
    t_end = float(summary.get("end_time_s", np.nan))
    duration = t_end - float(table.t_inject.min()) if table.n else 0.0
    dmap = deposition_map(mesh, table, duration)
    origin, e, how = flow_axis(mesh, U_vert, axis)
    prof: AxialProfile = axial_profile(mesh, dmap, origin, e, bins)
    rep.files["deposition.vtp"] = write_deposition_vtp(out / "deposition.vtp", mesh, dmap)
    rep.files["deposition_axial.csv"] = write_axial_csv(out / "deposition_axial.csv", prof,
                                                        how)
    rep.files["deposition_axial.png"] = plots.plot_axial(out / "deposition_axial.png", prof)
    body = []
    for i, name in enumerate(prof.patches):
        if name == "all" and len(prof.patches) == 2:
            continue  # one patch: the same row again
        c, area = int(prof.count[i].sum()), float(prof.area[i].sum())
        body.append([name, str(c), _g(area * 1e6), _g(c / area / duration if duration > 0
                                                      and area > 0 else None),
                     _g(c / area / max(dmap.n_injected, 1) * 1e-6 if area > 0 else None),
                     _g(float(dmap.count[dmap.patch == mesh.patch_names.index(name)].max())
                        if name != "all" else float(dmap.count.max(initial=0)))])
    lines = ["## Deposition map", ""]
    lines += _table(["patch", "particles", "area [mm²]", "mean flux [m⁻² s⁻¹]",
                     "fraction per mm²", "most on one face"], body)
    lines += ["", f"`deposition.vtp`: the {dmap.faces.size} triangles of the wall patches "
              "(cell data `patch`, `count`, `area` [m²], `flux` [particles m⁻² s⁻¹ over the "
              f"run's {_g(duration)} s], `fraction_per_area` [m⁻²] of the injected "
              "particles); colour by `flux` in ParaView.  Each deposited particle is put on "
              "the nearest face of its patch to its final centre.",
              "", f"`deposition_axial.csv`: the same against s = (x − origin) · e in {bins} "
              f"bins (face centroids), e = ({', '.join(f'{v:.3g}' for v in e)}), origin "
              f"({', '.join(f'{v:.3g}' for v in origin)}) m, {how}.", "",
              "![deposition along the axis](deposition_axial.png)"]
    if dmap.n_unmatched:
        lines.append(f"\n{dmap.n_unmatched} particles were matched over their whole patch "
                     "(their tet's wall list missed the face).")
    return lines, dmap, e


def write_report(run_dir: str | Path, mesh: TetMesh | None = None,
                 U_vert: np.ndarray | None = None, axis: np.ndarray | None = None,
                 bins: int = 40, render: bool = True) -> Report:
    """Write ``report.md``, its plots and the deposition map into a finished run's folder.

    Args:
        run_dir: the run folder (holds ``summary.json``).
        mesh, U_vert: the run's TetMesh and vertex velocities (P, 3) [m/s]; default: load
            the case named in the summary (from its cache).
        axis: (3,) direction of the axial coordinate; default ``io.deposition.flow_axis``.
        bins: number of axial bins.
        render: also draw the tracks and the deposition map with pyvista (off-screen).
    Returns:
        the Report (files written, notes on what was left out).
    Raises:
        io.run_reader.RunReadError if the folder is not a finished run or a file is damaged.
    """
    out = check_run_dir(run_dir)
    summary = read_summary(out)
    rep = Report(path=out / REPORT_FILE)
    table = read_particles(out)
    rows = fate_rows(summary)
    rep.fate_rows = rows
    settings = summary.get("settings", {})
    lines = [f"# Run report: {summary.get('run', out.name)}", "",
             f"Case `{summary.get('case', '?')}` at flow time {summary.get('flow_time', '?')}"
             f" ({summary.get('n_tets', '?')} tets); model {settings.get('model', '?')}, "
             f"{summary['injected']} particles, Δt = {_g(settings.get('delta_t'))} s, run "
             f"ended at t = {_g(summary.get('end_time_s'))} s (endTime "
             f"{_g(settings.get('end_time'))} s).", ""]
    lines += _fates_section(summary, rows)
    rep.files["capture_efficiency.png"] = plots.plot_efficiency(
        out / "capture_efficiency.png", rows, int(summary["injected"]))
    lines += ["", "![fates and capture efficiency](capture_efficiency.png)", ""]
    lines += ["## Dimensionless numbers (at injection)", ""]
    lines += _table(["quantity", "value", "definition"],
                    [list(r) for r in dimensionless(summary.get("particles", {}))])
    lines.append("")
    if table is None:
        rep.notes.append("no trajectory file (output.hdf5 false): no residence times, "
                         "deposition map or track picture")
    else:
        lines += _residence_section(table, summary, out, rep)
        lines.append("")
        try:
            if mesh is None:
                mesh, U_vert = _load_mesh(summary)
        except Exception as exc:  # the case may be gone or changed: say so, go on
            rep.notes.append(f"no deposition map: the case's mesh could not be read ({exc})")
            mesh = None
        sec = None
        if mesh is not None:
            try:
                sec, dmap, e = _deposition_section(mesh, U_vert, table, summary, out, rep,
                                                   axis, bins)
            except ValueError as exc:  # the run does not fit this mesh
                rep.notes.append(f"no deposition map: {exc}")
        if sec is not None:
            lines += sec + [""]
            if render:
                lines += _render_section(out, mesh, dmap, e, rep)
    if rep.notes:
        lines += ["## Not in this report", ""] + [f"- {n}" for n in rep.notes] + [""]
    lines += ["## Files", ""] + [f"- `{k}`" for k in sorted(rep.files)] + [""]
    rep.path.write_text("\n".join(lines))
    rep.files[REPORT_FILE] = rep.path
    return rep


def _render_section(out: Path, mesh: TetMesh, dmap: DepositionMap, e: np.ndarray,
                    rep: Report) -> list[str]:
    from .render import render_deposition, render_tracks

    tracks = read_tracks(out)
    lines = ["## Pictures", ""]
    try:
        if tracks is not None and tracks.counts.size:
            p, k = render_tracks(out / "tracks.png", mesh, dmap, tracks, e)
            rep.files["tracks.png"] = p
            lines += [f"{k} of the {tracks.counts.size} recorded tracks, coloured by fate, "
                      "in the walls:", "", "![tracks](tracks.png)", ""]
        rep.files["deposition_map.png"] = render_deposition(out / "deposition_map.png", mesh,
                                                            dmap, e)
        lines += ["Deposited fraction of the injected particles per mm² of wall:", "",
                  "![deposition map](deposition_map.png)", ""]
    except Exception as exc:  # no OpenGL at all: the report stands without the pictures
        log.warning("no off-screen rendering (%s); the report has no pictures", exc)
        rep.notes.append(f"no pictures: off-screen rendering failed ({exc})")
    return lines
