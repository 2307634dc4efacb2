"""Shared fixtures for the end-to-end tests.

A skipped test would let the suite pass without checking what it claims, so
any skip fails the run unless TENSIONGYM_ALLOW_SKIPS=1 is set.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# The Python client finds the freshly built server through this variable.
os.environ.setdefault("TENSIONGYM_SERVER", str(ROOT / "target" / "release" / "tensiongym-server"))


def _binary(name: str, env_var: str) -> Path:
    path = Path(os.environ.get(env_var, ROOT / "target" / "release" / name))
    if not path.is_file():
        raise pytest.UsageError(f"{path} not found: build it with `cargo build --release` (or set {env_var})")
    return path


@pytest.fixture(scope="session")
def sim() -> Path:
    """Path of the tensiongym-sim binary."""
    return _binary("tensiongym-sim", "TENSIONGYM_SIM")


@pytest.fixture(scope="session")
def server() -> Path:
    """Path of the tensiongym-server binary."""
    return _binary("tensiongym-server", "TENSIONGYM_SERVER")


def run(binary: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """Runs a CLI and returns its completed process (never raises on exit code)."""
    return subprocess.run([str(binary), *args], capture_output=True, text=True, timeout=120)


def _ipc_files() -> set[str]:
    """iceoryx2's shared-memory and node/service files, but the one global
    management file per prefix that iceoryx2 keeps on purpose."""
    found = {str(p) for p in Path("/dev/shm").glob("iox2_*") if not p.name.endswith("global_mgmt")}
    for folder in ("nodes", "services"):
        found |= {str(p) for p in (Path("/tmp/iceoryx2") / folder).glob("*")}
    return found


def pytest_sessionstart(session: pytest.Session) -> None:
    # Only what this session adds counts: other tensiongym users on the
    # machine (a training run) keep their servers and files.
    session.config._ipc_files_before = _ipc_files()
    session.config._servers_before = set(_private_servers())


def _private_servers() -> list[str]:
    """Command lines of the Python client's private servers still running."""
    out = subprocess.run(["pgrep", "-fa", "tensiongym-server --name tensiongym-py-"], capture_output=True, text=True)
    return [line for line in out.stdout.splitlines() if line.strip()]


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    left = sorted(set(_private_servers()) - session.config._servers_before)
    if left and exitstatus == 0:
        print("\nprivate servers left running after the tests:\n" + "\n".join(left))
        session.exitstatus = 1
    files = sorted(_ipc_files() - session.config._ipc_files_before)
    if files and exitstatus == 0:
        print("\nshared-memory files left behind by the tests:\n" + "\n".join(files))
        session.exitstatus = 1
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = len(reporter.stats.get("skipped", [])) if reporter else 0
    if skipped and os.environ.get("TENSIONGYM_ALLOW_SKIPS") != "1" and exitstatus == 0:
        print(f"\n{skipped} test(s) skipped: failing the run (set TENSIONGYM_ALLOW_SKIPS=1 to allow)")
        session.exitstatus = 1
