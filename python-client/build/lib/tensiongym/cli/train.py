"""``tensiongym train``: train a tensioner policy with stable-baselines3.

Writes into ``--out``: ``model.zip`` and ``vecnormalize.pkl`` (the final
policy and its observation/reward statistics), ``best_model.zip`` and
``best_vecnormalize.pkl`` (the best on the held-out evaluation),
``checkpoint.zip`` / ``checkpoint_vecnormalize.pkl`` (resumable with
``--resume``), ``config.json`` (the env config the policy expects), ``policy.json``
(the model version it is trained on, :mod:`tensiongym.policy_file`),
``command.txt``, ``monitor.csv`` (training episodes), ``evaluations.csv``
(each evaluation next to the envelope PID on the same seeds),
``training_curve.png`` and TensorBoard logs in ``tb/``.
"""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .. import policy_file
from . import scenarios
from .bench import predict_rows
from .report import HEADLINE
from .requires import require

EVAL_SEED_BASE = 1_000_000
"""Evaluation episodes draw from seeds EVAL_SEED_BASE + k, far from the
training seeds (``--seed`` + env index + episode draws)."""


def add_parser(commands: Any) -> None:
    p = commands.add_parser("train", help="train a policy (SB3) and evaluate it against the envelope PID")
    p.add_argument("--algo", choices=["ppo", "sac"], default="ppo")
    p.add_argument("--timesteps", type=int, default=200_000, help="agent steps over all envs")
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--action-mode", choices=["valve", "setpoint", "residual"], default="residual")
    p.add_argument("--scenario", default="train", help="train, obstacles, flat or dNN")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--eval-every", type=int, default=50_000, help="agent steps between evaluations")
    p.add_argument("--eval-episodes", type=int, default=4, help="held-out episodes per evaluation")
    p.add_argument("--checkpoint-every", type=int, default=50_000, help="agent steps between checkpoints")
    p.add_argument("--resume", action="store_true", help="continue from --out's checkpoint")
    p.add_argument("--server", help="a running server's name (default: a private one)")
    p.add_argument("--threads", type=int, default=0, help="the batch's threads on the server (0: all cores)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--config", type=_json_object, default={},
                   help="env config sections as a JSON object (or @FILE), e.g. "
                        "'{\"reward\": {\"peak_weight\": 0.3}}'; a \"scenario\" object is merged "
                        "over --scenario's")
    p.add_argument("--policy-kwargs", type=lambda text: _json_object(text, "--policy-kwargs"), default={},
                   help="SB3 policy_kwargs as a JSON object (or @FILE), e.g. '{\"log_std_init\": -1.5}' "
                        "(a smaller initial action noise, so that a residual policy starts near the PID)")
    p.add_argument("--mirrored", action="store_true",
                   help="PPO only: one network acts for both sides on mirrored observations, so the "
                        "policy is exactly left/right symmetric (tensiongym.mirrored)")
    p.set_defaults(run=run)


def _json_object(text: str, option: str = "--config") -> dict[str, Any]:
    """A JSON-object option's value, inline or ``@FILE``."""
    source = option
    if text.startswith("@"):
        source = f"{option} file {text[1:]}"
        try:
            text = Path(text[1:]).read_text()
        except OSError as e:
            raise argparse.ArgumentTypeError(f"{source}: {e.strerror}") from e
    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise argparse.ArgumentTypeError(f"{source} is not JSON: {e}") from e
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"{source} must be a JSON object, not {type(value).__name__}")
    return value


def _check(args: argparse.Namespace) -> dict[str, Any]:
    for name in ("timesteps", "num_envs", "eval_every", "eval_episodes", "checkpoint_every"):
        value = getattr(args, name)
        if value < 1:
            raise ValueError(f"--{name.replace('_', '-')} = {value}: must be ≥ 1")
    if args.seed < 0:
        raise ValueError(f"--seed = {args.seed}: must be ≥ 0")
    if args.mirrored and args.algo != "ppo":
        raise ValueError(f"--mirrored works with --algo ppo, not {args.algo}")
    if args.resume and not (args.out / "checkpoint.zip").is_file():
        raise FileNotFoundError(f"--resume: no checkpoint in {args.out}")
    extra = dict(args.config)
    if "action_mode" in extra:
        raise ValueError("--config: set the action mode with --action-mode, not in --config")
    scenario = scenarios.config(args.scenario)
    overrides = extra.pop("scenario", {})
    if not isinstance(overrides, dict):
        raise ValueError(f"--config: \"scenario\" must be an object, not {overrides!r}")
    return {**extra, "action_mode": args.action_mode, "scenario": {**scenario, **overrides}}


def _evaluate(envs: Any, normalize: Any, policy: Any, episodes: int) -> list[dict[str, float]]:
    """One episode per env of ``envs`` (seeded EVAL_SEED_BASE + k), acting
    with ``policy(normalised obs)`` (``None``: zero actions, the PID in
    residual mode): each episode's return and metrics."""
    envs.seed(EVAL_SEED_BASE)
    obs = envs.reset()
    results: list[dict[str, float] | None] = [None] * episodes
    returns = np.zeros(episodes)
    while any(r is None for r in results):
        if policy is None:
            actions = np.zeros((episodes, 2), np.float32)
        else:
            actions = policy(normalize.normalize_obs(obs) if normalize is not None else obs)
        obs, rewards, dones, infos = envs.step(actions)
        for i in range(episodes):
            if results[i] is None:
                returns[i] += rewards[i]
                if dones[i]:
                    results[i] = {"return": float(returns[i]), **infos[i].get("episode_metrics", {})}
    return [r for r in results if r is not None]


def _summary(results: list[dict[str, float]]) -> dict[str, float]:
    """The held-out episodes' mean return and the report's headline metrics
    (:data:`report.HEADLINE`: the worse side per episode, then the mean), so
    that ``evaluations.csv`` and ``tensiongym report`` measure alike."""
    per_episode = {name: value for name, _, _, value in HEADLINE}

    def mean(value: Callable[[dict[str, float]], float]) -> float:
        return float(np.mean([value(r) for r in results]))

    return {
        "return": mean(lambda r: r["return"]),
        "L_err_rms_mm": mean(per_episode["L_rms_mm"]),
        "peak_upper_span_kN": mean(per_episode["span_peak_kN"]),
        "wheel_off_time_s": mean(per_episode["wheel_off_s"]),
        "derailed": mean(per_episode["derailed"]),
        "vertical_accel_rms_m_s2": mean(per_episode["ride_m_s2"]),
    }


def _plot(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    parts = sorted(out.glob("monitor.part*.csv"), key=lambda p: int(p.stem.removeprefix("monitor.part")))
    episodes: list[list[str]] = []
    for monitor in [*parts, out / "monitor.csv"]:
        if monitor.is_file():
            episodes += list(csv.reader(line for line in monitor.open() if not line.startswith("#")))[1:]
    if episodes:
        lengths = np.cumsum([float(r[1]) for r in episodes])
        top.plot(lengths, [float(r[0]) for r in episodes], ".", ms=2, alpha=0.4, label="training episodes")
    evals = out / "evaluations.csv"
    if evals.is_file():
        rows = list(csv.DictReader(evals.open()))
        steps = [int(r["timesteps"]) for r in rows]
        top.plot(steps, [float(r["return"]) for r in rows], "o-", label="policy, held-out seeds")
        top.plot(steps, [float(r["pid_return"]) for r in rows], "k--", label="envelope PID, same seeds")
        bottom.plot(steps, [float(r["L_err_rms_mm"]) for r in rows], "o-", label="policy")
        bottom.plot(steps, [float(r["pid_L_err_rms_mm"]) for r in rows], "k--", label="envelope PID")
    top.set_ylabel("episode return")
    bottom.set_ylabel("RMS |L − L0| (mm)")
    bottom.set_xlabel("agent steps")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "training_curve.png", dpi=120)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    require("train", "stable_baselines3", "torch", "tensorboard", "tqdm", "rich", "matplotlib")
    config = _check(args)
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from ..launcher import PrivateServer
    from ..sb3 import TensionerVecEnv

    torch.set_num_threads(1)  # the physics needs the cores more than a small MLP
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    saved = out / "config.json"
    # Returns under another reward are not comparable: a resume with a
    # changed env config keeps the best model only from its own evaluations.
    same_config = args.resume and saved.is_file() and json.loads(saved.read_text()) == config
    if args.resume and not same_config:
        print(f"--resume with an env config other than {saved}'s: the best model is chosen afresh")
    saved.write_text(json.dumps(config, indent=2) + "\n")
    (out / "command.txt").write_text(shlex.join(["tensiongym", *sys.argv[1:]]) + "\n")
    # One server for the training, evaluation and PID batches.
    private = PrivateServer() if args.server is None else None
    common = {"server": private.name if private else args.server, "threads": args.threads, "config": config}
    envs_made: list[Any] = []
    try:
        train_env = TensionerVecEnv(args.num_envs, **common)
        envs_made.append(train_env)
        policy_file.write(out, train_env.model_version)
        eval_env = TensionerVecEnv(args.eval_episodes, **common)
        envs_made.append(eval_env)
        pid_env = TensionerVecEnv(args.eval_episodes, **{**common, "config": {**config, "action_mode": "residual"}})
        envs_made.append(pid_env)
        train_env.seed(args.seed)
        monitor = out / "monitor.csv"
        if args.resume and monitor.is_file():
            # VecMonitor starts its file afresh: keep the earlier part.
            part = 1 + len(list(out.glob("monitor.part*.csv")))
            monitor.rename(out / f"monitor.part{part}.csv")
        elif not args.resume:
            for stale in [out / "evaluations.csv", *out.glob("monitor.part*.csv")]:
                stale.unlink(missing_ok=True)
        monitored = VecMonitor(train_env, str(monitor))
        algo: type[PPO] | type[SAC] = PPO if args.algo == "ppo" else SAC
        if args.resume:
            envs = VecNormalize.load(str(out / "checkpoint_vecnormalize.pkl"), monitored)
            model = algo.load(out / "checkpoint.zip", env=envs, device="cpu", tensorboard_log=str(out / "tb"))
            if args.mirrored:
                from ..mirrored import MirroredPolicy

                if not isinstance(model.policy, MirroredPolicy):
                    raise ValueError(f"--mirrored: {out / 'checkpoint.zip'} holds a {type(model.policy).__name__}, "
                                     "not a mirrored policy (a resume keeps the checkpoint's policy)")
        else:
            envs = VecNormalize(monitored, norm_obs=True, norm_reward=True, clip_obs=10.0)
            kwargs: dict[str, Any] = {"n_steps": 256, "batch_size": 256} if args.algo == "ppo" else {}
            policy: Any = "MlpPolicy"
            policy_kwargs = dict(args.policy_kwargs)
            if args.mirrored:
                from ..mirrored import MirroredPolicy, MirroredRunningMeanStd, mirror_of

                index, flipped = mirror_of(train_env.feature_names)
                # SB3 types the attribute by its dict case; a Box observation has one.
                envs.obs_rms = MirroredRunningMeanStd(index, flipped)  # type: ignore[assignment]
                policy, policy_kwargs["mirror"] = MirroredPolicy, {"index": index, "flipped": flipped}
            try:
                model = algo(policy, envs, seed=args.seed, device="cpu", tensorboard_log=str(out / "tb"),
                             verbose=0, policy_kwargs=policy_kwargs or None, **kwargs)
            except TypeError as e:  # an argument the policy class does not take
                raise ValueError(f"--policy-kwargs {json.dumps(args.policy_kwargs)}: {e}") from e
        pid = _summary(_evaluate(pid_env, None, None, args.eval_episodes))
        print(f"envelope PID on the held-out seeds: return {pid['return']:.1f}, "
              f"RMS |L − L0| {pid['L_err_rms_mm']:.2f} mm, peak upper span {pid['peak_upper_span_kN']:.1f} kN")
        evaluations = out / "evaluations.csv"
        best = {"return": -np.inf}
        if same_config and evaluations.is_file():
            best["return"] = max(float(r["return"]) for r in csv.DictReader(evaluations.open()))

        def act(obs: np.ndarray) -> np.ndarray:
            return predict_rows(model, obs)

        class Periodic(BaseCallback):
            def _on_step(self) -> bool:
                t = self.num_timesteps
                if t // args.checkpoint_every != (t - args.num_envs) // args.checkpoint_every:
                    model.save(out / "checkpoint.zip")
                    envs.save(str(out / "checkpoint_vecnormalize.pkl"))
                if t // args.eval_every != (t - args.num_envs) // args.eval_every:
                    envs.training = False
                    summary = _summary(_evaluate(eval_env, envs, act, args.eval_episodes))
                    envs.training = True
                    for key, value in summary.items():
                        self.logger.record(f"eval/{key}", value)
                        self.logger.record(f"eval/pid_{key}", pid[key])
                    row = {"timesteps": t, **summary, **{f"pid_{k}": v for k, v in pid.items()}}
                    new = not evaluations.is_file()
                    with evaluations.open("a", newline="") as f:
                        writer = csv.DictWriter(f, fieldnames=list(row))
                        if new:
                            writer.writeheader()
                        writer.writerow(row)
                    if summary["return"] > best["return"]:
                        best["return"] = summary["return"]
                        model.save(out / "best_model.zip")
                        envs.save(str(out / "best_vecnormalize.pkl"))
                return True

        model.learn(total_timesteps=args.timesteps, callback=Periodic(), progress_bar=not args.no_progress,
                    reset_num_timesteps=not args.resume)
        model.save(out / "model.zip")
        envs.save(str(out / "vecnormalize.pkl"))
        model.save(out / "checkpoint.zip")
        envs.save(str(out / "checkpoint_vecnormalize.pkl"))
        _plot(out)
        print(f"wrote {out}/model.zip, vecnormalize.pkl, evaluations.csv, training_curve.png")
    finally:
        for env in envs_made:
            env.close()
        if private is not None:
            private.stop()
    return 0
