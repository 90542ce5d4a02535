"""Every shipped contact loop at its preset's steps: the table of BENCHMARKS.md "Shipped loops".

For each preset's shipped controller: the sampled-data loop with Drake's SAP
step between samples (what the simulation integrates; the analysis default)
and with the exact continuous plant (zoh), at the identified stiffness, and
the SAP loop over [k/10, 10 k]. Stage presets also show the admittance gains
shipped before issue 24 (0.5 kg, 80 N·s/m, 2e3 N/m, semi-implicit Euler).

    python docs/scripts/shipped_loops.py > shipped_loops.json
"""

import dataclasses
import json
import sys

from precise_insert.controllers.analysis import analyze_scenario
from precise_insert.controllers.analysis_design import SHIPPED_LOOPS, stiffness_sweep
from precise_insert.controllers.contact_stiffness import identified_stiffness
from precise_insert.scenarios import make_scenario


def old_admittance(gains):
    return dataclasses.replace(
        gains,
        mass=[0.5] * 3 + [1e-3] * 3,
        damping=[80.0] * 3 + [0.1] * 3,
        stiffness=[2e3] * 3 + [2.0] * 3,
        discretization="semi_implicit",
    )


def row(scenario, target, k, gains=None) -> dict:
    res = analyze_scenario(scenario, target, k_env=k, gains=gains)
    sweep = stiffness_sweep(scenario, target, k_nominal=k, gains=gains)
    pms = [r["phase_margin_deg"] for r in sweep["rows"] if r["phase_margin_deg"] is not None]
    gms = [r["gain_margin_db"] for r in sweep["rows"] if r["gain_margin_db"] is not None]
    return {
        "rho_sap": res.spectral_radius,
        "rho_zoh": res.extras["zoh"]["spectral_radius"],
        "pm_deg": res.margins.phase_margin_deg,
        "gm_db": res.margins.gain_margin_db,
        "meets": res.meets_margins(),
        "range_worst_pm_deg": min(pms) if pms else None,
        "range_worst_gm_db": min(gms) if gms else None,
        "range_stable": sweep["stable_everywhere"],
        "range_meets": sweep["meets_everywhere"],
    }


def main() -> None:
    out = []
    for preset, target in SHIPPED_LOOPS:
        s = make_scenario(preset)
        k = identified_stiffness(s).k_normal
        entry = {
            "preset": preset,
            "target": target,
            "k_env": k,
            "control_period": s.control_period,
            "plant_step": s.time_step,
            "shipped": row(s, target, k),
        }
        if target == "admittance":
            entry["before_issue_24"] = row(s, target, k, old_admittance(s.controller.admittance))
        out.append(entry)
        print(f"{preset} {target} done", file=sys.stderr, flush=True)
    json.dump(out, sys.stdout, indent=1)


if __name__ == "__main__":
    main()
