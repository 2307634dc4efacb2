"""The tensiongym-sim bench, scenarios and tune contracts (issues 5 and
17), from outside the binary: a short bench run writes every metric column
and the series, `tensiongym report` draws every figure from them and its
aggregates are the means of the rows, the scenario presets resolve to the
specs the bench runs, and bad arguments fail cleanly."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

from conftest import run
from test_sim_cli import assert_clean_failure

# The console script the package installs, beside this interpreter.
REPORT = [str(Path(sys.executable).parent / "tensiongym"), "report"]

SIDES = ("left", "right")
SPANS = ("sprocket_roller1", "roller1_roller2", "roller2_roller3", "roller3_roller4", "roller4_idler")
PER_SIDE = (
    ["L_err_rms_m", "L_err_max_m", "L_err_p95_m", "L_err_p99_m", "chain_length_std_m", "wheel_off_time_s"]
    + ["tooth_disengagements", "derailed", "spool_rms_m"]
    + [f"span_tension_{stat}_N_{span}" for span in SPANS for stat in ("peak", "mean", "std")]
)
COLUMNS = ["controller", "scenario", "seed", "vertical_accel_rms_m_s2", "heave_peak_m", "ride_wk_rms_m_s2", "ride_vdv_m_s1_75"]
COLUMNS += [f"{m}_{s}" for m in PER_SIDE for s in SIDES]
FIGURES = [
    "fig08_idler_vs_theta_ref.png",
    "fig09_envelope_length.png",
    "fig10_robustness.png",
    "fig13_span_tensions.png",
    "fig14_ride.png",
    "fig15_L_distributions.png",
]


def test_the_paper_hydraulics_run_all_three_robustness_variants(sim: Path, tmp_path: Path) -> None:
    out = tmp_path / "bench"
    preset = Path(__file__).parents[1] / "docs" / "presets" / "paper-hydraulics.toml"
    proc = run(
        sim, "bench", "--controllers", "envelope-pid", "--scenarios", "obstacles", "--seeds", "1..1",
        "--duration", "2", "--no-series", "--params", str(preset), "--out", str(out),
    )
    assert proc.returncode == 0, proc.stderr
    with (out / "metrics.csv").open() as f:
        scenarios = sorted(r["scenario"] for r in csv.DictReader(f))
    assert scenarios == ["obstacles", "obstacles_Ctc+100%", "obstacles_Kc-50%", "obstacles_Kq+50%"]
    assert "skipping" not in proc.stderr


def test_a_short_bench_writes_every_metric_and_figure(sim: Path, tmp_path: Path) -> None:
    out = tmp_path / "bench"
    proc = run(
        sim, "bench", "--controllers", "envelope-pid,locked,huh,link", "--scenarios", "obstacles,d30",
        "--seeds", "1..2", "--length", "15", "--duration", "7", "--out", str(out),
    )
    assert proc.returncode == 0, proc.stderr
    # The bench writes rows and series, nothing graphical, and names the
    # command that draws them.
    assert not list(out.glob("*.png"))
    assert f"tensiongym report {out}" in proc.stdout
    with (out / "metrics.csv").open() as f:
        runs = list(csv.DictReader(f))
    for column in COLUMNS:
        assert column in runs[0], column
    reported = subprocess.run([*REPORT, str(out)], check=False, capture_output=True, text=True, timeout=300)
    assert reported.returncode == 0, reported.stderr
    with (out / "aggregates.csv").open() as f:
        means = list(csv.DictReader(f))
    # 4 controllers × 2 scenarios × 2 seeds, plus the robustness runs: Kc
    # − 50 % needs the paper's hydraulics (the default orifice valve has no
    # Kc of its own), and the bench says so.
    assert len(runs) == 4 * 2 * 2 + 2
    assert {r["scenario"] for r in runs} >= {"obstacles", "d30", "obstacles_Kq+50%", "obstacles_Ctc+100%"}
    assert "skipping the Kc-50% robustness run" in proc.stderr
    # The aggregates are the means over the seeds, recomputed here.
    for mean in means:
        members = [r for r in runs if r["controller"] == mean["controller"] and r["scenario"] == mean["scenario"]]
        assert int(float(mean["seeds"])) == len(members)
        for key in ("L_err_rms_m_left", "span_tension_peak_N_roller4_idler_right", "vertical_accel_rms_m_s2"):
            expected = sum(float(m[key]) for m in members) / len(members)
            assert math.isclose(float(mean[key]), expected, rel_tol=1e-9), key
    # Metrics are physical: an RMS is no larger than the max, the p95 lies
    # between them, and tensions are tens of kilonewtons.
    for r in runs:
        for side in SIDES:
            rms, p95, peak = (float(r[f"L_err_{k}_m_{side}"]) for k in ("rms", "p95", "max"))
            assert 0 <= rms <= peak and p95 <= peak
            assert 5e3 < float(r[f"span_tension_mean_N_roller2_roller3_{side}"]) < 1e5
    # The obstacle course is the same for every seed.
    obstacle_runs = [r for r in runs if r["scenario"] == "obstacles" and r["controller"] == "locked"]
    assert obstacle_runs[0]["L_err_rms_m_left"] == obstacle_runs[1]["L_err_rms_m_left"]
    data = json.loads((out / "metrics.json").read_text())
    assert len(data["rows"]) == len(runs) and len(means) == 4 * 2 + 2
    assert data["meta"]["seeds"] == [1, 2]
    # The series: the first seed of every nominal run and the robustness
    # runs, in the metrics window, named as the env's info columns.
    series = json.loads((out / "series.json").read_text())["runs"]
    assert len(series) == 4 * 2 + 2 and {r["seed"] for r in series} == {1}
    for r in series:
        assert r["columns"]["time"] and all(len(v) == len(r["columns"]["time"]) for v in r["columns"].values())
        wanted = {"envelope_error_left", "theta_ref_right", "span_tension_left_roller4_idler", "heave"}
        assert wanted <= set(r["columns"])
    # ... each with the spec `tensiongym-sim scenarios` gives (what
    # `tensiongym bench` resets its policies' episodes with).
    resolved = json.loads(run(sim, "scenarios", "--scenarios", "obstacles,d30", "--seeds", "1", "--length", "15",
                              "--duration", "7").stdout)
    specs = {s["name"]: s["episodes"][0]["spec"] for s in resolved["scenarios"]}
    for r in series:
        assert r["spec"] == specs[r["scenario"].split("_")[0]], r["scenario"]
    for name in FIGURES:
        png = (out / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000, name
    # The headline table names every controller.
    for controller in ("envelope-pid", "locked", "huh", "link"):
        assert controller in reported.stdout


def test_bench_rejects_bad_arguments(sim: Path, tmp_path: Path) -> None:
    out = str(tmp_path / "b")
    assert_clean_failure(run(sim, "bench", "--controllers", "pid", "--out", out), "unknown controller `pid`")
    assert_clean_failure(run(sim, "bench", "--scenarios", "d", "--out", out), "unknown scenario `d`")
    assert_clean_failure(run(sim, "bench", "--scenarios", "d200", "--out", out), "at most 80 km/h")
    assert_clean_failure(run(sim, "bench", "--seeds", "5..1", "--out", out), "the range is empty")
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert_clean_failure(run(sim, "bench", "--out", str(blocker / "sub")), "cannot create --out")


def test_scenarios_resolve_the_presets_the_bench_runs(sim: Path) -> None:
    proc = run(sim, "scenarios", "--scenarios", "obstacles,flat,parked,d20", "--seeds", "3..4", "--length", "50",
               "--duration", "7")
    assert proc.returncode == 0, proc.stderr
    answer = json.loads(proc.stdout)
    assert answer["seeds"] == [3, 4]
    by_name = {s["name"]: s for s in answer["scenarios"]}
    assert list(by_name) == ["obstacles", "flat", "parked", "d20"]
    assert by_name["obstacles"]["config"] == {"kind": "obstacles", "speed_kmh": 30.0, "duration": 7.0}
    assert by_name["flat"]["config"] == {"kind": "flat", "speed_kmh": 20.0, "duration": 7.0}
    assert by_name["parked"]["config"] == {"kind": "flat", "speed_kmh": 0.1, "duration": 7.0}
    # A class-D config draws a fresh road every episode; each episode's spec
    # is seeded, and its metrics window is the rough section.
    assert by_name["d20"]["config"] == {"kind": "iso8608", "class": "D", "speed_kmh": 20.0, "length": 50.0}
    episodes = by_name["d20"]["episodes"]
    assert [e["spec"]["seed"] for e in episodes] == [3, 4]
    for e in episodes:
        assert 0 < e["measure_from_x"] and math.isclose(e["end_x"] - e["measure_from_x"], 50.0)
    assert by_name["obstacles"]["episodes"][0]["measure_from_x"] is None
    assert_clean_failure(run(sim, "scenarios", "--scenarios", "moon"), "unknown scenario `moon`")
    assert_clean_failure(run(sim, "scenarios", "--scenarios", "d90"), "at most 80 km/h")
    assert_clean_failure(run(sim, "scenarios", "--scenarios", "d20,d20"), "twice")
    assert_clean_failure(run(sim, "scenarios", "--seeds", "2..1"), "the range is empty")
    assert_clean_failure(run(sim, "scenarios", "--length", "0"), "--length")


def test_tune_is_seeded(sim: Path, tmp_path: Path) -> None:
    outs = []
    for k in range(2):
        out = tmp_path / f"gains{k}.toml"
        proc = run(sim, "tune", "--seed", "3", "--population", "4", "--generations", "2", "--length", "5", "--duration", "2", "--out", str(out))
        assert proc.returncode == 0, proc.stderr
        outs.append(out.read_text())
    gains = [[line for line in text.splitlines() if line.startswith(("kp", "ki", "kd"))] for text in outs]
    assert len(gains[0]) == 3 and gains[0] == gains[1]
    assert_clean_failure(run(sim, "tune", "--population", "2", "--out", str(tmp_path / "g.toml")), "--population 2")
