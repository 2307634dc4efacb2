"""``tensiongym bench``: saved SB3 policies against the server-side
controllers, on the paper's scenarios and held-out seeds.

The scenario presets are ``tensiongym-sim``'s (``tensiongym-sim
scenarios`` resolves the names, seeds and length to the specs its bench
runs). The controllers (envelope PID, locked, Huh-style, link) run in
``tensiongym-sim bench`` (its own rows and series in ``controllers/``);
each policy drives a server batch, one env per seed, on the same specs
with the nominal vehicle at rest (``randomise: false``). Both are measured
by env-core's ``EpisodeMetrics`` on the same samples, and the envelope PID
is also run through the server (the ``residual`` mode with a zero residual
is the PID bit for bit) as a cross-check: its metrics must equal
``tensiongym-sim``'s, or the command fails. Writes ``metrics.csv``,
``metrics.json`` and ``series.json`` with ``tensiongym-sim bench``'s
schema (a policy's rows name it in ``controller``), then ``tensiongym
report``'s tables and figures from them (:mod:`tensiongym.cli.report`).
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

from .. import policy_file
from ..launcher import find_binary
from . import report, scenarios
from .requires import require

PID_VIA_SERVER = "envelope-pid (server)"


def add_parser(commands: Any) -> None:
    p = commands.add_parser("bench", help="evaluate policies and controllers on the paper's scenarios")
    p.add_argument("--policy", type=Path, action="append", default=[], help="a saved SB3 model (repeatable)")
    p.add_argument("--controllers", default="envelope-pid,locked,huh,link",
                   help="comma-separated, as tensiongym-sim bench's (empty: none)")
    p.add_argument("--scenarios", default="obstacles,d10,d20,d30,d40",
                   help="comma-separated presets: obstacles, flat, parked, dNN (tensiongym-sim scenarios)")
    p.add_argument("--seeds", default="1..3", help="A..B (inclusive) or a comma-separated list")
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


class Episodes:
    """One episode per seed of one scenario, all in one server batch.

    ``episodes`` are ``tensiongym-sim scenarios``' for the scenario: each a
    ``seed``, the reset ``spec`` and the metrics window."""

    def __init__(self, config: dict[str, Any], episodes: list[dict[str, Any]], server: str | None):
        from ..vector import TensionerVectorEnv

        self.envs = TensionerVectorEnv(len(episodes), server=server, config=config)
        self.episodes = episodes

    def run(self, act: Any) -> tuple[list[dict[str, float]], dict[str, np.ndarray]]:
        """Drives each env's episode with ``act(obs)``: each episode's row
        (bookkeeping, then the metrics) and the first seed's time series:
        every info column, at the steps whose centre of mass is in the
        metrics window (as ``tensiongym-sim bench`` records its series)."""
        n = len(self.episodes)
        shape = self.envs.single_observation_space.shape
        assert shape is not None  # a Box
        obs = np.zeros((n, *shape), np.float32)
        for i, episode in enumerate(self.episodes):
            mask = np.zeros(n, dtype=bool)
            mask[i] = True
            options = {"scenario": episode["spec"], "randomise": False, "reset_mask": mask}
            # The server seeds env i with seed + i (mod 2**64): env i gets `seed`.
            reset_obs, _ = self.envs.reset(seed=(episode["seed"] - i) % 2**64, options=options)
            obs[i] = reset_obs[i]
        window = [self.episodes[0][k] for k in ("measure_from_x", "end_x")]
        low, high = (-math.inf if window[0] is None else window[0]), (math.inf if window[1] is None else window[1])
        started = time.perf_counter()
        rows: list[dict[str, float] | None] = [None] * n
        series: dict[str, list[float]] = {k: [] for k in self.envs.info_columns}
        while any(r is None for r in rows):
            obs, _, terminated, truncated, info = self.envs.step(act(obs))
            if rows[0] is None and low <= info["x"][0] < high:
                for key, values in series.items():
                    values.append(float(info[key][0]))
            for i in map(int, np.flatnonzero(terminated | truncated)):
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


def _same(a: Any, b: Any) -> bool:
    """Equal, or both NaN (an unmeasured metric on both paths)."""
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def run(args: argparse.Namespace) -> int:
    require("bench", "matplotlib", *(("stable_baselines3",) if args.policy else ()))
    # tensiongym-sim checks the names, seeds and length, and resolves them
    # to the specs its own bench runs.
    resolved = scenarios.resolve(args.scenarios, args.seeds, args.length)
    seeds: list[int] = resolved["seeds"]
    controllers = [c for c in args.controllers.split(",") if c]
    policies = [(*load_policy(p), policy_name(p)) for p in args.policy]
    if not controllers and not policies:
        raise ValueError("nothing to bench: give --policy or --controllers")
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)

    rows: list[dict[str, Any]] = []
    runs: list[dict[str, Any]] = []
    if controllers:
        sim = find_binary("tensiongym-sim", "TENSIONGYM_SIM")
        done = subprocess.run(
            [str(sim), "bench", f"--controllers={','.join(controllers)}", f"--scenarios={args.scenarios}",
             f"--seeds={args.seeds}", f"--length={args.length!r}", "--out", str(out / "controllers")],
            capture_output=True, text=True,
        )
        if done.returncode == 2:
            raise ValueError(done.stderr.strip().removeprefix("tensiongym-sim: error: "))
        if done.returncode != 0:
            raise RuntimeError(f"tensiongym-sim bench failed:\n{done.stderr}")
        rows += report.read_rows(out / "controllers")
        runs += report.read_series(out / "controllers")

    pid_config = {"action_mode": "residual"}
    drivers: list[tuple[str, Any, dict[str, Any], Path | None]] = [
        (PID_VIA_SERVER, (lambda obs: np.zeros((len(seeds), 2), np.float32)), pid_config, None)
    ] + [(name, act, config, model) for (act, config, name), model in zip(policies, args.policy, strict=True)]
    pid_series: list[dict[str, Any]] = []
    model_version: int | None = None
    for name, act, config, model in drivers:
        for k, scenario in enumerate(resolved["scenarios"]):
            episodes = Episodes({**config, "scenario": {"kind": "flat", "speed_kmh": 20, "duration": 1}},
                                scenario["episodes"], args.server)
            model_version = episodes.envs.model_version
            if model is not None and k == 0:
                policy_file.check(model, model_version)
            try:
                results, series = episodes.run(act)
            finally:
                episodes.close()
            first = scenario["episodes"][0]
            entry = {"controller": name, "scenario": scenario["name"], "variant": "nominal", "seed": first["seed"],
                     "spec": first["spec"], "columns": series}
            (pid_series if name == PID_VIA_SERVER else runs).append(entry)
            for seed, result in zip(seeds, results, strict=False):
                rows.append({"controller": name, "scenario": scenario["name"], "seed": seed, **result})

    # The cross-check: the PID through the server is the harness's PID.
    by_key = {(r["controller"], r["scenario"], r["seed"]): r for r in rows}
    cross_check = [r for r in rows if r["controller"] == PID_VIA_SERVER]
    if "envelope-pid" in controllers:
        for scenario in resolved["scenarios"]:
            for seed in seeds:
                a = by_key[("envelope-pid", scenario["name"], seed)]
                b = by_key[(PID_VIA_SERVER, scenario["name"], seed)]
                diff = [k for k in a if k.startswith(("L_", "span_", "wheel", "derailed", "vertical", "heave"))
                        and not _same(a[k], b.get(k))]
                if diff:
                    raise RuntimeError(f"the server's envelope PID differs from tensiongym-sim's on "
                                       f"{scenario['name']}, seed {seed}: {diff[:5]}")
        rows = [r for r in rows if r["controller"] != PID_VIA_SERVER]
    else:
        runs += pid_series
    # The server's PID rows are kept in the meta, for checking.
    meta = {"seeds": seeds, "scenarios": [s["name"] for s in resolved["scenarios"]], "length_m": args.length,
            "model_version": model_version, "policies": [str(p) for p in args.policy],
            "policies_trained_on_model_version": [policy_file.trained_model_version(p) for p in args.policy],
            "controllers": controllers,
            "envelope_pid_via_server": [report.json_row(r) for r in cross_check]}
    report.write_rows(out, rows, meta)
    report.write_series(out, runs)
    report.report(out)
    return 0
