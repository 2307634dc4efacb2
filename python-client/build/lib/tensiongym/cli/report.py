"""``tensiongym report DIR``: the bench's tables and figures, in one place.

Both benches write rows and nothing else: ``tensiongym-sim bench --out DIR``
(the controllers) and ``tensiongym bench --out DIR`` (policies next to the
controllers, which calls this at its end). ``DIR`` holds ``metrics.csv``
(one row per episode: ``controller``, ``scenario``, ``seed``, the run's
bookkeeping and env-core's ``EpisodeMetrics``; an empty cell is an
unmeasured metric) and, unless the bench skipped it, ``series.json`` (the
first seed's time series, named as the env's info columns). This writes
into ``DIR``:

- ``aggregates.csv``: per (controller, scenario), in first-seen order, the
  number of ``seeds`` and the mean over them of every column;
- ``headline.csv`` and ``headline.md``: the headline table (below), which it
  also prints;
- the figures, from ``series.json``: ``fig08_idler_vs_theta_ref.png``,
  ``fig09_envelope_length.png``, ``fig10_robustness.png``,
  ``fig13_span_tensions.png``, ``fig14_ride.png``,
  ``fig15_L_distributions.png`` (numbered as the paper's figures they
  follow) and ``headline.png``, each where the series have its data.

The headline metrics, one definition for both benches: per episode, a
metric kept per side counts its **worse side** (the larger of left and
right), the upper-span peak is the largest over the five spans and both
sides; the table gives the mean of these per-episode values over the seeds,
and, for the upper-span peak, also its 99th percentile (linear
interpolation between order statistics, numpy's default) and its maximum
over the seeds (:data:`SEED_PEAKS`). Over a family of courses, such as the
bench's ``obstacles-var`` (a variant of the obstacle course per seed), the
p99 is the headline peak: one course's peak is one sample of a chaotic
response, about ±1 kN from a small change of the course.
A track is as good as its worse side: either one derailing or losing a
wheel ends the comparison, so a mean over the sides would halve a one-sided
failure, and a sum of wheel-off times over the sides is not a time (it can
exceed the episode). Taking the worse side per episode, before the mean,
makes ``derailed`` the fraction of episodes in which either track derailed.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .requires import require

Row = dict[str, Any]
"""A row: ``controller`` and ``scenario`` (str), ``seed`` (int), and float
columns (NaN where unmeasured)."""

LABELS = ("controller", "scenario", "seed")

SERIES_KEYS = ("controller", "scenario", "variant", "seed", "spec", "columns")
"""What every run of ``series.json`` holds."""


def add_parser(commands: Any) -> None:
    p = commands.add_parser("report", help="draw a bench directory's tables and figures from its rows")
    p.add_argument("dir", type=Path, help="a directory written by tensiongym-sim bench or tensiongym bench")
    p.add_argument("--no-figures", action="store_true", help="the tables only (no matplotlib needed)")
    p.set_defaults(run=run)


# --- rows and series on disk -------------------------------------------------

def _number(text: str, where: str) -> float:
    if text == "":
        return math.nan
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{where}: {text!r} is not a number") from None


def read_rows(directory: Path) -> list[Row]:
    """The rows of ``directory/metrics.csv``; ``ValueError`` or
    ``FileNotFoundError`` naming what is wrong."""
    if not directory.is_dir():
        raise FileNotFoundError(f"{directory}: no such directory")
    path = directory / "metrics.csv"
    if not path.is_file():
        raise FileNotFoundError(
            f"{path}: no such file; write it with `tensiongym-sim bench --out {directory}` "
            f"or `tensiongym bench --out {directory}`")
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        header = reader.fieldnames or []
        missing = [c for c in LABELS if c not in header]
        if missing:
            raise ValueError(f"{path}: no {', '.join(missing)} column (a bench's metrics.csv has them)")
        rows = []
        for line, record in enumerate(reader, start=2):
            if None in record or None in record.values():
                raise ValueError(f"{path}, line {line}: {len(header)} cells expected")
            seed = record["seed"]
            if not seed.isdigit():
                raise ValueError(f"{path}, line {line}: seed {seed!r} is not an episode's seed "
                                 f"(a non-negative integer)")
            row: Row = {"controller": record["controller"], "scenario": record["scenario"], "seed": int(seed)}
            for key in header:
                if key not in LABELS:
                    row[key] = _number(record[key], f"{path}, line {line}, column {key}")
            rows.append(row)
    if not rows:
        raise ValueError(f"{path}: no rows")
    return rows


def write_rows(directory: Path, rows: list[Row], meta: dict[str, Any]) -> None:
    """Writes ``metrics.csv`` and ``metrics.json`` (``meta`` and ``rows``),
    as ``tensiongym-sim bench`` does; the columns are the first row's."""
    keys = list(rows[0])
    with (directory / "metrics.csv").open("w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(keys)
        for row in rows:
            writer.writerow([_cell(row.get(k)) for k in keys])
    document = {"meta": meta, "rows": [json_row(r) for r in rows]}
    (directory / "metrics.json").write_text(json.dumps(document, indent=2) + "\n")


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return "" if value is None else str(value)


def json_row(row: Row) -> Row:
    """``row`` with NaN as null: JSON has no NaN."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()}


def read_series(directory: Path) -> list[dict[str, Any]]:
    """The runs of ``directory/series.json``, each column as an array (null
    as NaN); empty if there is no such file."""
    path = directory / "series.json"
    if not path.is_file():
        return []
    try:
        runs: list[dict[str, Any]] = json.loads(path.read_text())["runs"]
        for run in runs:
            missing = [k for k in SERIES_KEYS if k not in run]
            if missing:
                raise KeyError(", ".join(missing))
            run["columns"] = {k: np.asarray(v, dtype=float) for k, v in run["columns"].items()}
            if "time" not in run["columns"]:
                raise KeyError("columns.time")
    except (ValueError, KeyError, TypeError, AttributeError) as e:
        reason = f"no {e.args[0]} in a run" if isinstance(e, KeyError) else str(e)
        raise ValueError(f"{path}: not a bench's series ({reason})") from None
    return runs


def write_series(directory: Path, runs: list[dict[str, Any]]) -> None:
    """Writes ``series.json`` in ``tensiongym-sim bench``'s form."""
    def column(values: Any) -> list[float | None]:
        return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float)]

    document = {"runs": [{**run, "columns": {k: column(v) for k, v in run["columns"].items()}} for run in runs]}
    (directory / "series.json").write_text(json.dumps(document))


# --- the tables --------------------------------------------------------------

def _groups(rows: list[Row]) -> dict[tuple[str, str], list[Row]]:
    """The rows per (controller, scenario), in first-seen order."""
    groups: dict[tuple[str, str], list[Row]] = {}
    for row in rows:
        groups.setdefault((row["controller"], row["scenario"]), []).append(row)
    return groups


def aggregates(rows: list[Row]) -> list[Row]:
    """Per (controller, scenario): ``seeds`` and the mean over them of every
    float column (NaN if any seed's is; a flag averages to the fraction of
    seeds that raised it)."""
    out = []
    for (controller, scenario), members in _groups(rows).items():
        mean: Row = {"controller": controller, "scenario": scenario, "seeds": len(members)}
        for key in members[0]:
            if key not in LABELS:
                mean[key] = sum(m[key] for m in members) / len(members)
        out.append(mean)
    return out


def _worse(row: Row, metric: str, optional: bool = False) -> float:
    """The worse side of per-side ``metric``: NaN if a side is unmeasured,
    or, if ``optional``, if the rows predate the metric."""
    if optional and f"{metric}_left" not in row:
        return math.nan
    left, right = row[f"{metric}_left"], row[f"{metric}_right"]
    return math.nan if math.isnan(left) or math.isnan(right) else max(left, right)


def _span_peak(row: Row) -> float:
    """The highest upper-span tension of the episode, over spans and sides."""
    peaks = [v for k, v in row.items() if k.startswith("span_tension_peak_N_")]
    return math.nan if not peaks or any(math.isnan(p) for p in peaks) else max(peaks)


HEADLINE: tuple[tuple[str, str, str, Callable[[Row], float]], ...] = (
    ("L_rms_mm", "RMS|L-L0| mm", ".2f", lambda r: 1e3 * _worse(r, "L_err_rms_m")),
    ("L_p95_mm", "p95 mm", ".2f", lambda r: 1e3 * _worse(r, "L_err_p95_m")),
    ("L_p99_mm", "p99 mm", ".2f", lambda r: 1e3 * _worse(r, "L_err_p99_m", optional=True)),
    ("L_max_mm", "max mm", ".2f", lambda r: 1e3 * _worse(r, "L_err_max_m")),
    ("span_peak_kN", "peak span kN", ".1f", lambda r: 1e-3 * _span_peak(r)),
    ("wheel_off_s", "wheel off s", ".2f", lambda r: _worse(r, "wheel_off_time_s")),
    ("tooth_disengagements", "teeth", ".1f", lambda r: _worse(r, "tooth_disengagements")),
    ("derailed", "derailed", ".2f", lambda r: _worse(r, "derailed")),
    ("ride_m_s2", "ride m/s2", ".3f", lambda r: r["vertical_accel_rms_m_s2"]),
    ("ride_wk_m_s2", "ride Wk m/s2", ".3f", lambda r: r.get("ride_wk_rms_m_s2", math.nan)),
    ("ride_vdv", "VDV m/s1.75", ".3f", lambda r: r.get("ride_vdv_m_s1_75", math.nan)),
)
"""The headline columns: (name, printed header, format, per-episode value).
Each is the worse side per episode (see the module's doc), then the mean
over seeds; L − L0 in mm (p99: NaN for rows from benches before it), tension in kN, time in s, ride (RMS hull
vertical acceleration, unweighted, sampled every 0.01 s) in m/s², ride Wk
(ISO 2631-1 W_k-weighted RMS from every physics step) in m/s² and VDV
(ISO 2631-1 vibration dose value) in m/s^1.75. Rows from benches before
the ISO 2631-1 metrics have no such columns: those two read NaN."""


SEED_PEAKS: tuple[tuple[str, str, str, float], ...] = (
    ("span_p99_kN", "p99 span kN", ".1f", 99.0),
    ("span_max_kN", "max span kN", ".1f", 100.0),
)
"""The upper-span peak's statistics over the seeds, beside its mean:
(name, printed header, format, percentile of the per-episode peaks, kN)."""

COLUMNS: tuple[tuple[str, str, str], ...] = tuple(
    column
    for name, header, spec, _ in HEADLINE
    for column in ((name, header, spec), *((n, h, f) for n, h, f, _ in SEED_PEAKS if name == "span_peak_kN"))
)
"""The headline table's columns after the labels, in order: (name, printed
header, format)."""


def headline(rows: list[Row]) -> list[Row]:
    """The headline table: per (controller, scenario), ``seeds``, each
    :data:`HEADLINE` column's mean over the seeds and the span peak's
    :data:`SEED_PEAKS` (NaN if any seed's peak is unmeasured)."""
    table = []
    for (controller, scenario), members in _groups(rows).items():
        entry: Row = {"controller": controller, "scenario": scenario, "seeds": len(members)}
        means: Row = {}
        for name, _, _, per_episode in HEADLINE:
            try:
                means[name] = sum(per_episode(m) for m in members) / len(members)
            except KeyError as e:
                raise ValueError(f"metrics.csv has no column {e} (needed for {name})") from None
        peaks = [1e-3 * _span_peak(m) for m in members]
        for name, _, _, q in SEED_PEAKS:
            means[name] = math.nan if any(math.isnan(p) for p in peaks) else float(np.percentile(peaks, q))
        entry.update((name, means[name]) for name, _, _ in COLUMNS)
        table.append(entry)
    return table


def _write_csv(path: Path, table: list[Row]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(list(table[0]))
        for entry in table:
            writer.writerow([_cell(v) for v in entry.values()])


def _formatted(table: list[Row]) -> list[list[str]]:
    """The headline as text cells, header first."""
    cells = [["controller", "scenario", "seeds", *(header for _, header, _ in COLUMNS)]]
    for e in table:
        cells.append([e["controller"], e["scenario"], str(e["seeds"]),
                      *(format(e[name], spec) for name, _, spec in COLUMNS)])
    return cells


def headline_text(table: list[Row]) -> str:
    """The headline as aligned text (names left, numbers right)."""
    cells = _formatted(table)
    widths = [max(len(row[k]) for row in cells) for k in range(len(cells[0]))]
    lines = []
    for row in cells:
        parts = [c.ljust(w) if k < 2 else c.rjust(w) for k, (c, w) in enumerate(zip(row, widths, strict=False))]
        lines.append("  ".join(parts).rstrip())
    return "\n".join(lines) + "\n"


def headline_markdown(table: list[Row]) -> str:
    cells = _formatted(table)
    escape = [[c.replace("|", "\\|") for c in row] for row in cells]
    lines = ["| " + " | ".join(escape[0]) + " |", "|" + "---|" * len(escape[0])]
    lines += ["| " + " | ".join(row) + " |" for row in escape[1:]]
    return "\n".join(lines) + "\n"


# --- the figures ---------------------------------------------------------------

PANEL = (14.0, 4.2)
"""Size of one panel row (in)."""


def _new(rows: int, columns: int = 1) -> tuple[Any, list[Any]]:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, columns, figsize=(PANEL[0], PANEL[1] * rows), squeeze=False)
    return fig, list(axes.flat)


def _save(fig: Any, axes: list[Any], path: Path, written: list[Path]) -> None:
    import matplotlib.pyplot as plt

    for ax in axes:
        if ax.has_data():
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        else:
            ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    written.append(path)


def _nominal(runs: list[dict[str, Any]], kind: str | None = None) -> list[dict[str, Any]]:
    return [r for r in runs if r["variant"] == "nominal" and (kind is None or r["spec"]["kind"] == kind)]


def _line(ax: Any, run: dict[str, Any], column: str, scale: float, label: str) -> None:
    c = run["columns"]
    ax.plot(c["time"], scale * c[column], lw=0.9, label=label)


def figures(directory: Path, runs: list[dict[str, Any]], table: list[Row]) -> list[Path]:
    """Draws every figure the series have data for into ``directory``;
    returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    written: list[Path] = []
    deg, mm = 180.0 / math.pi, 1e3
    obstacles = _nominal(runs, "obstacles")

    # Fig. 8: the envelope PID's idler angle against θref over the obstacles.
    pid = next((r for r in obstacles if r["controller"] == "envelope-pid"), None)
    if pid is not None:
        fig, axes = _new(2)
        for ax, side in zip(axes, ("left", "right"), strict=False):
            _line(ax, pid, f"idler_angle_{side}", deg, "θ")
            _line(ax, pid, f"theta_ref_{side}", deg, "θref")
            ax.set(title=f"Envelope PID, obstacles, {side}: idler angle θ and θref (solved at each sample)",
                   xlabel="t (s)", ylabel="angle (deg)")
        _save(fig, axes, directory / "fig08_idler_vs_theta_ref.png", written)

    # Fig. 9: L − L0 of every controller and policy, one panel per scenario.
    scenarios = list(dict.fromkeys(r["scenario"] for r in _nominal(runs)))
    if scenarios:
        fig, axes = _new(len(scenarios))
        for ax, scenario in zip(axes, scenarios, strict=False):
            for run in _nominal(runs):
                if run["scenario"] == scenario:
                    _line(ax, run, "envelope_error_left", mm, run["controller"])
            ax.set(title=f"L − L0, left, {scenario}", xlabel="t (s)", ylabel="L − L0 (mm)")
        _save(fig, axes, directory / "fig09_envelope_length.png", written)

    # Fig. 10: the envelope PID on the obstacles with changed hydraulics,
    # the nominal run last so that it is drawn on top.
    robust = [r for r in runs if r["controller"] == "envelope-pid" and r["spec"]["kind"] == "obstacles"]
    robust.sort(key=lambda r: r["variant"] == "nominal")
    if any(r["variant"] != "nominal" for r in robust):
        fig, axes = _new(2)
        for run in robust:
            c = run["columns"]
            axes[0].plot(c["time"], mm * c["envelope_error_left"], lw=0.9, label=run["variant"])
            axes[1].plot(c["time"], deg * (c["idler_angle_left"] - c["theta_ref_left"]), lw=0.9,
                         label=run["variant"])
        axes[0].set(title="Envelope PID, obstacles, left: L − L0", xlabel="t (s)", ylabel="L − L0 (mm)")
        axes[1].set(title="Envelope PID, obstacles, left: θ − θref", xlabel="t (s)", ylabel="θ − θref (deg)")
        _save(fig, axes, directory / "fig10_robustness.png", written)

    # Fig. 13: the five upper-span tensions, one panel per controller.
    if obstacles:
        fig, axes = _new(math.ceil(len(obstacles) / 2), 2)
        for ax, run in zip(axes, obstacles, strict=False):
            for column in run["columns"]:
                if column.startswith("span_tension_left_"):
                    _line(ax, run, column, 1e-3, column.removeprefix("span_tension_left_"))
            ax.set(title=f"{run['controller']}, obstacles, left: upper-span tensions", xlabel="t (s)",
                   ylabel="tension (kN)")
        _save(fig, axes, directory / "fig13_span_tensions.png", written)

    # Fig. 14: ride over the obstacles.
    if obstacles:
        fig, axes = _new(2)
        for run in obstacles:
            _line(axes[0], run, "heave", mm, run["controller"])
            _line(axes[1], run, "vertical_acceleration", 1.0, run["controller"])
        axes[0].set(title="Hull heave, obstacles", xlabel="t (s)", ylabel="heave (mm)")
        axes[1].set(title="Hull vertical acceleration, obstacles", xlabel="t (s)", ylabel="acceleration (m/s²)")
        _save(fig, axes, directory / "fig14_ride.png", written)

    # Fig. 15: distributions of L − L0 on the ISO 8608 roads, by speed.
    roads = sorted({(r["spec"]["speed_kmh"], r["scenario"]) for r in _nominal(runs, "iso8608")})
    if roads:
        fig, axes = _new(math.ceil(len(roads) / 2), 2)
        for ax, (_, scenario) in zip(axes, roads, strict=False):
            members = [r for r in _nominal(runs) if r["scenario"] == scenario]
            errors = [mm * r["columns"]["envelope_error_left"] for r in members]
            finite = np.concatenate([e[np.isfinite(e)] for e in errors])
            bins = np.linspace(finite.min(), finite.max(), 41) if finite.size else 40
            for run, e in zip(members, errors, strict=False):
                ax.hist(e[np.isfinite(e)], bins=bins, histtype="step", lw=1.2, label=run["controller"])
            ax.set(title=f"L − L0, left, {scenario}", xlabel="L − L0 (mm)", ylabel="samples")
        _save(fig, axes, directory / "fig15_L_distributions.png", written)

    # The headline by scenario and controller.
    if table:
        shown = [("L_rms_mm", "RMS |L − L0| (mm)"), ("span_peak_kN", "peak upper-span tension (kN)"),
                 ("wheel_off_s", "time with a wheel off, worse side (s)"),
                 ("ride_m_s2", "RMS vertical acceleration (m/s²)")]
        controllers = list(dict.fromkeys(e["controller"] for e in table))
        names = list(dict.fromkeys(e["scenario"] for e in table))
        width = 0.8 / len(controllers)
        fig, axes = _new(len(shown))
        for ax, (column, label) in zip(axes, shown, strict=False):
            for k, controller in enumerate(controllers):
                values = [next((e[column] for e in table if e["controller"] == controller and e["scenario"] == s),
                               math.nan) for s in names]
                ax.bar(np.arange(len(names)) + k * width, values, width, label=controller)
            ax.set_xticks(np.arange(len(names)) + width * (len(controllers) - 1) / 2, names)
            ax.set(title=f"{label}, mean over seeds", ylabel=label)
        _save(fig, axes, directory / "headline.png", written)
    return written


# --- the command ---------------------------------------------------------------

def report(directory: Path, draw: bool = True) -> list[Row]:
    """Writes ``directory``'s tables (and, with ``draw``, its figures),
    prints the headline and what it wrote; returns the headline table."""
    if draw:
        require("report", "matplotlib")
    rows = read_rows(directory)
    runs = read_series(directory) if draw else []
    table = headline(rows)
    _write_csv(directory / "aggregates.csv", aggregates(rows))
    _write_csv(directory / "headline.csv", table)
    (directory / "headline.md").write_text(headline_markdown(table))
    print(headline_text(table), end="")
    try:
        written = figures(directory, runs, table) if draw else []
    except KeyError as e:
        raise ValueError(f"{directory / 'series.json'}: a run has no {e} (not a bench's series)") from None
    print(f"wrote {directory}/aggregates.csv, headline.csv, headline.md"
          + "".join(f", {p.name}" for p in written))
    if draw and not runs:
        print(f"no time-series figures: {directory}/series.json is missing (a bench run with --no-series)")
    return table


def run(args: argparse.Namespace) -> int:
    report(args.dir, draw=not args.no_figures)
    return 0
