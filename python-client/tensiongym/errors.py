"""The exceptions of the tensiongym client. All derive from
:class:`TensiongymError`; bad arguments raise the built-in ``ValueError``."""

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


class ServerRefused(TensiongymError):
    """The server refused a request; the message is the server's."""


class ProtocolMismatch(TensiongymError):
    """The server speaks another protocol version than this client."""


class ClosedError(TensiongymError):
    """The environment (or connection) was used after ``close()``."""
