"""``tensiongym bench``: saved SB3 policies against the server-side
controllers, on the paper's scenarios and held-out seeds.

The controllers (envelope PID, locked, Huh-style, link) run in
``tensiongym-sim bench``; each policy drives a server batch, one env per
seed, on the same scenario specs with the nominal vehicle at rest
(``randomise: false``). Both are measured by env-core's ``EpisodeMetrics``
on the same samples, and the envelope PID is also run through the server
(the ``residual`` mode with a zero residual is the PID bit for bit) as a
cross-check: its metrics must equal ``tensiongym-sim``'s, or the command
fails. Writes ``metrics.json`` and ``metrics.csv`` with
``tensiongym-sim bench``'s schema (a policy's rows name it in
``controller``), prints the table, and draws the figures:
``L_of_t_obstacles.png``, ``span_tensions_obstacles.png``,
``L_distributions.png`` and ``ride.png`` (the controllers' own figures are
in ``controllers/``).
"""

from __future__ import annotations

import argparse
import json
import math
import pickle
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..launcher import find_binary
from . import scenarios
from .requires import require

CONTROLLERS = ("envelope-pid", "envelope-pid-paper", "locked", "huh", "link")
PID_VIA_SERVER = "envelope-pid (server)"


def add_parser(commands: Any) -> None:
    p = commands.add_parser("bench", help="evaluate policies and controllers on the paper's scenarios")
    p.add_argument("--policy", type=Path, action="append", default=[], help="a saved SB3 model (repeatable)")
    p.add_argument("--controllers", default="envelope-pid,locked,huh,link",
                   help=f"comma-separated, of {', '.join(CONTROLLERS)} (empty: none)")
    p.add_argument("--scenarios", default="obstacles,d10,d20,d30,d40", help="obstacles, flat, dNN")
    p.add_argument("--seeds", default="1..3", help="A..B (inclusive)")
    p.add_argument("--length", type=float, default=200.0, help="class-D rough-section length (m)")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--server", help="a running server's name (default: a private one)")
    p.set_defaults(run=run)


def stats_path(model: Path) -> Path:
    """The VecNormalize statistics saved beside ``model``: ``model.zip`` →
    ``vecnormalize.pkl``, ``best_model.zip`` → ``best_vecnormalize.pkl``,
    ``checkpoint.zip`` → ``checkpoint_vecnormalize.pkl``."""
    stem = model.stem
    prefix = stem[: -len("model")] if stem.endswith("model") else f"{stem}_"
    return model.with_name(f"{prefix}vecnormalize.pkl")


def policy_name(model: Path) -> str:
    return model.parent.name if model.stem == "model" else f"{model.parent.name}/{model.stem}"


def spec(name: str, seed: int, length: float) -> dict[str, Any]:
    """The reset's ``ScenarioSpec`` for ``name`` and ``seed``, as
    ``tensiongym-sim bench`` builds it."""
    if name == "obstacles":
        return {"kind": "obstacles", "speed_kmh": 30.0, "duration": 10.0}
    if name == "flat":
        return {"kind": "flat", "speed_kmh": 20.0, "duration": 10.0}
    config = scenarios.config(name)
    if config["kind"] != "iso8608":
        raise ValueError(f"scenario {name!r} is not a benchmark scenario: use obstacles, flat or dNN")
    return {"kind": "iso8608", "class": "D", "speed_kmh": config["speed_kmh"], "length": length, "seed": seed}


class Episodes:
    """One episode per seed of one scenario, all in one server batch."""

    def __init__(self, config: dict[str, Any], scenario: str, seeds: list[int], length: float, server: str | None):
        from ..vector import TensionerVectorEnv

        self.envs = TensionerVectorEnv(len(seeds), server=server, config=config)
        self.seeds = seeds
        self.scenario = scenario
        self.length = length

    def run(self, act: Any) -> tuple[list[dict[str, float]], dict[str, np.ndarray]]:
        """Drives each env's episode with ``act(obs)``: each episode's row
        (bookkeeping, then the metrics) and the first seed's time series."""
        n = len(self.seeds)
        obs = np.zeros((n, self.envs.single_observation_space.shape[0]), np.float32)
        for i, seed in enumerate(self.seeds):
            mask = np.zeros(n, dtype=bool)
            mask[i] = True
            options = {"scenario": spec(self.scenario, seed, self.length), "randomise": False, "reset_mask": mask}
            # The server seeds env i with seed + i (mod 2**64): env i gets `seed`.
            reset_obs, _ = self.envs.reset(seed=(seed - i) % 2**64, options=options)
            obs[i] = reset_obs[i]
        started = time.perf_counter()
        rows: list[dict[str, float] | None] = [None] * n
        series: dict[str, list[float]] = {}
        keys = ["time", "envelope_error_left", "envelope_error_right", "vertical_acceleration"] + [
            c for c in self.envs.info_columns if c.startswith("span_tension_left_")
        ]
        while any(r is None for r in rows):
            obs, _, terminated, truncated, info = self.envs.step(act(obs))
            if rows[0] is None:
                for key in keys:
                    series.setdefault(key, []).append(float(info[key][0]))
                series.setdefault("all_errors", []).extend(np.abs(info["envelope_error_left"]).tolist())
            for i in np.flatnonzero(terminated | truncated):
                if rows[i] is None:
                    metrics = info["episode_metrics"]
                    row = {"sim_seconds": float(info["time"][i]), "wall_seconds": time.perf_counter() - started,
                           "non_finite": float(info["non_finite"][i])}
                    row.update({k: float(metrics[k][i]) for k in self.envs.metric_names})
                    rows[i] = row
        return [r for r in rows if r is not None], {k: np.asarray(v) for k, v in series.items()}

    def close(self) -> None:
        self.envs.close()


def load_policy(model: Path) -> tuple[Any, dict[str, Any]]:
    """``act(obs)`` of a saved model (normalising with the statistics beside
    it, if any) and the env config it was trained with."""
    from stable_baselines3 import PPO, SAC

    if not model.is_file():
        raise FileNotFoundError(f"--policy {model}: no such file")
    config_path = model.with_name("config.json")
    config = json.loads(config_path.read_text()) if config_path.is_file() else {}
    for algo in (PPO, SAC):
        try:
            loaded = algo.load(model, device="cpu")
            break
        except (ValueError, KeyError, TypeError):
            continue
    else:
        raise ValueError(f"--policy {model}: not a PPO or SAC model")
    stats = stats_path(model)
    normalize = None
    if stats.is_file():
        with stats.open("rb") as f:
            normalize = pickle.load(f)
        normalize.training = False

    def act(obs: np.ndarray) -> np.ndarray:
        x = normalize.normalize_obs(obs) if normalize is not None else obs
        return predict_rows(loaded, x)

    return act, config


def predict_rows(model: Any, obs: np.ndarray) -> np.ndarray:
    """``model``'s deterministic actions, one row at a time: a batched
    forward pass rounds differently by batch size and row (the BLAS kernels
    block rows), and the closed loop amplifies that, so a policy's episode
    would depend on how many seeds ran beside it."""
    return np.stack([model.predict(row, deterministic=True)[0] for row in obs]).astype(np.float32)


def aggregate(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The mean over seeds per (controller, scenario), as the Rust harness."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["controller"], row["scenario"]), []).append(row)
    out = []
    for (controller, scenario), members in groups.items():
        agg: dict[str, Any] = {"controller": controller, "scenario": scenario, "seed": "mean", "seeds": len(members)}
        for key in members[0]:
            if key not in ("controller", "scenario", "seed"):
                values = [m[key] for m in members if m.get(key) is not None]
                agg[key] = sum(values) / len(members) if values else None
        out.append(agg)
    return out


def write_tables(out: Path, rows: list[dict[str, Any]], aggregates: list[dict[str, Any]], meta: dict[str, Any]) -> None:
    def clean(row: dict[str, Any]) -> dict[str, Any]:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()}

    (out / "metrics.json").write_text(json.dumps(
        {"meta": meta, "rows": [clean(r) for r in rows], "aggregates": [clean(a) for a in aggregates]}, indent=2) + "\n")
    keys = [k for k in rows[0] if k not in ("controller", "scenario", "seed")]
    lines = [",".join(["controller", "scenario", "seed", "seeds", *keys])]
    for row in rows + aggregates:
        cells = [str(row["controller"]), str(row["scenario"]), str(row["seed"]), str(row.get("seeds", ""))]
        for k in keys:
            v = row.get(k)
            cells.append("" if v is None or (isinstance(v, float) and not math.isfinite(v)) else repr(float(v)))
        lines.append(",".join(cells))
    (out / "metrics.csv").write_text("\n".join(lines) + "\n")


def headline(row: dict[str, Any]) -> dict[str, float]:
    """The table's columns: RMS |L − L0| (mm, mean of sides), peak upper-span
    tension (kN), wheel-off time (s), derailed (fraction), ride (m/s²)."""
    def get(key: str) -> float:
        v = row.get(key)
        return float("nan") if v is None else float(v)

    peaks = [get(k) for k in row if k.startswith("span_tension_peak_N_")]
    return {
        "L_rms_mm": 500.0 * (get("L_err_rms_m_left") + get("L_err_rms_m_right")),
        "peak_kN": 1e-3 * max(peaks) if peaks else float("nan"),
        "wheel_off_s": get("wheel_off_time_s_left") + get("wheel_off_time_s_right"),
        "derailed": max(get("derailed_left"), get("derailed_right")),
        "ride_m_s2": get("vertical_accel_rms_m_s2"),
    }


def print_table(aggregates: list[dict[str, Any]]) -> None:
    print(f"{'controller':<28} {'scenario':<10} {'RMS|L-L0| mm':>12} {'peak span kN':>12} "
          f"{'wheel off s':>11} {'derailed':>8} {'ride m/s2':>9}")
    for a in aggregates:
        h = headline(a)
        print(f"{a['controller']:<28} {a['scenario']:<10} {h['L_rms_mm']:>12.2f} {h['peak_kN']:>12.1f} "
              f"{h['wheel_off_s']:>11.2f} {h['derailed']:>8.2f} {h['ride_m_s2']:>9.3f}")


def _save(fig: Any, ax: Any, path: Path) -> None:
    """Grid, legend, layout; writes ``path`` and frees the figure."""
    import matplotlib.pyplot as plt

    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def figures(out: Path, series: dict[tuple[str, str], dict[str, np.ndarray]], aggregates: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = sorted({c for c, _ in series})
    on_obstacles = [(c, series[(c, "obstacles")]) for c in names if (c, "obstacles") in series]
    fig, ax = plt.subplots(figsize=(9, 4))
    for c, s in on_obstacles:
        ax.plot(s["time"], 1e3 * s["envelope_error_left"], label=c, lw=1)
    ax.set(xlabel="time (s)", ylabel="L − L0, left (mm)", title="Envelope error over the obstacle course")
    _save(fig, ax, out / "L_of_t_obstacles.png")

    fig, ax = plt.subplots(figsize=(9, 4))
    for c, s in on_obstacles:
        upper = np.max([v for k, v in s.items() if k.startswith("span_tension_left_")], axis=0)
        ax.plot(s["time"], 1e-3 * upper, label=c, lw=1)
    ax.set(xlabel="time (s)", ylabel="highest upper-span tension, left (kN)", title="Upper-span tension, obstacles")
    _save(fig, ax, out / "span_tensions_obstacles.png")

    roads = sorted({s for _, s in series if s.startswith("d")}, key=lambda s: float(s[1:]))
    fig, ax = plt.subplots(figsize=(9, 4))
    width = 0.8 / max(len(names), 1)
    for k, c in enumerate(names):
        data = [1e3 * series[(c, r)]["all_errors"] for r in roads if (c, r) in series]
        if data:
            ax.boxplot(data, positions=np.arange(len(data)) + k * width, widths=width * 0.9,
                       showfliers=False, patch_artist=True, label=c)
    ax.set_xticks(np.arange(len(roads)) + width * (len(names) - 1) / 2, roads)
    ax.set(xlabel="class-D road", ylabel="|L − L0| (mm)", title="Envelope error by speed (first seed)")
    _save(fig, ax, out / "L_distributions.png")

    fig, ax = plt.subplots(figsize=(9, 4))
    controllers = list(dict.fromkeys(a["controller"] for a in aggregates))
    scen = list(dict.fromkeys(a["scenario"] for a in aggregates))
    width = 0.8 / max(len(controllers), 1)
    for k, c in enumerate(controllers):
        values = [next((headline(a)["ride_m_s2"] for a in aggregates if a["controller"] == c and a["scenario"] == s),
                       np.nan) for s in scen]
        ax.bar(np.arange(len(scen)) + k * width, values, width, label=c)
    ax.set_xticks(np.arange(len(scen)) + width * (len(controllers) - 1) / 2, scen)
    ax.set(ylabel="vertical acceleration RMS (m/s²)", title="Ride")
    _save(fig, ax, out / "ride.png")


def run(args: argparse.Namespace) -> int:
    require("bench", "matplotlib", *(("stable_baselines3",) if args.policy else ()))
    seeds = scenarios.parse_seeds(args.seeds)
    names = [s for s in args.scenarios.split(",") if s]
    if not names:
        raise ValueError("--scenarios is empty")
    for name in names:
        spec(name, seeds[0], args.length)
    controllers = [c for c in args.controllers.split(",") if c]
    unknown = [c for c in controllers if c not in CONTROLLERS]
    if unknown:
        raise ValueError(f"unknown controller(s) {unknown}: use {', '.join(CONTROLLERS)}")
    if not (0 < args.length <= 10_000):
        raise ValueError(f"--length = {args.length}: must be above 0 and at most 10000 m")
    policies = [load_policy(p) + (policy_name(p),) for p in args.policy]
    if not controllers and not policies:
        raise ValueError("nothing to bench: give --policy or --controllers")
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)

    rows: list[dict[str, Any]] = []
    if controllers:
        sim = find_binary("tensiongym-sim", "TENSIONGYM_SIM")
        done = subprocess.run(
            [str(sim), "bench", "--controllers", ",".join(controllers), "--scenarios", ",".join(names),
             "--seeds", f"{seeds[0]}..{seeds[-1]}", "--length", str(args.length), "--out", str(out / "controllers")],
            capture_output=True, text=True,
        )
        if done.returncode != 0:
            raise RuntimeError(f"tensiongym-sim bench failed:\n{done.stderr}")
        rows += json.loads((out / "controllers" / "metrics.json").read_text())["rows"]

    series: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    pid_config = {"action_mode": "residual"}
    runs = [(PID_VIA_SERVER, (lambda obs: np.zeros((len(seeds), 2), np.float32)), pid_config)] + [
        (name, act, config) for act, config, name in policies
    ]
    for name, act, config in runs:
        for scenario in names:
            episodes = Episodes({**config, "scenario": {"kind": "flat", "speed_kmh": 20, "duration": 1}},
                                scenario, seeds, args.length, args.server)
            try:
                results, s = episodes.run(act)
            finally:
                episodes.close()
            series[(name, scenario)] = s
            for seed, result in zip(seeds, results):
                rows.append({"controller": name, "scenario": scenario, "seed": seed, **result})

    # The cross-check: the PID through the server is the harness's PID.
    by_key = {(r["controller"], r["scenario"], r["seed"]): r for r in rows}
    cross_check = [r for r in rows if r["controller"] == PID_VIA_SERVER]
    if "envelope-pid" in controllers:
        for scenario in names:
            for seed in seeds:
                a, b = by_key[("envelope-pid", scenario, seed)], by_key[(PID_VIA_SERVER, scenario, seed)]
                diff = [k for k in a if k.startswith(("L_", "span_", "wheel", "derailed", "vertical", "heave"))
                        and a[k] != b.get(k)]
                if diff:
                    raise RuntimeError(f"the server's envelope PID differs from tensiongym-sim's on {scenario}, "
                                       f"seed {seed}: {diff[:5]}")
        rows = [r for r in rows if r["controller"] != PID_VIA_SERVER]
    aggregates = aggregate(rows)
    # The server's PID rows are kept in the meta, for checking.
    write_tables(out, rows, aggregates, {"seeds": seeds, "scenarios": names, "length_m": args.length,
                                        "policies": [str(p) for p in args.policy], "controllers": controllers,
                                        "envelope_pid_via_server": cross_check})
    print_table(aggregates)
    figures(out, series, aggregates)
    print(f"wrote {out}/metrics.json, metrics.csv and figures")
    return 0
