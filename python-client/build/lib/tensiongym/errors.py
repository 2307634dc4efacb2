"""The exceptions of the tensiongym client. All derive from
:class:`TensiongymError`; bad arguments raise the built-in ``ValueError``.

A refusal from the server carries a machine-readable kind
(``env-server/src/protocol.rs``'s ``ErrorKind``); :func:`refusal` maps it to
the class of :data:`REFUSALS` (a kind this client does not know gives a
plain :class:`ServerRefused`). The message stays the server's.
"""

from __future__ import annotations


class TensiongymError(RuntimeError):
    """Base class of the client's errors."""


class ServerNotFound(TensiongymError):
    """No ``tensiongym-server`` binary was found, or no server answers under
    the given name."""


class ServerGone(TensiongymError):
    """The server went away (killed, crashed or stopped) during a call."""


class ServerUnresponsive(TensiongymError):
    """The server is running but its heartbeat stopped (a stopped process,
    a debugger holding it): nothing it was asked will be answered."""


class ServerTimeout(TensiongymError):
    """The server is alive and beating but did not answer within the
    timeout."""


class BatchClosed(TensiongymError):
    """The batch is gone (closed, or freed by the server) while its server
    is still up."""


class ProtocolMismatch(TensiongymError):
    """The server speaks another protocol version than this client."""


class ClosedError(TensiongymError):
    """The environment (or connection) was used after ``close()``."""


class ServerRefused(TensiongymError):
    """The server refused a request; the message is the server's, ``kind``
    its machine-readable reason."""

    def __init__(self, message: str, kind: str = "internal") -> None:
        super().__init__(message)
        self.kind = kind


class BadRequest(ServerRefused):
    """The request was malformed (a client bug, not a bad argument)."""


class InvalidConfig(ServerRefused, ValueError):
    """The server refused the config (or a reset's scenario); the message
    names the field."""


class InvalidArgument(ServerRefused, ValueError):
    """An argument is out of range: an action, a reset mask or option, an
    env index, a render size, ``num_envs``."""


class LimitExceeded(ServerRefused, ValueError):
    """The request asks for more than the server allows a client: envs,
    batches, threads (``--max-envs``, ``--max-threads``), road memory."""


class NotOwner(ServerRefused):
    """The batch belongs to another client."""


class NeedsReset(ServerRefused):
    """An env must be reset first: it never was, or its episode is over
    and autoreset is disabled."""


class InvalidSnapshot(ServerRefused, ValueError):
    """The env cannot restore these bytes (not its snapshot, or corrupt)."""


class NoBatch(ServerRefused):
    """The server has no such batch (never created, closed or freed)."""


class ProtocolRefused(ServerRefused, ProtocolMismatch):
    """The server refused a request of another protocol version."""


REFUSALS: dict[str, type[TensiongymError]] = {
    "protocol_version": ProtocolRefused,
    "bad_request": BadRequest,
    "invalid_config": InvalidConfig,
    "invalid_argument": InvalidArgument,
    "limit": LimitExceeded,
    "no_batch": NoBatch,
    "not_owner": NotOwner,
    "needs_reset": NeedsReset,
    "invalid_snapshot": InvalidSnapshot,
    "internal": ServerRefused,
}
"""The exception of each refusal kind the server sends."""


def refusal(kind: str, message: str) -> TensiongymError:
    """The exception for a refusal of ``kind`` with the server's
    ``message``."""
    cls = REFUSALS.get(kind, ServerRefused)
    return cls(message, kind)
