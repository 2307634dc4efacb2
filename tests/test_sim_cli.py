"""The tensiongym-sim CLI contract (issue 2), checked from outside the binary
with independent re-computations in numpy."""

from __future__ import annotations

import csv
import itertools
import json
import math
from pathlib import Path

import numpy as np

from conftest import run

# vehicle.md, design position: (x, z, radius) in loop order (counter-clockwise):
# sprocket, road wheels 6..1, idler at θ0 = 38.4° on its arm, rollers 4..1.
THETA0 = math.radians(38.4)
IDLER = (2.98 + 0.42 * math.cos(THETA0), 0.62 + 0.42 * math.sin(THETA0), 0.32)
CIRCLES = (
    [(-3.30, 0.86, 0.327)]
    + [(x, 0.33, 0.33) for x in (-2.15, -1.29, -0.43, 0.43, 1.29, 2.15)]
    + [IDLER]
    + [(x, 1.13, 0.125) for x in (2.00, 0.68, -0.68, -2.00)]
)


def hull_perimeter(points: np.ndarray) -> float:
    """Perimeter of the convex hull of 2-D points (monotone chain)."""
    pts = sorted(map(tuple, points))

    def half(seq):
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and (
                (out[-1][0] - out[-2][0]) * (p[1] - out[-2][1]) - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])
            ) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    hull = np.array(half(pts) + half(reversed(pts)))
    return float(np.linalg.norm(hull - np.roll(hull, -1, axis=0), axis=1).sum())


def test_envelope_json_matches_an_independent_hull(sim: Path) -> None:
    proc = run(sim, "envelope", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["theta0"] == THETA0
    # Every wheel is on the hull in the design position, so L is the sampled
    # convex hull's perimeter (4000 points a circle: error < 1e-5 m).
    t = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    pts = np.concatenate([np.c_[x + r * np.cos(t), z + r * np.sin(t)] for x, z, r in CIRCLES])
    assert abs(out["L_theta0"] - hull_perimeter(pts)) < 1e-4
    # vehicle.md's targets.
    assert abs(out["L_theta0"] - 15.50) < 0.005
    assert abs(out["dL_dtheta"] / -0.365 - 1) < 0.05
    assert abs(out["straight_m"] + out["wrapped_m"] - out["L_theta0"]) < 1e-9


def read_road(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open() as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_road_csv_has_the_class_d_spectrum(sim: Path, tmp_path: Path) -> None:
    out = tmp_path / "d.csv"
    proc = run(
        sim, "road", "--class", "D", "--length", "2000", "--dx", "0.05", "--seed", "7", "--coherence", "independent",
        "--csv", str(out),
    )
    assert proc.returncode == 0, proc.stderr
    header, data = read_road(out)
    assert header == ["x", "h_left", "h_right"]
    assert data.shape == (40001, 3)
    assert np.allclose(np.diff(data[:, 0]), 0.05)
    # Welch PSD with numpy's FFT: Hann, 4096-sample segments, 50 % overlap.
    m, dx = 4096, 0.05
    w = np.hanning(m + 1)[:-1]
    for h in (data[:, 1], data[:, 2]):
        assert abs(h.std() / 0.03045 - 1) < 0.05
        segs = [h[s : s + m] - h[s : s + m].mean() for s in range(0, len(h) - m + 1, m // 2)]
        psd = np.mean([2 * dx * np.abs(np.fft.rfft(w * s)) ** 2 / (w**2).sum() for s in segs], axis=0)
        n = np.fft.rfftfreq(m, dx)
        gd = 1024e-6 * (n[1:] / 0.1) ** -2
        edges = 0.02 * 2 ** (np.arange(0, 21) / 3)
        for lo, hi in itertools.pairwise(edges):
            sel = (n[1:] >= lo) & (n[1:] < min(hi, 2.0))
            if sel.any():
                ratio = psd[1:][sel].mean() / gd[sel].mean()
                assert 0.5 < ratio < 2.0, (lo, ratio)
    # Left and right are independent: their sample correlation is small.
    assert abs(np.corrcoef(data[:, 1], data[:, 2])[0, 1]) < 0.3


def test_an_isotropic_road_correlates_its_tracks_as_the_coherence_model_predicts(sim: Path, tmp_path: Path) -> None:
    # The isotropic coherence ρ(n) = z K1(z), z = 2π n B over the 2.8 m
    # gauge (env-core/src/road/coherence.rs), weighted by the class's PSD
    # G(n) ∝ n⁻² over the generator's band 0.011 … 2.83 cycle/m, gives the
    # tracks' height correlation ∫ G ρ dn / ∫ G dn, computed here with K1
    # from its integral K1(z) = ∫ exp(−z cosh t) cosh t dt.
    t = np.linspace(0.0, 12.0, 20001)
    n = np.geomspace(0.011, 2.83, 2000)
    z = 2 * np.pi * n * 2.8
    rho = np.array([zz * np.trapezoid(np.exp(-zz * np.cosh(t)) * np.cosh(t), t) for zz in z])
    expected = np.trapezoid(n**-2.0 * rho, n) / np.trapezoid(n**-2.0, n)
    out = tmp_path / "iso.csv"
    proc = run(sim, "road", "--length", "5000", "--seed", "1", "--coherence", "isotropic", "--csv", str(out))
    assert proc.returncode == 0, proc.stderr
    _, data = read_road(out)
    got = np.corrcoef(data[:, 1], data[:, 2])[0, 1]
    # A 5 km sample: seeds 1–4 gave 0.748–0.765 against 0.760.
    assert abs(got - expected) < 0.04, (got, expected)
    for h in (data[:, 1], data[:, 2]):
        assert abs(h.std() / 0.03045 - 1) < 0.1
    # The default from model version 3.
    default = tmp_path / "default.csv"
    assert run(sim, "road", "--length", "5000", "--seed", "1", "--csv", str(default)).returncode == 0
    assert default.read_bytes() == out.read_bytes()


def test_road_seeds(sim: Path, tmp_path: Path) -> None:
    paths = [tmp_path / f"{i}.csv" for i in range(3)]
    for path, seed in zip(paths, ("3", "3", "4"), strict=True):
        assert run(sim, "road", "--length", "100", "--seed", seed, "--csv", str(path)).returncode == 0
    assert paths[0].read_bytes() == paths[1].read_bytes()
    assert paths[0].read_bytes() != paths[2].read_bytes()


def test_obstacle_course_csv(sim: Path, tmp_path: Path) -> None:
    out = tmp_path / "obstacles.csv"
    assert run(sim, "road", "--profile", "obstacles", "--dx", "0.01", "--csv", str(out)).returncode == 0
    _, data = read_road(out)
    x, h = data[:, 0], data[:, 1]
    assert np.array_equal(data[:, 1], data[:, 2])
    assert np.all(h[x < 50 - 1e-9] == 0)
    assert abs(h.max() - 0.15) < 1e-12
    # Four separate bumps: count rising edges from zero.
    assert int(np.sum((h[1:] > 0) & (h[:-1] == 0))) == 4


def assert_clean_failure(proc, *needles: str) -> None:
    assert proc.returncode != 0
    assert "panicked" not in proc.stderr
    for needle in needles:
        assert needle in proc.stderr, proc.stderr


def test_bad_arguments_fail_clearly(sim: Path, tmp_path: Path) -> None:
    assert_clean_failure(run(sim, "road", "--class", "Q", "--csv", str(tmp_path / "a.csv")), "Q", "A–H")
    assert_clean_failure(run(sim, "road", "--length", "-5", "--csv", str(tmp_path / "b.csv")), "length = -5")
    assert_clean_failure(run(sim, "road", "--dx", "0", "--csv", str(tmp_path / "c.csv")), "--dx = 0")
    assert_clean_failure(run(sim, "road", "--csv", "/nonexistent-dir/x.csv"), "/nonexistent-dir/x.csv")
    assert_clean_failure(run(sim, "envelope", "--bogus"), "--bogus")
    assert not (tmp_path / "a.csv").exists()
