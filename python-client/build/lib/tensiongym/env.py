"""``tensiongym.TensionerEnv``: one environment, a gymnasium ``Env``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from .errors import NeedsReset
from .session import BatchSession, build_config
from .spaces import action_space, observation_space

RENDER_SIZE = (960, 360)
"""Default (width, height) of ``render()``, pixels."""


def check_render_mode(render_mode: str | None) -> None:
    """``ValueError`` unless ``render_mode`` is ``None`` or ``"rgb_array"``."""
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode = {render_mode!r}: must be None or 'rgb_array'")


class TensionerEnv(gym.Env[np.ndarray, np.ndarray]):
    """Active track tensioning of a ~34 t tracked vehicle: the agent drives
    the hydraulic servo cylinders of the left and right idlers.

    ## Description

    A multibody model of the vehicle (hull, two 84-shoe tracks on bushings,
    six road arms a side, sprocket, support rollers, idler on a torsion
    arm) runs on ``tensiongym-server``; this class steps one env of a
    private (or named) server over shared memory. The goal is to keep the
    wheel envelope perimeter L of each track at its static value L0 and the
    track tension in a safe band while the vehicle drives rough roads and
    obstacles.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: left and right command. What it means
    depends on ``action_mode``: ``"valve"`` the spool opening as a fraction
    of its limit; ``"setpoint"`` (default) an idler-angle setpoint for the
    server's servo PID; ``"residual"`` a correction added to the paper's
    envelope PID, scaled by ``residual_scale``. With
    ``action_time_constant`` τ > 0 (s) the tensioners act on the action
    low-passed by a first-order filter (f ← f + α (a − f), α = T / (τ + T)
    for the control period T), whose output ends the observation.

    ## Observation Space

    ``Box(-10, 10, (n,), float32)``: normalised features ((value − offset) /
    scale, clipped to ±10) whose names, units, offsets and scales are in
    ``env.spec_table`` (48 base features, plus the road preview, noise and
    privileged extras of the ``observation`` config, and the action filter's
    two outputs when it is on).

    ## Rewards

    The negative sum of eight named penalties (envelope error, tension band,
    effort, effort rate, derailment; and, with weight 0 unless the ``reward``
    config sets one, peak upper-span tension, wheel lift, ride), each in
    ``info`` as ``reward_*``.

    ## Starting State

    Every reset places a settled vehicle on the road with a random rigid
    heave and pitch rate; the road, the domain randomisation and the
    training-mix draw come from the env's RNG (``reset(seed=…)`` reseeds
    it).

    ## Episode End

    Terminated on derailment or a non-finite physics state (flagged in
    ``info``); truncated at the end of the scenario's road. The final
    step's ``info["episode_metrics"]`` holds the episode's metrics.

    ## Arguments

    ``gymnasium.make("tensiongym/ActiveTensioner-v0", render_mode=None,
    server=None, threads=0, timeout=120.0, unresponsive_after=5.0,
    spin_us=0, render_size=(960, 360), config=None, **config_keys)``:
    ``server`` names a running server (``None`` starts a private one,
    stopped on ``close()``); ``threads`` the physics threads it asks the
    server for (0: all that are free; one env uses one); ``timeout`` is
    the longest wait for one reply (s), and ``unresponsive_after`` how
    long a silent server heartbeat is tolerated before
    :class:`tensiongym.ServerUnresponsive` (s); config keys
    (``scenario``, ``action_mode``, ``control_period``, ``reward``,
    ``randomisation``, …) pass through to the server's config.

    ## Version History

    - v0: first release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}  # noqa: RUF012 (gymnasium's instance attribute)

    def __init__(self, render_mode: str | None = None, *, server: str | None = None, threads: int = 0, timeout: float = 120.0,
                 unresponsive_after: float = 5.0, spin_us: int = 0, render_size: tuple[int, int] = RENDER_SIZE,
                 config: dict[str, Any] | None = None, **config_keys: Any) -> None:
        check_render_mode(render_mode)
        self.render_mode = render_mode
        self.render_size = render_size
        self._session: BatchSession = BatchSession(1, "disabled", build_config(config, config_keys), server=server, threads=threads,
                                                   timeout=timeout, unresponsive_after=unresponsive_after, spin_us=spin_us)
        spec = self._session.spec
        self.observation_space = observation_space(spec)
        self.action_space = action_space(spec)
        self.spec_table = spec
        self.model_version: int = spec["model_version"]
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self._session.config.get("control_period", 0.01))}
        self._info_names = self._session.info_names

    def _info(self, row: np.ndarray) -> dict[str, Any]:
        return dict(zip(self._info_names, row.tolist(), strict=False))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode. ``options``: ``{"scenario": ScenarioSpec JSON,
        "randomise": bool}`` (see the README)."""
        super().reset(seed=seed)
        reply = self._session.reset(seed, options, None)
        # The reply's buffer is this client's own: row 0 is returned as it is.
        return reply.observations[0], self._info(reply.infos[0])

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One control period with ``action`` (shape (2,), finite)."""
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (2,):
            raise ValueError(f"action has shape {action.shape}; expected (2,) (left, right)")
        try:
            reply = self._session.step(action.reshape(1, 2))
        except NeedsReset as e:
            raise NeedsReset(f"{e} (call reset() first)", e.kind) from None
        # Copied: the caller owns it, and the reply goes back to the server.
        observation = reply.observations[0].copy()
        info = self._info(reply.infos[0])
        if reply.metrics_mask[0]:
            info["episode_metrics"] = dict(zip(self._session.metric_names, reply.episode_metrics[0].tolist(), strict=False))
        result = (observation, float(reply.rewards[0]), bool(reply.terminated[0]), bool(reply.truncated[0]), info)
        self._session.release()
        return result

    def render(self) -> np.ndarray | None:
        """The side view (height, width, 3) uint8 with ``render_mode="rgb_array"``."""
        if self.render_mode != "rgb_array":
            return None
        width, height = self.render_size
        return self._session.render(0, width, height)

    def get_state(self) -> bytes:
        """The env's complete state (physics, controllers, RNG) as bytes."""
        return self._session.snapshot(0)

    def set_state(self, state: bytes) -> None:
        """Restores a state from :meth:`get_state`."""
        self._session.restore(0, state)

    def set_config(self, field: str, value: Any) -> dict[str, Any]:
        """Sets one config field (e.g. ``"randomisation.hull_mass"``) for
        future resets; the new config."""
        return self._session.set_config(field, value)

    def close(self) -> None:
        """Frees the env and stops a private server; idempotent."""
        # getattr: close() after a failed start is a no-op.
        session: BatchSession | None = getattr(self, "_session", None)
        if session is not None:
            session.close()
        super().close()
