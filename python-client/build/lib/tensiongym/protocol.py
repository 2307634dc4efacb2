"""The wire protocol of ``tensiongym-server``, mirrored from
``env-server/src/protocol.rs``: the ``#[repr(C)]`` headers as
``ctypes.Structure`` classes with the same iceoryx2 type names, and the
command numbers. What a batch's replies hold (the sections' names, types,
shapes and offsets, the info and metric columns, the config's keys) is not
mirrored: the client reads it from the batch's spec, which the server sends
(``describe``, and the create reply).

``tests/test_protocol_mirror.py`` checks every size and field offset here
against what the server binary reports (``--describe-protocol``).
"""

from __future__ import annotations

import ctypes

PROTOCOL_VERSION = 3

REPLY_EVENT = 0
"""The event id of ``P/response`` notifications that follow a reply."""

HEARTBEAT_EVENT = 1
"""The event id of the server's heartbeat on ``P/response``."""

HEARTBEAT_INTERVAL = 1.0
"""Seconds between two heartbeats of a server, whatever its batches do."""

HANDSHAKE, CREATE, RESET, CLOSE, DESCRIBE, SNAPSHOT, RESTORE, RENDER, SET_CONFIG = range(1, 10)
"""Control command numbers."""

SECTIONS = 10
"""Sections of a step response body: the length of ``StepResponse.offsets``
(the header's own layout; the sections themselves are the spec's)."""


class ControlRequest(ctypes.Structure):
    """Header of a control request."""

    _fields_ = [
        ("version", ctypes.c_uint32),
        ("command", ctypes.c_uint32),
        ("batch", ctypes.c_uint64),
        ("env", ctypes.c_uint32),
        ("nonce", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "TensiongymControlRequest"


class ControlResponse(ctypes.Structure):
    """Header of a control response: status 0 done, 1 refused; ``nonce``
    echoes the request's (a reply with another belongs to a dead client
    whose place this one took, and is dropped)."""

    _fields_ = [
        ("version", ctypes.c_uint32),
        ("status", ctypes.c_uint32),
        ("batch", ctypes.c_uint64),
        ("nonce", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "TensiongymControlResponse"


class StepRequest(ctypes.Structure):
    """Header of a step request; the payload is the actions, env-major."""

    _fields_ = [
        ("version", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("batch", ctypes.c_uint64),
        ("seq", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        return "TensiongymStepRequest"


class StepResponse(ctypes.Structure):
    """Header of a step response; ``offsets`` are the byte offsets of the
    sections in the body, as the batch's spec's ``step_layout`` gives them.
    A refusal (status 1) has a JSON body ``{"error", "kind"}``."""

    _fields_ = [
        ("version", ctypes.c_uint32),
        ("status", ctypes.c_uint32),
        ("seq", ctypes.c_uint64),
        ("num_envs", ctypes.c_uint32),
        ("observation_len", ctypes.c_uint32),
        ("info_len", ctypes.c_uint32),
        ("metrics_len", ctypes.c_uint32),
        ("offsets", ctypes.c_uint64 * SECTIONS),
    ]

    @staticmethod
    def type_name() -> str:
        return "TensiongymStepResponse"


HEADERS = {cls.__name__: cls for cls in (ControlRequest, ControlResponse, StepRequest, StepResponse)}


def control_service(prefix: str) -> str:
    """``P/control``."""
    return f"{prefix}/control"


def request_event(prefix: str) -> str:
    """``P/request``: notified by clients after sending a control request
    (a step notifies its batch's own ``step_event``, named in the create
    reply with its ``step_service``)."""
    return f"{prefix}/request"


def response_event(prefix: str) -> str:
    """``P/response``: notified by the server after answering."""
    return f"{prefix}/response"
