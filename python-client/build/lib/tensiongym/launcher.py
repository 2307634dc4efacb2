"""Finding the ``tensiongym-server`` binary and running a private server.

The binary is looked for in this order:

1. the ``TENSIONGYM_SERVER`` environment variable (a path);
2. ``tensiongym-server`` on ``PATH``;
3. ``target/release/tensiongym-server`` of the checkout this package sits in
   (an editable install from the repository).

A private server is started under a unique ``--name`` and stopped by
:meth:`PrivateServer.stop`, at interpreter exit, and (on Linux) within a
second of this process dying, however it dies: the server is given
``--parent-pid`` and checks it every second.
"""

from __future__ import annotations

import os
import secrets
import shutil
import subprocess
import tempfile
import weakref
from pathlib import Path

from .errors import ServerNotFound

BUILD_HINT = (
    "build it with `cargo build --release` in the tensiongym checkout "
    "(or `make test`), or set TENSIONGYM_SERVER=/path/to/tensiongym-server"
)


def find_binary(name: str, variable: str) -> Path:
    """The workspace executable ``name``: the path in ``variable``, then
    ``PATH``, then the checkout's ``target/release``; or
    :class:`ServerNotFound` saying how to build it."""
    named = os.environ.get(variable)
    if named:
        path = Path(named)
        if path.is_file() and os.access(path, os.X_OK):
            return path
        raise ServerNotFound(f"{variable}={named!r} is not an executable file; {BUILD_HINT}")
    on_path = shutil.which(name)
    if on_path:
        return Path(on_path)
    checkout = Path(__file__).resolve().parents[2] / "target" / "release" / name
    if checkout.is_file() and os.access(checkout, os.X_OK):
        return checkout
    raise ServerNotFound(f"no {name} binary found ({variable}, PATH, {checkout}); {BUILD_HINT}")


def find_server_binary() -> Path:
    """The ``tensiongym-server`` executable (see :func:`find_binary`)."""
    return find_binary("tensiongym-server", "TENSIONGYM_SERVER")


class PrivateServer:
    """A ``tensiongym-server`` process of this client's own.

    Args:
        binary: the executable (default: :func:`find_server_binary`).
        spin_us: the server's ``--spin-us`` (µs of busy-polling after each
            answer; 0 blocks at once).
        transport_only: the server's ``--transport-only`` (no physics; for
            measuring the transport).
        max_clients: the server's ``--max-clients``: connections (one per
            env, vector env or process) it admits at once.
        log_level: the server's ``--log-level`` (error, warn, info, debug
            or trace); None leaves it to ``RUST_LOG``, else info.
    """

    def __init__(
        self,
        binary: Path | None = None,
        *,
        spin_us: int = 0,
        transport_only: bool = False,
        max_clients: int = 16,
        log_level: str | None = None,
    ) -> None:
        if spin_us < 0:
            raise ValueError(f"spin_us = {spin_us}: must be ≥ 0")
        if max_clients < 1:
            raise ValueError(f"max_clients = {max_clients}: must be ≥ 1")
        self.binary = binary or find_server_binary()
        self.name = f"tensiongym-py-{os.getpid()}-{secrets.token_hex(4)}"
        args = [str(self.binary), "--name", self.name, "--spin-us", str(spin_us), "--max-clients", str(max_clients),
                "--parent-pid", str(os.getpid())]
        if transport_only:
            args.append("--transport-only")
        if log_level is not None:
            args += ["--log-level", log_level]
        with tempfile.NamedTemporaryFile(prefix=f"{self.name}-", suffix=".log", delete=False) as log:
            self.log_path = Path(log.name)
            try:
                self.process = subprocess.Popen(
                    args, stdin=subprocess.DEVNULL, stdout=log, stderr=log, close_fds=True
                )
            except OSError as e:
                self.log_path.unlink(missing_ok=True)
                raise ServerNotFound(f"cannot start {self.binary}: {e}; {BUILD_HINT}") from None
        # Stopped at interpreter exit (weakref.finalize runs then) even if
        # the owner forgets; weakly, so the server object can be collected.
        self._finalizer = weakref.finalize(self, _stop, self.process, self.log_path)

    def alive(self) -> bool:
        """Whether the process is still running."""
        return self.process.poll() is None

    def log_tail(self, lines: int = 20) -> str:
        """The last lines of the server's log."""
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])

    def stop(self) -> None:
        """Stops the server (SIGTERM, then SIGKILL after 5 s); idempotent."""
        self._finalizer()


def _stop(process: subprocess.Popen[bytes], log_path: Path) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    try:
        log_path.unlink()
    except OSError:
        pass
