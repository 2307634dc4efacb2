"""The client side of the server's services, over iceoryx2's Python bindings.

:class:`Connection` talks to ``P/control`` (JSON or raw bodies);
:class:`Stepper` talks to one batch's ``P/batch/<id>/step`` and exposes the
step reply's sections as numpy arrays over shared memory, where the batch's
spec (:class:`Layout`) places them: nothing is copied. A refusal raises the
exception of its kind (:func:`tensiongym.errors.refusal`). Every wait polls
(optionally spinning first), then blocks on the ``P/response`` event in
50 ms slices, checks the server's liveness every 200 ms, raises
:class:`ServerUnresponsive` when the server's heartbeat (one a second) has
been silent for ``unresponsive_after`` seconds, and gives up after the
timeout, so no call hangs.

The iceoryx2 config (root folder, file prefix) is the file named by the
``TENSIONGYM_IOX2_CONFIG`` environment variable, as for the server, or
iceoryx2's own.

Two workarounds for iceoryx2 0.10.0's Python bindings (see
``env-server/docs/iceoryx2-0.10-notes.md``): slice lengths are taken from
``header.number_of_elements`` (``Slice.len()`` counts bytes, upstream
#1533), and received memory is only read, never written.
"""

from __future__ import annotations

import ctypes
import gc
import json
import os
import secrets
import time
from typing import Any

import iceoryx2 as iox2
import numpy as np

from . import protocol
from .errors import (
    BatchClosed,
    ClosedError,
    ProtocolMismatch,
    ProtocolRefused,
    ServerGone,
    ServerNotFound,
    ServerRefused,
    ServerTimeout,
    ServerUnresponsive,
    refusal,
)
from .launcher import PrivateServer

_LIVENESS_CHECK = 0.2
_SLICE = 0.05

CONFIG_VARIABLE = "TENSIONGYM_IOX2_CONFIG"
"""The environment variable naming an iceoryx2 TOML config, read by the
server and the clients alike."""

iox2.set_log_level_from_env_or(iox2.LogLevel.Error)


def _service(name: str) -> iox2.ServiceName:
    return iox2.ServiceName.new(name)


def _take(pending: Any, accept: Any) -> Any:
    """The next response to ``pending`` that ``accept`` (if any) takes;
    ``None`` when there is none yet."""
    while True:
        response = pending.receive()
        if response is None or accept is None or accept(response):
            return response
        response.delete()


def _refusal(body: bytes) -> Exception:
    """The exception of a refusal's body, ``{"error": message, "kind": kind}``
    (a body that is not one reads as an internal error's message)."""
    try:
        parsed = json.loads(body)
        return refusal(str(parsed["kind"]), str(parsed["error"]))
    except (ValueError, KeyError, TypeError):
        return ServerRefused(bytes(body).decode(errors="replace"))


def _node() -> Any:
    """A node under the config ``TENSIONGYM_IOX2_CONFIG`` names, if any."""
    builder = iox2.NodeBuilder.new()
    path = os.environ.get(CONFIG_VARIABLE)
    if path:
        try:
            config = iox2.config.from_file(iox2.FilePath.new(path))
        except Exception as e:
            raise ValueError(f"{CONFIG_VARIABLE}={path!r} is not a readable iceoryx2 config: {e}") from None
        builder = builder.config(config)
    return builder.create(iox2.ServiceType.Ipc)


class Connection:
    """A connection to the server named ``name``.

    Args:
        name: the server's ``--name``.
        timeout: longest wait for one reply, s (a big batch's reset settles
            every env; the default allows for it).
        spin_us: µs of busy-polling before blocking on each reply.
        wait: how long to wait for the server to appear, s.
        server: the private server this connection owns (stopped on close).
        unresponsive_after: how long a wait tolerates a silent heartbeat
            before raising :class:`ServerUnresponsive`, s (the server beats
            once a second).
    """

    def __init__(
        self,
        name: str,
        *,
        timeout: float = 120.0,
        spin_us: int = 0,
        wait: float = 20.0,
        server: PrivateServer | None = None,
        unresponsive_after: float = 5.0,
    ) -> None:
        if not timeout > 0:
            raise ValueError(f"timeout = {timeout}: must be > 0 s")
        if spin_us < 0:
            raise ValueError(f"spin_us = {spin_us}: must be ≥ 0")
        if not unresponsive_after >= 2 * protocol.HEARTBEAT_INTERVAL:
            raise ValueError(
                f"unresponsive_after = {unresponsive_after}: must be ≥ {2 * protocol.HEARTBEAT_INTERVAL} s "
                f"(the server beats every {protocol.HEARTBEAT_INTERVAL} s)"
            )
        self.name = name
        self.timeout = float(timeout)
        self.spin = spin_us * 1e-6
        self.unresponsive_after = float(unresponsive_after)
        self.server = server
        self._closed = False
        self._steppers: list[Stepper] = []
        self.node = _node()
        try:
            self._open(wait)
        except BaseException:
            self.close()
            raise

    def _open(self, wait: float) -> None:
        started = time.monotonic()
        while True:
            try:
                service = (
                    self.node.service_builder(_service(protocol.control_service(self.name)))
                    .request_response(iox2.Slice[ctypes.c_uint8], iox2.Slice[ctypes.c_uint8])
                    .request_header(protocol.ControlRequest)
                    .response_header(protocol.ControlResponse)
                    .open()
                )
                break
            except iox2.RequestResponseOpenError as e:
                if "DoesNotExist" not in str(e):
                    # It exists but does not admit us: another protocol's
                    # types, or too many processes on it.
                    raise ServerRefused(f"cannot open the tensiongym-server {self.name!r}'s control service: {e}") from None
                if self.server is not None and not self.server.alive():
                    raise ServerNotFound(
                        f"the tensiongym-server {self.name!r} exited at start:\n{self.server.log_tail()}"
                    ) from None
                if time.monotonic() - started > wait:
                    raise ServerNotFound(f"no tensiongym-server serves {self.name!r} (waited {wait} s): {e}") from None
                time.sleep(0.02)
        self._control_service = service
        try:
            self._control = (
                service.client_builder()
                .initial_max_slice_len(4096)
                .allocation_strategy(iox2.AllocationStrategy.PowerOfTwo)
                .create()
            )
        except iox2.ClientCreateError as e:
            raise ServerRefused(
                f"the tensiongym-server {self.name!r} admits no more clients ({e}); "
                "start it with a larger --max-clients"
            ) from None

        def event(name: str) -> Any:
            return self.node.service_builder(_service(name)).event().open_or_create()

        self._request_event = event(protocol.request_event(self.name))
        self._notifier = self._request_event.notifier_builder().create()
        self._response_event = event(protocol.response_event(self.name))
        self._listener = self._response_event.listener_builder().create()
        try:
            hello = self.call(protocol.HANDSHAKE)
        except ProtocolRefused as e:
            raise ProtocolMismatch(
                f"the server {self.name!r} refused this client's protocol {protocol.PROTOCOL_VERSION}: {e}"
            ) from None
        if hello.get("protocol_version") != protocol.PROTOCOL_VERSION:
            raise ProtocolMismatch(
                f"the server {self.name!r} speaks protocol {hello.get('protocol_version')}, "
                f"this client {protocol.PROTOCOL_VERSION}: install matching versions"
            )
        self.server_version = hello.get("server_version")
        self.model_version = hello.get("model_version")
        self.limits: dict[str, Any] = hello.get("limits", {})
        self.config_keys: list[str] = list(hello.get("config_keys", []))

    def _check_open(self) -> None:
        if self._closed:
            raise ClosedError(f"the connection to {self.name!r} is closed")

    def call(self, command: int, batch: int = 0, body: Any = None, *, env: int = 0) -> Any:
        """A control call with a JSON body: the JSON reply, or the
        refusal's exception with the server's message."""
        raw = b"" if body is None else json.dumps(body).encode()
        return json.loads(self.call_bytes(command, batch, raw, env=env))

    def call_bytes(
        self,
        command: int,
        batch: int = 0,
        raw: bytes = b"",
        *,
        env: int = 0,
        version: int | None = None,
        writable: bool = False,
    ) -> Any:
        """A control call with raw bytes both ways: the reply body (bytes,
        or a ``bytearray`` if ``writable``), or the refusal's exception
        (:class:`ServerRefused` or a subclass by its kind)."""
        self._check_open()
        request = self._control.loan_slice_uninit(len(raw))
        header = request.user_header().contents
        header.version = protocol.PROTOCOL_VERSION if version is None else version
        header.command = command
        header.batch = batch
        header.env = env
        header.nonce = nonce = secrets.randbits(32)
        if raw:
            ctypes.memmove(request.payload_ptr, raw, len(raw))
        pending = request.assume_init().send()
        try:
            self._notifier.notify()
            # A reply with another nonce was meant for a dead client whose
            # place this one took (its requests are numbered alike).
            response = self._wait(pending, accept=lambda r: r.user_header().contents.nonce == nonce)
            try:
                status = response.user_header().contents.status
                n = response.header.number_of_elements
                # The one copy out of shared memory: the response goes back
                # to the server at once.
                if writable and status == 0:
                    reply: Any = bytearray(n)
                    if n:
                        ctypes.memmove((ctypes.c_char * n).from_buffer(reply), response.payload_ptr, n)
                else:
                    reply = ctypes.string_at(response.payload_ptr, n) if n else b""
            finally:
                response.delete()
        finally:
            pending.delete()
        if status != 0:
            raise _refusal(reply)
        return reply

    def _wait(self, pending: Any, batch: int | None = None, accept: Any = None, step_service: Any = None) -> Any:
        """The response to ``pending`` (a step of ``batch`` over
        ``step_service``, or a control request) that ``accept`` takes
        (others are dropped): spinning first, then blocking."""
        started = time.monotonic()
        while time.monotonic() - started < self.spin:
            response = _take(pending, accept)
            if response is not None:
                return response
        checked = heard = time.monotonic()
        while True:
            response = _take(pending, accept)
            if response is not None:
                return response
            now = time.monotonic()
            if now - checked >= _LIVENESS_CHECK:
                checked = now
                self._check_liveness(pending, batch, step_service)
            if now - heard >= self.unresponsive_after:
                raise ServerUnresponsive(
                    f"the tensiongym-server {self.name!r} is running but has sent no heartbeat for "
                    f"{now - heard:.1f} s (stopped, or held by a debugger?)"
                )
            if now - started >= self.timeout:
                raise ServerTimeout(f"no reply from the tensiongym-server {self.name!r} within {self.timeout} s")
            for activation in self._listener.timed_wait(iox2.Duration.from_secs_f64(_SLICE)):
                if activation.id.as_value == protocol.HEARTBEAT_EVENT:
                    heard = time.monotonic()

    def _check_liveness(self, pending: Any, batch: int | None, step_service: Any = None) -> None:
        """Raises when the server is gone, or (for a step of ``batch`` over
        ``step_service``) when the batch is closed; returns while both serve.

        Judged by the services' server ports after cleaning up dead nodes,
        not by ``pending.is_connected``: iceoryx2 0.10 reports that false
        for a while on a live request when other clients' nodes are cleaned
        up (a slow reset under client kills got ``ServerGone``)."""
        self.node.try_cleanup_dead_nodes()
        # A reply may have landed just before the disconnect.
        if pending.has_response:
            return
        if not self._server_present():
            detail = f"; its log ends:\n{self.server.log_tail()}" if self.server is not None else ""
            raise ServerGone(f"the tensiongym-server {self.name!r} is gone{detail}")
        if step_service is not None and step_service.dynamic_config.number_of_servers == 0:
            raise BatchClosed(f"batch {batch} of the tensiongym-server {self.name!r} is closed (the server is still up)")

    def _server_present(self) -> bool:
        """Whether the server process (when this connection started it) is
        alive and the control service is still served."""
        alive = self.server is None or self.server.alive()
        return alive and self._control_service.dynamic_config.number_of_servers > 0

    def stepper(self, spec: dict[str, Any], num_envs: int) -> Stepper:
        """A stepper for the batch that ``spec`` (its create reply)
        describes."""
        self._check_open()
        stepper = Stepper(self, spec, num_envs)
        self._steppers.append(stepper)
        return stepper

    def close(self) -> None:
        """Deletes the ports and the node (and stops a private server);
        idempotent."""
        if self._closed:
            return
        self._closed = True
        for stepper in self._steppers:
            stepper.close()
        self._steppers.clear()
        for port in ("_control", "_notifier", "_listener"):
            obj = getattr(self, port, None)
            if obj is not None:
                obj.delete()
            setattr(self, port, None)
        self._control_service = self._request_event = self._response_event = None
        self.node = None
        gc.collect()
        if self.server is not None:
            self.server.stop()


class Layout:
    """Where a batch's spec places each section of its step and reset
    replies: ``(name, start, dtype, shape)`` per section, and the body's
    length. Read from the spec's ``step_layout``, never assumed."""

    def __init__(self, spec: dict[str, Any]) -> None:
        layout = spec["step_layout"]
        self.sections = tuple(
            (s["name"], int(s["offset"]), np.dtype(s["dtype"]), tuple(int(d) for d in s["shape"]))
            for s in layout["sections"]
        )
        self.bytes = int(layout["bytes"])
        self.names = tuple(name for name, *_ in self.sections)
        for name, start, dtype, shape in self.sections:
            if start + dtype.itemsize * int(np.prod(shape)) > self.bytes:
                raise ProtocolMismatch(f"the spec's section {name!r} ends past the body's {self.bytes} bytes")
        self.offsets = tuple(start for _, start, _, _ in self.sections)
        missing = sorted(set(Sections.__annotations__) - set(self.names))
        if missing:
            raise ProtocolMismatch(f"the batch's spec has no section {missing}: install matching versions")


class Sections:
    """A reply's sections as numpy arrays, named as the spec names them,
    over ``buffer``, without copying: over shared memory (read-only, valid
    until the stepper's next step or release) or over a buffer of the
    client's own. The annotations are the sections this client reads (a
    spec without one of them is refused); where each lies, its type and
    shape are the spec's."""

    observations: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    infos: np.ndarray
    final_observations: np.ndarray
    final_infos: np.ndarray
    final_mask: np.ndarray
    episode_metrics: np.ndarray
    metrics_mask: np.ndarray

    def __init__(self, buffer: Any, layout: Layout) -> None:
        for name, start, dtype, shape in layout.sections:
            setattr(self, name, np.ndarray(shape, dtype, buffer=buffer, offset=start))


StepReply = Sections
"""A step reply's sections."""


_OFFSETS_AT = protocol.StepResponse.offsets.offset
_MAX_VIEWS = 16


def open_step_service(node: Any, name: str) -> Any:
    """Opens the step service ``name`` (a batch's, from its spec)."""
    return (
        node.service_builder(_service(name))
        .request_response(iox2.Slice[ctypes.c_float], iox2.Slice[ctypes.c_uint8])
        .request_header(protocol.StepRequest)
        .response_header(protocol.StepResponse)
        .open()
    )


class Stepper:
    """The step client of one batch of ``num_envs`` envs, from the batch's
    create reply ``spec`` (its ``step_service`` and ``step_event``)."""

    def __init__(self, connection: Connection, spec: dict[str, Any], num_envs: int) -> None:
        self.connection = connection
        self.batch = spec["batch"]
        self.num_envs = num_envs
        self._event = connection.node.service_builder(_service(spec["step_event"])).event().open()
        self._notifier = self._event.notifier_builder().create()
        self._service = open_step_service(connection.node, spec["step_service"])
        self._client = (
            self._service.client_builder()
            .initial_max_slice_len(2 * num_envs)
            .allocation_strategy(iox2.AllocationStrategy.PowerOfTwo)
            .create()
        )
        self._seq = 0
        self._held: tuple[Any, Any] | None = None
        self.layout = Layout(spec)
        self._offsets = bytes((ctypes.c_uint64 * protocol.SECTIONS)(*self.layout.offsets))
        # The sections over each reply chunk seen: the server's few chunks
        # come round again and again, so their views are made once.
        self._views: dict[tuple[int, int], Sections] = {}

    def step(self, actions: np.ndarray) -> Sections:
        """Sends ``actions`` (float32, num_envs × 2, C-contiguous) and waits
        for the reply, which stays valid until the next step or
        :meth:`release`; a refusal raises the exception of its kind."""
        self.connection._check_open()
        self.release()
        count = actions.size
        request = self._client.loan_slice_uninit(count)
        self._seq += 1
        header = request.user_header().contents
        header.version = protocol.PROTOCOL_VERSION
        header.reserved = 0
        header.batch = self.batch
        header.seq = self._seq
        ctypes.memmove(request.payload_ptr, actions.ctypes.data, 4 * count)
        pending = request.assume_init().send()
        try:
            self._notifier.notify()
            response = self.connection._wait(pending, self.batch, step_service=self._service)
        except BaseException:
            pending.delete()
            raise
        self._held = (response, pending)
        reply_header = response.user_header().contents
        length = response.header.number_of_elements
        if reply_header.status != 0:
            body = ctypes.string_at(response.payload_ptr, length)
            self.release()
            raise _refusal(body)
        if reply_header.seq != self._seq:
            self.release()
            raise ServerGone(f"step reply {reply_header.seq} to request {self._seq}: the stream is out of order")
        # The sections are where the spec says, and the body holds them all.
        offsets = ctypes.string_at(ctypes.addressof(reply_header) + _OFFSETS_AT, len(self._offsets))
        if offsets != self._offsets or length < self.layout.bytes:
            self.release()
            raise ServerGone(
                f"a step reply of {length} bytes with sections at {list(reply_header.offsets)} does not match "
                f"the batch's spec ({self.layout.bytes} bytes, sections at {list(self.layout.offsets)})"
            )
        key = (response.payload_ptr, length)
        views = self._views.get(key)
        if views is None:
            if len(self._views) >= _MAX_VIEWS:
                self._views.clear()
            # Read-only: received memory is only read (see the module's notes).
            raw = np.frombuffer((ctypes.c_uint8 * length).from_address(key[0]), dtype=np.uint8)
            raw.flags.writeable = False
            views = self._views[key] = Sections(raw, self.layout)
        return views

    def release(self) -> None:
        """Frees the last reply's shared memory (its arrays go stale)."""
        if self._held is not None:
            response, pending = self._held
            self._held = None
            response.delete()
            pending.delete()

    def close(self) -> None:
        """Deletes the ports; idempotent."""
        self.release()
        self._views.clear()
        if self._client is not None:
            self._client.delete()
            self._notifier.delete()
            self._client = self._notifier = None
            self._service = self._event = None
