"""Gain design side by side: CasADi NLP (IPOPT, |S| <= M_s) vs the seeded random search.

For every shipped loop (impedance on frame_insert and peg_skill, hybrid on
shaft_bearing, admittance on micro_peg, pin_header, triode, round_peg_20um),
both designs over [k/10, 10 k] (k: the identified stiffness, 5 samples) with
Drake's semi-implicit plant step (``discretization="sap"``). Prints one JSON
object: per loop and method, found, worst PM/GM over the stiffnesses (the
exact sampled-data check), the performance figure of
:data:`~precise_insert.controllers.analysis_design_nlp.PERFORMANCE`, and the
wall time.

    python docs/scripts/design_nlp_vs_random.py [--objective distance|performance]
"""

import argparse
import json
import time

from precise_insert.controllers.analysis_design import SHIPPED_LOOPS, design_robust
from precise_insert.controllers.analysis_design_nlp import PERFORMANCE, design_nlp
from precise_insert.controllers.contact_stiffness import identified_stiffness
from precise_insert.scenarios import make_scenario


def _summary(out: dict, target: str, wall: float) -> dict:
    rows = out["per_stiffness"]
    pm = [r["phase_margin_deg"] for r in rows if r["phase_margin_deg"] is not None]
    gm = [r["gain_margin_db"] for r in rows if r["gain_margin_db"] is not None]
    name, sign, _ = PERFORMANCE[target]
    gains = out["gains"]
    perf = None if not gains else (gains[name] if sign > 0 else 1.0 / gains[name])
    return {
        "found": bool(out["found"]),
        "gains": gains,
        "worst_pm_deg": min(pm) if pm else None,
        "worst_gm_db": min(gm) if gm else None,
        "all_stable": bool(rows) and all(r["stable"] for r in rows),
        "performance": perf,
        "wall_time_s": wall,
        **({"solver": out["solver"]} if "solver" in out else {}),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--objective", default="distance", choices=("distance", "performance"))
    p.add_argument("--only", help="comma-separated scenario names")
    args = p.parse_args()
    only = set(args.only.split(",")) if args.only else None
    results = []
    for scenario_name, target in SHIPPED_LOOPS:
        if only and scenario_name not in only:
            continue
        s = make_scenario(scenario_name)
        k = identified_stiffness(s).k_normal
        row = {"scenario": scenario_name, "controller": target, "k_env": k}
        t = time.perf_counter()
        r = design_robust(s, target, k_nominal=k, discretization="sap")
        row["random"] = _summary(r, target, time.perf_counter() - t)
        t = time.perf_counter()
        n = design_nlp(s, target, k_nominal=k, discretization="sap", objective=args.objective)
        row["nlp"] = _summary(n, target, time.perf_counter() - t)
        row["shipped_meets"] = bool(r["shipped_meets"])
        results.append(row)
    print(
        json.dumps(
            {
                "discretization": "sap",
                "factor": 10,
                "samples": 5,
                "ms": 1.3,
                "objective": args.objective,
                "performance": {t: d for t, (_, _, d) in PERFORMANCE.items()},
                "loops": results,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
