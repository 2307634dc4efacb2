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


class ServerTimeout(TensiongymError):
    """The server did not answer within the timeout."""


class ServerRefused(TensiongymError):
    """The server refused a request; the message is the server's."""


class ProtocolMismatch(TensiongymError):
    """The server speaks another protocol version than this client."""


class ClosedError(TensiongymError):
    """The environment (or connection) was used after ``close()``."""
