"""The test session counts only what it made: a tensiongym-server of
someone else on the machine (a training run beside the tests, under
iceoryx2's default root) is neither seen as a leftover server nor are its
files counted, while one of the session's own is."""

from __future__ import annotations

import os
import secrets
import subprocess
import time
from pathlib import Path

import conftest


def _start(server: Path, name: str, env: dict[str, str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen([str(server), "--name", name], env=env, stderr=subprocess.DEVNULL)


def _wait_for(predicate, what: str) -> None:
    deadline = time.monotonic() + 20
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def test_another_users_server_is_not_counted_and_the_sessions_own_is(server: Path, tmp_path: Path) -> None:
    # Someone else's server: the default iceoryx2 config, a name in the
    # pattern of the Python client's private servers.
    foreign_env = {k: v for k, v in os.environ.items() if k != "TENSIONGYM_IOX2_CONFIG"}
    foreign_name = f"tensiongym-py-{os.getpid()}-{secrets.token_hex(4)}"
    foreign = _start(server, foreign_name, foreign_env)
    own = None
    try:
        default_root = Path("/tmp/iceoryx2/services")
        _wait_for(lambda: any(default_root.glob("*.service")), "the foreign server's services")
        assert not any(foreign_name in line for line in conftest._session_servers())
        assert not any("/tmp/iceoryx2/" in f or "/iox2_" in f for f in conftest._ipc_files())
        # The session's own server is seen, and so are its files.
        own = _start(server, f"tg-own-{secrets.token_hex(4)}", dict(os.environ))
        _wait_for(lambda: any(str(own.pid) == line.split()[0] for line in conftest._session_servers()), "own server")
        _wait_for(lambda: any(str(conftest.IPC_ROOT) in f for f in conftest._ipc_files()), "own files")
    finally:
        for process in (foreign, own):
            if process is not None:
                process.terminate()
                process.wait(timeout=10)
