"""One server batch as the envs see it: creation from a config, the specs
it describes, resets, steps and the per-env commands (snapshot, restore,
render, set-config). The gymnasium, vector and SB3 classes are thin layers
over this."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from . import protocol
from .errors import ClosedError, InvalidConfig, NeedsReset
from .launcher import PrivateServer
from .transport import Connection, Sections, StepReply

AUTORESET_MODES = ("next_step", "same_step", "disabled")

__all__ = ["AUTORESET_MODES", "BatchSession", "InvalidConfig", "NeedsReset", "build_config", "check_config_keys"]


def build_config(config: dict[str, Any] | None, overrides: dict[str, Any]) -> dict[str, Any]:
    """``config`` with the keyword ``overrides`` on top (their keys are
    checked against the server's once connected, see
    :func:`check_config_keys`)."""
    merged = dict(config or {})
    merged.update(overrides)
    return merged


def check_config_keys(config: dict[str, Any], keys: list[str]) -> None:
    """``ValueError`` for a key of ``config`` that is not one of the
    server's config ``keys`` (its handshake's ``config_keys``; see the
    README's "The RL environment")."""
    unknown = sorted(set(config) - set(keys))
    if unknown:
        raise ValueError(f"unknown config key(s) {unknown}; the config takes {sorted(keys)}")


class BatchSession:
    """A batch of ``num_envs`` envs on a server.

    Args:
        num_envs: envs in the batch (1 … the server's ``--max-envs``).
        autoreset: ``"next_step"``, ``"same_step"`` or ``"disabled"``.
        config: the env-core config (JSON-like dict).
        server: the name of a running server; ``None`` starts a private one.
        threads: the batch's physics threads on the server (0: all that
            are free; a private server's are all the cores).
        timeout: longest wait for one reply, s.
        unresponsive_after: how long a silent server heartbeat is
            tolerated, s.
        spin_us: µs of busy-polling before blocking, on both ends when the
            server is private.
    """

    def __init__(
        self,
        num_envs: int,
        autoreset: str,
        config: dict[str, Any],
        *,
        server: str | None = None,
        threads: int = 0,
        timeout: float = 120.0,
        unresponsive_after: float = 5.0,
        spin_us: int = 0,
        transport_only: bool = False,
    ) -> None:
        if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool) or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r}: must be an integer ≥ 1")
        if autoreset not in AUTORESET_MODES:
            raise ValueError(f"autoreset = {autoreset!r}: must be one of {AUTORESET_MODES}")
        if not isinstance(threads, int) or threads < 0:
            raise ValueError(f"threads = {threads!r}: must be an integer ≥ 0")
        self.connection: Connection | None = None
        private = PrivateServer(spin_us=spin_us, transport_only=transport_only) if server is None else None
        # A private server is started exactly when none is named.
        name = private.name if private is not None else server
        assert name is not None
        try:
            self.connection = Connection(
                name,
                timeout=timeout,
                unresponsive_after=unresponsive_after,
                spin_us=spin_us,
                server=private,
            )
        except BaseException:
            if private is not None:
                private.stop()
            raise
        try:
            self._create(num_envs, autoreset, config, threads)
        except BaseException:
            # Nothing stays behind: the batch, the ports, a private server.
            self.close()
            raise

    def _create(self, num_envs: int, autoreset: str, config: dict[str, Any], threads: int) -> None:
        assert self.connection is not None
        check_config_keys(config, self.connection.config_keys)
        # A refusal raises by its kind: InvalidConfig, LimitExceeded (num_envs
        # or threads beyond the server's), InvalidArgument (both ValueErrors).
        spec = self.connection.call(
            protocol.CREATE,
            body={"config": config, "num_envs": int(num_envs), "threads": threads, "autoreset": autoreset},
        )
        self.spec = spec
        self.batch: int = spec["batch"]
        self.num_envs = int(num_envs)
        self.observation_len: int = spec["observation"]["shape"][0]
        self.info_names: list[str] = [c["name"] for c in spec["info_columns"]]
        self.metric_names: list[str] = list(spec["metric_names"])
        self.config = config
        self._stepper = self.connection.stepper(spec, self.num_envs)

    @property
    def closed(self) -> bool:
        return self.connection is None

    def _connection(self) -> Connection:
        if self.connection is None:
            raise ClosedError("the environment is closed")
        return self.connection

    def reset(self, seed: int | None, options: dict[str, Any] | None, mask: np.ndarray | None) -> Sections:
        """Resets the envs of ``mask`` (all if ``None``); env i draws from
        ``seed + i``. The reply's sections (as the spec lays them out):
        every env's observation (n × len, float32) and info (n × columns,
        float64), over a buffer of this client's own (writable, kept)."""
        body: dict[str, Any] = {}
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
                raise ValueError(f"seed = {seed!r}: must be an integer in [0, 2**64) or None")
            body["seed"] = int(seed)
        if options:
            body["options"] = options
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ValueError(f"reset_mask: shape {mask.shape}, dtype {mask.dtype}; expected ({self.num_envs},) bool")
            body["mask"] = mask.tolist()
        self.release()
        # A refusal raises by its kind (InvalidArgument, InvalidConfig for a
        # bad scenario option: ValueErrors).
        raw = json.dumps(body).encode()
        buffer = self._connection().call_bytes(protocol.RESET, self.batch, raw, writable=True)
        if len(buffer) < self._stepper.layout.bytes:
            raise ValueError(f"a reset reply of {len(buffer)} bytes is shorter than the spec's {self._stepper.layout.bytes}")
        return Sections(buffer, self._stepper.layout)

    def check_actions(self, actions: Any) -> np.ndarray:
        """``actions`` as a C-contiguous float32 (num_envs, 2) array;
        ``ValueError`` for a wrong shape or a non-finite value."""
        array = np.ascontiguousarray(actions, dtype=np.float32)
        if array.shape != (self.num_envs, 2):
            raise ValueError(
                f"actions have shape {np.shape(actions)}; expected ({self.num_envs}, 2) (envs × left/right)"
            )
        if not np.isfinite(array).all():
            env, side = np.argwhere(~np.isfinite(array))[0]
            raise ValueError(f"action of env {env}, side {side} is {array[env, side]}: actions must be finite")
        return array

    def step(self, actions: Any) -> StepReply:
        """Steps every env; the reply's arrays are valid until the next call."""
        array = self.check_actions(actions)
        self._connection()
        return self._stepper.step(array)

    def release(self) -> None:
        """Frees the last step reply's shared memory (its arrays go stale)."""
        if hasattr(self, "_stepper"):
            self._stepper.release()

    def _env_index(self, env: int) -> int:
        if not 0 <= env < self.num_envs:
            raise ValueError(f"env = {env}: the batch has envs 0 … {self.num_envs - 1}")
        return env

    def snapshot(self, env: int) -> bytes:
        """Env ``env``'s complete state."""
        snapshot: bytes = self._connection().call_bytes(protocol.SNAPSHOT, self.batch, env=self._env_index(env))
        return snapshot

    def restore(self, env: int, state: bytes) -> None:
        """Restores env ``env`` from :meth:`snapshot`'s bytes
        (:class:`tensiongym.InvalidSnapshot`, a ``ValueError``, if it cannot)."""
        if not isinstance(state, (bytes, bytearray, memoryview)):
            raise ValueError(f"state is a {type(state).__name__}; expected the bytes of get_state()")
        self._connection().call_bytes(protocol.RESTORE, self.batch, bytes(state), env=self._env_index(env))

    def render(self, env: int, width: int, height: int) -> np.ndarray:
        """Env ``env``'s side view as a (height, width, 3) uint8 array."""
        raw = json.dumps({"width": int(width), "height": int(height)}).encode()
        try:
            image = self._connection().call_bytes(
                protocol.RENDER, self.batch, raw, env=self._env_index(env), writable=True
            )
        except NeedsReset as e:
            raise NeedsReset(f"{e} (call reset() before render())", e.kind) from None
        # Over the reply's own (writable) buffer: no copy.
        return np.frombuffer(image, dtype=np.uint8).reshape(height, width, 3)

    def set_config(self, field: str, value: Any) -> dict[str, Any]:
        """Sets one config field (dotted, e.g. ``"randomisation.hull_mass"``)
        for every env's future resets; the new config
        (:class:`tensiongym.InvalidConfig` if the field or value is refused)."""
        config: dict[str, Any] = self._connection().call(protocol.SET_CONFIG, self.batch, {"field": field, "value": value})
        self.config = config
        return config

    def close(self) -> None:
        """Closes the batch and the connection (stopping a private server);
        idempotent."""
        connection, self.connection = self.connection, None
        if connection is None:
            return
        try:
            if hasattr(self, "batch") and connection.server is None:
                connection.call(protocol.CLOSE, self.batch)
        except Exception:
            pass  # The server frees a departed client's batch itself.
        finally:
            connection.close()
