"""Bad CLI input (issue 16, part 7): every value tensiongym-sim and
tensiongym-server take is checked before any work, and a bad one ends the
process at once with exit code 2 and a message naming the flag and the
value: no panic, no backtrace, no hang (the subprocess timeout is the hang
check), no server left running."""

from __future__ import annotations

import math
import signal
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

# A case that ran into work instead of refusing it is a failure; this long
# is far more than any check takes.
TIMEOUT_S = 30

# Input files the cases name as {tmp}/<name>.
FILES: dict[str, bytes] = {
    "empty.json": b"{}",
    "broken.json": b'{"scenario": ',
    "unknown.json": b'{"bogus": 1}',
    "fine_step.json": b'{"vehicle": {"integration": {"step": 1e-12}}}',
    "bumps.json": b'{"scenario": {"kind": "train", "max_bumps": 1000000}}',
    "period.json": b'{"control_period": 0}',
    "a8.bin": bytes(8),
    "a7.bin": bytes(7),
    "a24.bin": bytes(24),
    "a0.bin": b"",
    "nan.bin": struct.pack("<2f", 0.0, math.nan),
    "inf.bin": struct.pack("<2f", math.inf, 0.0),
    # One step past 3.6e7 physics steps: 30 a step at the default
    # control_period 0.01 s and integration.step 1/3000 s.
    "long.bin": bytes(8 * 1_200_001),
    "step_1e-12.toml": b"[integration]\nstep = 1e-12\n",
    "step_1e-6.toml": b"[integration]\nstep = 1e-6\n",
    # RK4 with the explicit friction takes 2e-4 s, semi-implicit Euler not.
    "step_2e-4.toml": b'[integration]\nscheme = "rk4"\nfriction = "explicit"\nstep = 2e-4\n',
    "broken.toml": b"[integration\nstep = 1e-4\n",
    "unknown.toml": b"[integration]\nstepp = 1e-4\n",
    "long_chain.toml": b"[track]\nshoes = 86\n",
    "iox2_broken.toml": b"[global\nroot-path = 'x'\n",
    "blocker": b"",
}


@dataclass(frozen=True)
class Case:
    binary: str  # "sim" or "server"
    args: tuple[str, ...]  # {tmp} is the case's tmp_path
    needles: tuple[str, ...]  # what stderr must name: the flag and the value

    @property
    def id(self) -> str:
        return f"{self.binary}:" + " ".join(self.args).replace("{tmp}/", "")


def sim(*args: str, needles: tuple[str, ...]) -> Case:
    return Case("sim", args, needles)


def server(*args: str, needles: tuple[str, ...]) -> Case:
    # A private name, so a case the server wrongly accepts cannot take over
    # a real server's services.
    name = () if "--name" in args else ("--name", "tg-bad-input-test")
    return Case("server", (*name, *args), needles)


def sim_with(command: str, defaults: dict[str, str], *args: str, needles: tuple[str, ...]) -> Case:
    """A sim case: `command` with `args`, and each default flag `args` does not give."""
    rest = [x for flag, value in defaults.items() if flag not in args for x in (flag, value)]
    return sim(command, *rest, *args, needles=needles)


ROLLOUT = ("rollout", "--config", "{tmp}/empty.json", "--seed", "1", "--out", "{tmp}/o.bin")


def rollout(*args: str, needles: tuple[str, ...], envs: str = "1", actions: str = "a8.bin") -> Case:
    return sim(*ROLLOUT, "--num-envs", envs, "--actions", f"{{tmp}}/{actions}", *args, needles=needles)


SIM_CASES = [
    # rollout: the panic (8 n wrapped to 0) first.
    rollout(envs="2305843009213693952", actions="a24.bin", needles=("--num-envs", "2305843009213693952")),
    rollout(envs="0", needles=("--num-envs", "0")),
    rollout(envs="1025", needles=("--num-envs", "1025")),
    rollout(envs="18446744073709551615", needles=("--num-envs", "18446744073709551615")),
    rollout(envs="18446744073709551616", needles=("--num-envs", "18446744073709551616")),
    rollout(envs="-1", needles=("--num-envs", "-1")),
    rollout(envs="abc", needles=("--num-envs", "abc")),
    rollout(envs="1.5", needles=("--num-envs", "1.5")),
    rollout("--autoreset", "never", needles=("--autoreset", "never")),
    rollout(actions="missing.bin", needles=("--actions", "missing.bin")),
    rollout(actions="a0.bin", needles=("--actions", "0 bytes")),
    rollout(actions="a7.bin", needles=("--actions", "7 bytes")),
    rollout(envs="2", actions="a8.bin", needles=("--actions", "8 bytes", "--num-envs 2")),
    rollout(actions="nan.bin", needles=("--actions", "NaN")),
    rollout(actions="inf.bin", needles=("--actions", "inf")),
    rollout(actions="long.bin", needles=("--actions", "1200001 steps")),
    sim("rollout", "--config", "{tmp}/missing.json", "--num-envs", "1", "--seed", "1", "--actions", "{tmp}/a8.bin",
        "--out", "{tmp}/o.bin", needles=("--config", "missing.json")),
    sim("rollout", "--config", "{tmp}", "--num-envs", "1", "--seed", "1", "--actions", "{tmp}/a8.bin",
        "--out", "{tmp}/o.bin", needles=("--config", "cannot read")),
    *[
        sim("rollout", "--config", f"{{tmp}}/{config}", "--num-envs", "1", "--seed", "1", "--actions", "{tmp}/a8.bin",
            "--out", "{tmp}/o.bin", needles=("--config", config, field))
        for config, field in [
            ("broken.json", "JSON"),
            ("unknown.json", "bogus"),
            ("fine_step.json", "integration.step"),
            ("bumps.json", "max_bumps"),
            ("period.json", "control_period"),
        ]
    ],
    sim("rollout", "--config", "{tmp}/empty.json", "--num-envs", "1", "--seed", "-1", "--actions", "{tmp}/a8.bin",
        "--out", "{tmp}/o.bin", needles=("--seed", "-1")),
    sim("rollout", "--config", "{tmp}/empty.json", "--num-envs", "1", "--seed", "1", "--actions", "{tmp}/a8.bin",
        "--out", "{tmp}/no/such/dir/o.bin", needles=("--out", "no/such/dir")),
    sim("rollout", "--config", "{tmp}/empty.json", "--num-envs", "1", "--seed", "1", "--actions", "{tmp}/a8.bin",
        "--out", "{tmp}", needles=("--out", "cannot write")),
    # road
    *[
        sim("road", flag, value, "--csv", "{tmp}/r.csv", needles=(flag, shown))
        for flag, value, shown in [
            ("--length", "-5", "-5"),
            ("--length", "0", "0"),
            ("--length", "nan", "NaN"),
            ("--length", "inf", "inf"),
            ("--length", "1e6", "1000000"),
            ("--dx", "0", "0"),
            ("--dx", "-0.05", "-0.05"),
            ("--dx", "nan", "NaN"),
            ("--dx", "1e-9", "0.000000001"),
            ("--dx", "0.5", "0.5"),
            ("--correlation", "2", "2"),
            ("--correlation", "-0.1", "-0.1"),
            ("--correlation", "nan", "NaN"),
            ("--profile", "bumpy", "bumpy"),
            ("--class", "Q", "Q"),
            ("--seed", "-3", "-3"),
        ]
    ],
    sim("road", "--profile", "obstacles", "--length", "100", "--csv", "{tmp}/r.csv", needles=("--length", "obstacles")),
    sim("road", "--coherence", "isotropic", "--correlation", "0.5", "--csv", "{tmp}/r.csv",
        needles=("--coherence isotropic", "--correlation 0.5")),
    sim("road", "--profile", "flat", "--length", "100000", "--dx", "1e-5", "--csv", "{tmp}/r.csv",
        needles=("--dx", "0.00001")),
    sim("road", "--csv", "{tmp}/no/such/dir/r.csv", needles=("--csv", "no/such/dir")),
    # ripple
    *[
        sim_with("ripple", {"--warmup": "0", "--duration": "0.01"}, *args, needles=needles)
        for args, needles in [
            (("--warmup", "-1"), ("--warmup", "-1")),
            (("--warmup", "nan"), ("--warmup", "NaN")),
            (("--warmup", "601"), ("--warmup", "601")),
            (("--duration", "0"), ("--duration", "0")),
            (("--duration", "601"), ("--duration", "601")),
            (("--every", "0"), ("--every", "0")),
            (("--every", "1001"), ("--every", "1001")),
            (("--speed-kmh", "0"), ("--speed-kmh", "0")),
            (("--speed-kmh", "81"), ("--speed-kmh", "81")),
            (("--tooth-profile", "gear"), ("--tooth-profile", "gear")),
            (("--params", "{tmp}/missing.toml"), ("--params", "missing.toml")),
        ]
    ],
    # run
    *[
        sim_with("run", {"--scenario": "flat", "--duration": "0.05"}, *args, needles=needles)
        for args, needles in [
            (("--duration", "0"), ("--duration", "0")),
            (("--duration", "-1"), ("--duration", "-1")),
            (("--duration", "nan"), ("--duration", "NaN")),
            (("--duration", "inf"), ("--duration", "inf")),
            (("--duration", "3601"), ("--duration", "3601")),
            (("--speed-kmh", "0"), ("--speed-kmh", "0")),
            (("--speed-kmh", "-5"), ("--speed-kmh", "-5")),
            (("--speed-kmh", "81"), ("--speed-kmh", "81")),
            (("--speed-kmh", "nan"), ("--speed-kmh", "NaN")),
            (("--length", "0"), ("--length", "0")),
            (("--length", "10001"), ("--length", "10001")),
            (("--params", "{tmp}/missing.toml"), ("--params", "missing.toml")),
            (("--params", "{tmp}/broken.toml"), ("--params", "broken.toml", "line 1")),
            (("--params", "{tmp}/unknown.toml"), ("--params", "stepp")),
            # The hang: 1e12 force evaluations a simulated second.
            (("--params", "{tmp}/step_1e-12.toml"), ("--params", "integration.step = 0.000000000001")),
            (("--params", "{tmp}/step_1e-6.toml", "--duration", "3600"), ("--duration 3600", "1e-6", "physics steps")),
            (
                ("--params", "{tmp}/step_2e-4.toml", "--integrator", "symplectic"),
                ("--params", "integration.step = 0.0002"),
            ),
            (("--params", "{tmp}/long_chain.toml"), ("--params", "too long for the wheels")),
            (("--integrator", "euler"), ("--integrator", "euler")),
            (("--tensioner", "pid"), ("--tensioner", "pid")),
            (("--class", "Z"), ("--class", "Z")),
            (("--scenario", "moon"), ("--scenario", "moon")),
            (("--seed", "abc"), ("--seed", "abc")),
            (("--csv", "{tmp}/no/such/dir/a.csv"), ("--csv", "no/such/dir")),
        ]
    ],
    # 2000 m at 0.5 km/h: 14,400 s, 4.3e7 steps of 1/3000 s.
    sim("run", "--scenario", "iso8608", "--speed-kmh", "0.5", "--length", "2000",
        needles=("--speed-kmh 0.5", "--length 2000", "physics steps")),
    # render
    *[
        sim_with("render", {"--scenario": "flat", "--duration": "1", "--png": "{tmp}/x.png"}, *args, needles=needles)
        for args, needles in [
            (("--time", "-1"), ("--time", "-1")),
            (("--time", "nan"), ("--time", "NaN")),
            (("--time", "2"), ("--time", "2", "past the scenario's end")),
            (("--time", "0.5", "--width", "0"), ("--width", "0")),
            (("--time", "0.5", "--height", "0"), ("--height", "0")),
            (("--time", "0.5", "--width", "8193"), ("--width", "8193")),
            (("--time", "0.5", "--height", "100000"), ("--height", "100000")),
            (("--time", "0.5", "--width", "-1"), ("--width", "-1")),
            (("--time", "0.5", "--width", "4294967296"), ("--width", "4294967296")),
            (("--time", "0.5", "--duration", "0"), ("--duration", "0")),
        ]
    ],
    sim("render", "--scenario", "flat", "--duration", "100", "--time", "99", "--params", "{tmp}/step_1e-6.toml",
        "--png", "{tmp}/x.png", needles=("--time 99", "physics steps")),
    sim("render", "--scenario", "flat", "--duration", "1", "--time", "0.5", "--png", "{tmp}/no/such/dir/x.png",
        needles=("--png", "no/such/dir")),
    # bench: every case must fail before its runs begin.
    *[
        sim("bench", "--out", "{tmp}/bench", *args, needles=needles)
        for args, needles in [
            (("--controllers", "pid"), ("--controllers", "pid")),
            (("--controllers", "locked,locked"), ("--controllers", "locked", "twice")),
            (("--controllers", ""), ("--controllers", "unknown controller")),
            (("--scenarios", "d"), ("--scenarios", "unknown scenario `d`")),
            (("--scenarios", "d200"), ("--scenarios", "d200")),
            (("--scenarios", "d0"), ("--scenarios", "d0")),
            (("--scenarios", "dnan"), ("--scenarios", "dnan")),
            (("--scenarios", "obstacles,obstacles"), ("--scenarios", "obstacles", "twice")),
            (("--scenarios", "d0.001"), ("--scenarios d0.001", "physics steps")),
            (("--seeds", "5..1"), ("--seeds", "5..1")),
            (("--seeds", "1..20000"), ("--seeds", "1..20000")),
            (("--seeds", "1,1"), ("--seeds", "1,1", "twice")),
            (("--seeds", "x"), ("--seeds", "x")),
            (("--seeds", "-1"), ("--seeds", "-1")),
            (("--seeds", ""), ("--seeds",)),
            (("--length", "0"), ("--length", "0")),
            (("--length", "20000"), ("--length", "20000")),
            (("--duration", "0"), ("--duration", "0")),
            (("--duration", "4000"), ("--duration", "4000")),
            (("--threads", "100000"), ("--threads", "100000")),
            (("--threads", "-1"), ("--threads", "-1")),
            (("--params", "{tmp}/step_1e-12.toml"), ("--params", "integration.step")),
            (("--integrator", "foo"), ("--integrator", "foo")),
        ]
    ],
    sim("bench", "--out", "{tmp}/blocker/sub", needles=("--out", "blocker/sub")),
    # tune
    *[
        sim("tune", "--out", "{tmp}/gains.toml", *args, needles=needles)
        for args, needles in [
            (("--population", "2"), ("--population", "2")),
            (("--population", "1001"), ("--population", "1001")),
            (("--generations", "0"), ("--generations", "0")),
            (("--generations", "1001"), ("--generations", "1001")),
            (("--length", "-1"), ("--length", "-1")),
            (("--duration", "0"), ("--duration", "0")),
            (("--threads", "100000"), ("--threads", "100000")),
            (("--seed", "-1"), ("--seed", "-1")),
        ]
    ],
    sim("tune", "--out", "{tmp}/no/such/dir/gains.toml", needles=("--out", "no/such/dir")),
    sim("tune", "--out", "{tmp}", needles=("--out", "cannot write")),
    # static
    *[
        sim("static", *args, needles=needles)
        for args, needles in [
            (("--pretension", "0"), ("--pretension", "0")),
            (("--pretension", "-30000"), ("--pretension", "-30000")),
            (("--pretension", "nan"), ("--pretension", "NaN")),
            (("--pretension", "inf"), ("--pretension", "inf")),
            (("--params", "{tmp}/missing.toml"), ("--params", "missing.toml")),
            (("--params", "{tmp}/step_1e-12.toml"), ("--params", "integration.step")),
            (("--out", "{tmp}/no/such/dir/p.toml"), ("--out", "no/such/dir")),
        ]
    ],
    # envelope and the command itself
    sim("envelope", "--bogus", needles=("--bogus",)),
    sim("envelope", "--json=yes", needles=("--json", "yes")),
    sim("fly", needles=("fly",)),
]

SERVER_CASES = [
    *[server("--max-clients", v, needles=("--max-clients", v)) for v in
      ["0", "65", "1000000", "18446744073709551615", "-1", "abc", ""]],
    *[server("--max-envs", v, needles=("--max-envs", v)) for v in ["0", "65537", "-3", "1e3", "abc"]],
    *[server("--name", v, needles=("--name", v)) for v in ["/", "a/b", "a b", "x" * 65, "é", "a:b"]],
    # Values a message cannot show plainly: the flag must be named.
    *[server("--name", v, needles=("--name",)) for v in ["", "a\nb"]],
    *[server("--parent-pid", v, needles=("--parent-pid", v)) for v in ["0", "999999999", "-5", "abc"]],
    *[server("--spin-us", v, needles=("--spin-us", v)) for v in ["1000001", "-1", "abc"]],
    *[server("--max-threads", v, needles=("--max-threads", v)) for v in ["0", "100000", "-1"]],
    *[server("--log-level", v, needles=("--log-level", v)) for v in ["loud", "INFO", "5"]],
    server("--iceoryx2-config", "{tmp}/missing.toml", needles=("--iceoryx2-config", "missing.toml")),
    server("--iceoryx2-config", "{tmp}", needles=("--iceoryx2-config",)),
    server("--iceoryx2-config", "{tmp}/iox2_broken.toml", needles=("--iceoryx2-config", "iox2_broken.toml")),
]

CASES = SIM_CASES + SERVER_CASES


def test_the_table_covers_both_binaries() -> None:
    assert len(SIM_CASES) >= 70 and len(SERVER_CASES) >= 30 and len(CASES) >= 100
    assert len({c.id for c in CASES}) == len(CASES), "duplicate cases"


def run_bounded(argv: list[str]) -> tuple[int | None, str, str]:
    """Runs argv; on the timeout, stops it (SIGINT first, so a server that
    wrongly started removes its shared memory) and returns code None."""
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=TIMEOUT_S)
        return proc.returncode, out, err
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
        return None, out, err


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_exits_2_naming_the_flag_and_value(
    case: Case, tmp_path: Path, request: pytest.FixtureRequest
) -> None:
    for name, content in FILES.items():
        (tmp_path / name).write_bytes(content)
    binary = request.getfixturevalue(case.binary)
    argv = [str(binary), *(a.replace("{tmp}", str(tmp_path)) for a in case.args)]
    code, out, err = run_bounded(argv)
    assert code is not None, f"still running after {TIMEOUT_S} s (stopped): {err[-2000:]}"
    assert "panicked" not in out + err, err
    assert "backtrace" not in (out + err).lower(), err
    assert code == 2, f"exit code {code}: {err}"
    needles = [n.replace("{tmp}", str(tmp_path)) for n in case.needles]
    if case.binary == "sim":
        # One line that says it all (clap adds usage hints below its own).
        where = err.splitlines()[0] if err else ""
        assert where.startswith(("tensiongym-sim: error: ", "error: ")), err
    else:
        where = err
    for needle in needles:
        assert needle in where, f"{needle!r} not in {where!r}"
