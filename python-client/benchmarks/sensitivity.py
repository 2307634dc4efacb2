"""How much the bench's metrics move when one parameter is halved or doubled.

Each variant scales one vehicle parameter of ``tensiongym-sim params`` (the
resolved reference vehicle, or ``--params``), runs ``tensiongym-sim bench``
on it (same controllers, scenarios and seeds as the nominal run), and
compares the headline of ``tensiongym report`` with the nominal one:

- per metric, the largest relative change over (controller, scenario);
- per (scenario, metric), whether the controllers' ranking is the nominal
  one, and in how many variants it holds.

Two kinds of variant: **numerical** parameters (penalty stiffness where a
contact is meant to be rigid, friction regularisation, the contact-candidate
refresh, the step) should move nothing by more than the tolerance (5 %);
**physical** ones (uncertain properties of the vehicle) give the
sensitivity table. Writes ``sensitivity.json`` and ``sensitivity.md`` to
``--out`` (and each variant's bench beside them).

    .venv/bin/python python-client/benchmarks/sensitivity.py --out /tmp/sens

Metrics whose nominal value is below ``FLOOR`` (a wheel-off time of a few
samples, say) are compared in absolute terms against the floor instead of
relatively, and marked so.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

from tensiongym.cli.report import COLUMNS, headline, read_rows

REPO = Path(__file__).resolve().parents[2]
SIM = REPO / "target" / "release" / "tensiongym-sim"

# (name, kind, dotted parameter path, factor). Factors of integer
# parameters are rounded. "a|b": the first of these paths that exists (the
# orifice valve keeps its own leakage).
VARIANTS: tuple[tuple[str, str, str, float], ...] = (
    ("step ×½", "numerical", "integration.step", 0.5),
    ("candidate refresh ×½", "numerical", "integration.candidate_refresh", 0.5),
    ("candidate refresh ×2", "numerical", "integration.candidate_refresh", 2.0),
    ("friction regularisation ×½", "numerical", "contact.friction_regularisation", 0.5),
    ("friction regularisation ×2", "numerical", "contact.friction_regularisation", 2.0),
    ("friction slope cap ×½", "numerical", "contact.friction_max_slope", 0.5),
    ("friction slope cap ×2", "numerical", "contact.friction_max_slope", 2.0),
    ("friction stiffness ×½ (elastic)", "numerical", "contact.friction_stiffness", 0.5),
    ("friction stiffness ×2 (elastic)", "numerical", "contact.friction_stiffness", 2.0),
    ("tooth stiffness ×½", "numerical", "contact.tooth_stiffness", 0.5),
    ("tooth stiffness ×2", "numerical", "contact.tooth_stiffness", 2.0),
    ("bushing stiffness ×½", "physical", "track.bushing_stiffness", 0.5),
    ("bushing stiffness ×2", "physical", "track.bushing_stiffness", 2.0),
    ("cylinder leakage Ctc ×½", "physical", "hydraulics.model.orifice.leakage_coeff|hydraulics.leakage_coeff", 0.5),
    ("cylinder leakage Ctc ×2", "physical", "hydraulics.model.orifice.leakage_coeff|hydraulics.leakage_coeff", 2.0),
    ("sprocket inertia ×½", "physical", "drive.sprocket_inertia", 0.5),
    ("sprocket inertia ×2", "physical", "drive.sprocket_inertia", 2.0),
    # The arcs' backlash is twice root − pin radius (0.364 mm of radial
    # play): these factors on the 15.364 mm root halve it and quadruple it.
    ("tooth backlash ×½", "physical", "contact.tooth_arcs.root_radius", (0.015 + 0.5 * 0.000364) / 0.015364),
    ("tooth backlash ×4", "physical", "contact.tooth_arcs.root_radius", (0.015 + 4.0 * 0.000364) / 0.015364),
    ("rubber modulus ×½ (tyres and pads)", "physical", "contact.rubber.modulus", 0.5),
    ("rubber modulus ×2 (tyres and pads)", "physical", "contact.rubber.modulus", 2.0),
    ("powerpack inertia ×½", "physical", "drive.final_drive.engine_inertia", 0.5),
    ("powerpack inertia ×2", "physical", "drive.final_drive.engine_inertia", 2.0),
)

# Headline columns compared, and the ones where lower is better (all).
METRICS = ("L_rms_mm", "L_p99_mm", "span_p99_kN", "span_peak_kN", "wheel_off_s", "ride_wk_m_s2", "ride_vdv")
# Below these nominal values a metric is compared as |change| / floor.
FLOOR = {"wheel_off_s": 0.05, "L_rms_mm": 0.1, "L_p99_mm": 0.1}
TOLERANCE = 0.05


class SimFailed(Exception):
    """A tensiongym-sim run that failed: its last line of stderr."""


def sim(*args: str, sim_path: Path) -> str:
    done = subprocess.run([str(sim_path), *args], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines() or [f"exit code {done.returncode}"]
        raise SimFailed(lines[-1])
    return done.stdout


def toml(tree: dict[str, Any], prefix: str = "") -> str:
    """``tree`` as TOML: scalars and lists of numbers, tables for dicts."""
    lines, tables = [], []
    for key, value in tree.items():
        if isinstance(value, dict):
            tables.append(toml(value, f"{prefix}{key}."))
        elif value is not None:
            lines.append(f"{key} = {json.dumps(value)}")
    head = [f"[{prefix[:-1]}]"] if prefix and lines else []
    return "\n".join([*head, *lines, *tables]) + "\n"


def scaled(params: dict[str, Any], path: str, factor: float) -> tuple[dict[str, Any], Any]:
    """A copy of ``params`` with the parameter at ``path`` scaled."""
    tree = json.loads(json.dumps(params))
    for alternative in path.split("|"):
        node = tree
        *parents, leaf = alternative.split(".")
        for p in parents:
            node = node.get(p) if isinstance(node, dict) else None
        if isinstance(node, dict) and leaf in node:
            break
    else:
        sys.exit(f"no parameter {path} in tensiongym-sim params")
    value = node[leaf]
    node[leaf] = max(1, round(value * factor)) if isinstance(value, int) else value * factor
    return tree, node[leaf]


def bench(params: dict[str, Any], out: Path, args: argparse.Namespace) -> dict[tuple[str, str], dict[str, float]]:
    out.mkdir(parents=True, exist_ok=True)
    (out / "params.toml").write_text(toml(params))
    sim("bench", "--controllers", args.controllers, "--scenarios", args.scenarios, "--seeds", args.seeds,
        "--length", str(args.length), "--threads", str(args.threads), "--no-robustness", "--no-series",
        "--params", str(out / "params.toml"), "--out", str(out), sim_path=args.sim)
    return {(e["controller"], e["scenario"]): e for e in headline(read_rows(out))}


def ranking(table: dict[tuple[str, str], dict[str, float]], scenario: str, metric: str) -> list[str]:
    """Controllers best first on ``metric`` in ``scenario`` (ties by name)."""
    rows = [(v[metric], c) for (c, s), v in table.items() if s == scenario]
    return [c for _, c in sorted(rows)]


def change(nominal: float, value: float, metric: str) -> float:
    floor = FLOOR.get(metric, 0.0)
    return abs(value - nominal) / max(abs(nominal), floor) if floor or nominal else abs(value - nominal)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--params", type=Path, help="base vehicle parameters (TOML); the reference vehicle if omitted")
    ap.add_argument("--controllers", default="envelope-pid,locked,huh")
    ap.add_argument("--scenarios", default="obstacles-var,d10,d20,d30,d40")
    ap.add_argument("--seeds", default="1..3")
    ap.add_argument("--length", type=float, default=200.0)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--variants", help="comma-separated variant names (default: all)")
    ap.add_argument("--sim", type=Path, default=SIM)
    args = ap.parse_args()
    known = {name for name, *_ in VARIANTS}
    chosen = set(args.variants.split(",")) if args.variants else known
    if unknown := chosen - known:
        sys.exit(f"--variants: unknown {sorted(unknown)}; known: {sorted(known)}")
    try:
        base = json.loads(sim("params", *(["--params", str(args.params)] if args.params else []), sim_path=args.sim))
        nominal = bench(base, args.out / "nominal", args)
    except SimFailed as e:
        sys.exit(f"the nominal run failed: {e}")
    scenarios = sorted({s for _, s in nominal})
    results = []
    for k, (name, kind, path, factor) in enumerate(VARIANTS):
        if name not in chosen:
            continue
        params, value = scaled(base, path, factor)
        try:
            table = bench(params, args.out / f"variant{k:02}", args)
        except SimFailed as e:
            # A variant the model cannot run (e.g. a mode the step no longer
            # resolves) is a finding, reported as such.
            results.append({"name": name, "kind": kind, "parameter": path, "value": value, "failed": str(e)})
            print(f"{name:32} failed: {e}", flush=True)
            continue
        worst = {m: max(change(nominal[key][m], table[key][m], m) for key in nominal) for m in METRICS}
        holds = {f"{s}/{m}": ranking(table, s, m) == ranking(nominal, s, m) for s in scenarios for m in METRICS}
        results.append({"name": name, "kind": kind, "parameter": path, "value": value,
                        "worst_change": worst, "ranking_holds": holds})
        print(f"{name:32} " + " ".join(f"{m} {100 * w:5.1f}%" for m, w in worst.items()), flush=True)
    (args.out / "sensitivity.json").write_text(json.dumps(
        {"nominal": [dict(v) for v in nominal.values()], "variants": results}, indent=1, default=float))
    headers = {n: h for n, h, _ in COLUMNS}
    md = ["| variant | kind | " + " | ".join(headers[m] for m in METRICS) + " | rankings held |",
          "|---|---|" + "---|" * (len(METRICS) + 1)]
    ran = [r for r in results if "failed" not in r]
    for r in results:
        if "failed" in r:
            md.append(f"| {r['name']} | {r['kind']} | failed: {r['failed']} |" + " |" * len(METRICS))
            continue
        held = sum(r["ranking_holds"].values())
        cells = [f"{100 * r['worst_change'][m]:.1f} %" + (" ✗" if r["kind"] == "numerical"
                 and r["worst_change"][m] > TOLERANCE else "") for m in METRICS]
        md.append(f"| {r['name']} | {r['kind']} | " + " | ".join(cells) + f" | {held}/{len(r['ranking_holds'])} |")
    holds_all = {key: sum(r["ranking_holds"][key] for r in ran) for key in ran[0]["ranking_holds"]} if ran else {}
    md += ["", "Rankings (nominal, best first) and the variants in which each holds:", ""]
    md += [f"- {key}: {' < '.join(ranking(nominal, *key.split('/')))}, {n}/{len(ran)}"
           for key, n in holds_all.items() if not any(math.isnan(nominal[(c, key.split('/')[0])][key.split('/')[1]])
                                                       for c, s in nominal if s == key.split('/')[0])]
    (args.out / "sensitivity.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
