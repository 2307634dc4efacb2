"""``tensiongym.sb3.TensionerVecEnv``: a stable-baselines3 ``VecEnv`` over
one server batch (SB3 does not take a gymnasium ``VectorEnv``).

It resets ended envs in the same step, as SB3 expects: the returned
observation is the new episode's, the final one is in the env's info as
``"terminal_observation"``, and ``"TimeLimit.truncated"`` says whether the
episode was cut by the road's end rather than terminated. Works under
``VecNormalize`` and ``VecMonitor``. Needs the ``sb3`` extra.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from .env import RENDER_SIZE, check_render_mode
from .session import BatchSession, build_config
from .spaces import action_space, observation_space


class TensionerVecEnv(VecEnv):
    """``num_envs`` tensioner envs for SB3.

    Args:
        num_envs: envs in the batch.
        server: a running server's name; ``None`` starts a private one.
        render_mode: ``None`` or ``"rgb_array"`` (``get_images``).
        threads, timeout, unresponsive_after, spin_us: as for
            :class:`tensiongym.TensionerVectorEnv`.
        config, **config_keys: the env config (``scenario``,
            ``action_mode``, ``reward``, ``randomisation``, …).
    """

    def __init__(self, num_envs: int = 1, *, server: str | None = None, render_mode: str | None = None, threads: int = 0,
                 timeout: float = 120.0, unresponsive_after: float = 5.0, spin_us: int = 0,
                 render_size: tuple[int, int] = RENDER_SIZE, config: dict[str, Any] | None = None, **config_keys: Any) -> None:
        check_render_mode(render_mode)
        self._session: BatchSession = BatchSession(num_envs, "same_step", build_config(config, config_keys), server=server, threads=threads,
                                                   timeout=timeout, unresponsive_after=unresponsive_after, spin_us=spin_us)
        self._render_mode = render_mode
        self.render_size = render_size
        spec = self._session.spec
        self.info_columns = self._session.info_names
        self.metric_names = self._session.metric_names
        self.model_version: int = spec["model_version"]
        self.feature_names: list[str] = [f["name"] for f in spec["observation"]["features"]]
        self._actions: np.ndarray | None = None
        super().__init__(self._session.num_envs, observation_space(spec), action_space(spec))

    def _info(self, row: np.ndarray) -> dict[str, Any]:
        return dict(zip(self.info_columns, row.tolist(), strict=False))

    def _infos(self, rows: np.ndarray) -> list[dict[str, Any]]:
        """SB3's list of info dicts, one per env (floats, out of ``rows``)."""
        names = self.info_columns
        return [dict(zip(names, row, strict=False)) for row in rows.tolist()]

    def reset(self) -> np.ndarray:
        seeds = self._seeds
        if seeds[0] is not None and seeds != [seeds[0] + i for i in range(self.num_envs)]:
            raise ValueError(f"seeds {seeds}: the server seeds env i with seed + i; use seed(s)")
        options = self._options[0] if self._options else {}
        reply = self._session.reset(seeds[0], options or None, None)
        self.reset_infos = self._infos(reply.infos)
        self._reset_seeds()
        self._reset_options()
        # The reply's buffer is this client's own: returned as it is.
        return reply.observations

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self._session.check_actions(np.reshape(actions, (self.num_envs, -1)))

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        actions, self._actions = self._actions, None
        reply = self._session.step(actions)
        # SB3 keeps what step_wait returns, and the reply's shared memory
        # goes back to the server below: the observations are copied once,
        # the rewards once as SB3's float32, the flags once into `dones`,
        # the infos once into SB3's list of dicts.
        observations = reply.observations.copy()
        rewards = reply.rewards.astype(np.float32)
        terminated, truncated = reply.terminated, reply.truncated
        dones = terminated | truncated
        infos = self._infos(reply.infos)
        for i in np.flatnonzero(dones):
            info = self._info(reply.final_infos[i])
            info["terminal_observation"] = reply.final_observations[i].copy()
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            if reply.metrics_mask[i]:
                info["episode_metrics"] = dict(zip(self.metric_names, reply.episode_metrics[i].tolist(), strict=False))
            infos[i] = info
        self._session.release()
        return observations, rewards, dones, infos

    def close(self) -> None:
        # getattr: close() after a failed start is a no-op.
        session: BatchSession | None = getattr(self, "_session", None)
        if session is not None:
            session.close()

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """``render_mode``, ``observation_space``, ``action_space``,
        ``config``, ``info_columns``, ``metric_names`` or ``feature_names``
        (the observation's) of each env."""
        values = {
            "render_mode": getattr(self, "_render_mode", None),
            "observation_space": self.observation_space if hasattr(self, "observation_space") else None,
            "action_space": self.action_space if hasattr(self, "action_space") else None,
            "config": self._session.config,
            "info_columns": self.info_columns,
            "metric_names": self.metric_names,
            "feature_names": self.feature_names,
        }
        if attr_name not in values:
            raise AttributeError(f"tensioner envs have no attribute {attr_name!r}; they have {sorted(values)}")
        return [values[attr_name] for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """``config.<field>`` sets that config field for every env's future
        resets (the batch shares one config, so ``indices`` must cover all
        envs)."""
        if not attr_name.startswith("config."):
            raise AttributeError(f"only config.<field> can be set (e.g. 'config.randomisation.hull_mass'), not {attr_name!r}")
        if sorted(self._indices(indices)) != list(range(self.num_envs)):
            raise ValueError("the batch shares one config: set it for all envs (indices=None)")
        self._session.set_config(attr_name.removeprefix("config."), value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any) -> list[Any]:
        """``get_state()``, ``set_state(bytes)`` or ``render()`` on each
        env of ``indices``."""
        envs = self._indices(indices)
        if method_name == "get_state":
            return [self._session.snapshot(i) for i in envs]
        if method_name == "set_state":
            for i in envs:
                self._session.restore(i, *method_args, **method_kwargs)
            return [None for _ in envs]
        if method_name == "render":
            width, height = self.render_size
            return [self._session.render(i, width, height) for i in envs]
        raise AttributeError(f"tensioner envs have no method {method_name!r}; they have get_state, set_state, render")

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        width, height = self.render_size
        return [self._session.render(i, width, height) for i in range(self.num_envs)]
