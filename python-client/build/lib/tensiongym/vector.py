"""``tensiongym.TensionerVectorEnv``: a batch of envs, a gymnasium
``VectorEnv``, with one shared-memory round trip per step."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from .env import RENDER_SIZE, check_render_mode
from .session import BatchSession, build_config
from .spaces import action_space, observation_space

_MODES = {
    AutoresetMode.NEXT_STEP: "next_step",
    AutoresetMode.SAME_STEP: "same_step",
    AutoresetMode.DISABLED: "disabled",
}


def _mode(value: AutoresetMode | str) -> AutoresetMode:
    if isinstance(value, AutoresetMode):
        return value
    for mode, name in _MODES.items():
        if value in (name, mode.value, mode.name):
            return mode
    raise ValueError(f"autoreset_mode = {value!r}: must be an AutoresetMode or one of {list(_MODES.values())}")


class TensionerVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` tensioner envs in one server batch (see
    :class:`tensiongym.TensionerEnv` for the env itself).

    ## Arguments

    ``gymnasium.make_vec("tensiongym/ActiveTensioner-v0", num_envs=4,
    autoreset_mode=AutoresetMode.NEXT_STEP, render_mode=None, copy=True,
    server=None, threads=0, timeout=120.0, unresponsive_after=5.0,
    spin_us=0, config=None,
    **config_keys)``.

    - ``autoreset_mode``: ``NEXT_STEP`` (gymnasium's default: the step after
      an episode's end resets that env, with reward 0, and ignores its
      action), ``SAME_STEP`` (the ending step returns the new episode's
      first observation; the final ones are in ``infos["final_obs"]`` and
      ``infos["final_info"]``) or ``DISABLED`` (reset ended envs yourself
      with ``reset(options={"reset_mask": mask})``).
    - ``copy``: ``True`` returns arrays the caller owns (each copied once
      out of the reply); ``False`` returns read-only views of the server's
      reply in shared memory (observations, rewards, flags, info columns),
      valid until the next ``step``/``reset``/``close``.
    - ``threads``: the batch's physics threads on the server (0: all that
      the server's ``--max-threads`` leaves free; a private server's are
      all the cores).
    - ``timeout``: the longest wait for one reply, s; ``unresponsive_after``:
      how long a silent server heartbeat is tolerated before
      :class:`tensiongym.ServerUnresponsive`, s.

    ## Infos

    A dict of arrays with gymnasium's ``_key`` masks: every info column
    (``info_columns`` names them, with units: envelope error, span
    tensions, contact and derailment flags, reward terms, …) and, for
    episodes that ended this step, ``"episode_metrics"``: a dict of the
    episode's metrics (the same as ``tensiongym-sim bench`` reports) with
    its mask (inside ``"final_info"`` in ``SAME_STEP`` mode).
    """

    def __init__(self, num_envs: int = 1, *, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, render_mode: str | None = None,
                 copy: bool = True, server: str | None = None, threads: int = 0, timeout: float = 120.0, unresponsive_after: float = 5.0,
                 spin_us: int = 0, render_size: tuple[int, int] = RENDER_SIZE, config: dict[str, Any] | None = None,
                 **config_keys: Any) -> None:
        mode = _mode(autoreset_mode)
        check_render_mode(render_mode)
        self._session: BatchSession = BatchSession(num_envs, _MODES[mode], build_config(config, config_keys), server=server, threads=threads,
                                                   timeout=timeout, unresponsive_after=unresponsive_after, spin_us=spin_us)
        spec = self._session.spec
        self.num_envs = self._session.num_envs
        self.single_observation_space = observation_space(spec)
        self.single_action_space = action_space(spec)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"autoreset_mode": mode, "render_modes": ["rgb_array"]}
        self.render_mode = render_mode
        self.render_size = render_size
        self.copy = copy
        self.spec_table = spec
        self.model_version: int = spec["model_version"]
        self.info_columns = self._session.info_names
        self.metric_names = self._session.metric_names
        self._all = np.ones(self.num_envs, dtype=np.bool_)
        self._all.flags.writeable = False
        self._mask_names = {id(names): [f"_{n}" for n in names] for names in (self.info_columns, self.metric_names)}

    @property
    def autoreset_mode(self) -> AutoresetMode:
        mode: AutoresetMode = self.metadata["autoreset_mode"]
        return mode

    def _columns(self, rows: np.ndarray, names: list[str], mask: np.ndarray, copy: bool) -> dict[str, Any]:
        """``{name: column, "_name": mask}``: views of ``rows``' columns, or
        of one copy of ``rows`` if ``copy`` (when the caller must own them:
        ``rows`` lie in a reply's shared memory, given back at once)."""
        columns = (np.array(rows, copy=True) if copy else rows).T
        out = dict(zip(names, columns, strict=False))
        out.update(dict.fromkeys(self._mask_names[id(names)], mask))
        return out

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets every env (or those of ``options["reset_mask"]``); env i
        draws from ``seed + i``, or from ``seed[i]`` for a list. Other
        options (``scenario``, ``randomise``) go to the server."""
        super().reset(seed=seed if isinstance(seed, int) else None)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is not None:
            mask = np.asarray(mask)
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed has {len(seeds)} entries; the batch has {self.num_envs} envs")
            selected = mask if mask is not None else self._all
            reply = None
            for i, s in enumerate(seeds):
                if selected[i]:
                    one = np.zeros(self.num_envs, dtype=np.bool_)
                    one[i] = True
                    # The server seeds env i with seed + i (mod 2**64); the
                    # last reply holds every env's row (the others as they were).
                    shifted = None if s is None else (int(s) - i) % 2**64
                    reply = self._session.reset(shifted, options, one)
            if reply is None:
                reply = self._session.reset(None, options, np.zeros(self.num_envs, dtype=np.bool_))
        else:
            reply = self._session.reset(seed, options, mask)
        reset = mask if mask is not None else self._all
        # The reply's buffer is this client's own (copied once out of shared
        # memory): its arrays are returned as they are.
        return reply.observations, self._columns(reply.infos, self.info_columns, reset.copy(), copy=False)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One control period of every env."""
        reply = self._session.step(actions)
        copy = self.copy
        # With copy=True the caller owns what step returns, and the reply's
        # shared memory goes back to the server at once: each array that is
        # returned is copied once (gymnasium's `copy` contract). With
        # copy=False they are read-only views of the reply, valid until the
        # next step, reset or close: nothing is copied.
        observations = reply.observations.copy() if copy else reply.observations
        rewards = reply.rewards.copy() if copy else reply.rewards
        terminated = reply.terminated.copy() if copy else reply.terminated
        truncated = reply.truncated.copy() if copy else reply.truncated
        infos = self._columns(reply.infos, self.info_columns, self._all, copy)
        ended = reply.metrics_mask.copy() if copy else reply.metrics_mask
        metrics = None
        if ended.any():
            metrics = self._columns(reply.episode_metrics, self.metric_names, ended, copy)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and reply.final_mask.any():
            final = reply.final_mask.copy() if copy else reply.final_mask
            # gymnasium's `final_obs`: an object array of the ended envs' rows.
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(final):
                final_obs[i] = reply.final_observations[i].copy() if copy else reply.final_observations[i]
            final_info = self._columns(reply.final_infos, self.info_columns, final, copy)
            if metrics is not None:
                final_info["episode_metrics"], final_info["_episode_metrics"] = metrics, ended
            infos.update(final_obs=final_obs, _final_obs=final, final_info=final_info, _final_info=final)
        elif metrics is not None:
            infos["episode_metrics"], infos["_episode_metrics"] = metrics, ended
        if copy:
            self._session.release()
        return observations, rewards, terminated, truncated, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        """Every env's side view, (height, width, 3) uint8 each, with
        ``render_mode="rgb_array"``."""
        if self.render_mode != "rgb_array":
            return None
        width, height = self.render_size
        return tuple(self._session.render(i, width, height) for i in range(self.num_envs))

    def get_state(self, env: int) -> bytes:
        """Env ``env``'s complete state as bytes."""
        return self._session.snapshot(env)

    def set_state(self, env: int, state: bytes) -> None:
        """Restores env ``env`` from :meth:`get_state`'s bytes."""
        self._session.restore(env, state)

    def set_config(self, field: str, value: Any) -> dict[str, Any]:
        """Sets one config field (e.g. ``"randomisation.hull_mass"``) for
        every env's future resets; the new config."""
        return self._session.set_config(field, value)

    def close_extras(self, **kwargs: Any) -> None:
        # getattr: close() after a failed start is a no-op.
        session: BatchSession | None = getattr(self, "_session", None)
        if session is not None:
            session.close()
