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


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = len(reporter.stats.get("skipped", [])) if reporter else 0
    if skipped and os.environ.get("TENSIONGYM_ALLOW_SKIPS") != "1" and exitstatus == 0:
        print(f"\n{skipped} test(s) skipped: failing the run (set TENSIONGYM_ALLOW_SKIPS=1 to allow)")
        session.exitstatus = 1
