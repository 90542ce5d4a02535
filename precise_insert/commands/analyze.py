"""``precise-insert analyze TARGET``: sampled-data controller analysis of a scenario.

Targets:

- ``impedance`` | ``hybrid`` (arm) | ``admittance`` (stage): the controller's
  sampled-data loop on the scenario's robot at its start pose, contact
  stiffness = the scenario's identified one unless ``--k-env`` is given
  (:mod:`precise_insert.controllers.analysis`);
- ``design``: robust gains over [k/10, 10 k] (``--k-env-min/--k-env-max``)
  for the scenario's force-loop controller (``--controller`` to choose);
- ``contact``: the identified contact stiffness (stored table, or
  ``--simulate``; ``--store`` merges a simulation into the table);
- ``validate``: linear predictions beside simulated step responses
  (impedance and hybrid on the arm scenario, default shaft_bearing; the
  admittance on the stage scenario, default micro_peg), table and figure.
"""

import argparse
import math

TARGETS = ("impedance", "hybrid", "admittance", "design", "contact", "validate")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the target and the analysis options."""
    parser.add_argument("target", choices=TARGETS)
    parser.add_argument(
        "--k-env", type=float, help="contact stiffness, N/m (default: the identified one)"
    )
    parser.add_argument("--k-env-min", type=float, help="design: lower stiffness (default k/10)")
    parser.add_argument("--k-env-max", type=float, help="design: upper stiffness (default 10 k)")
    parser.add_argument(
        "--controller",
        choices=("impedance", "hybrid", "admittance"),
        help="design: controller to tune (default: hybrid on an arm, admittance on the stage)",
    )
    parser.add_argument("--candidates", type=int, default=40, help="design: random draws")
    parser.add_argument(
        "--method",
        choices=("random", "nlp"),
        default="random",
        help="design: seeded random search (default) or the CasADi/IPOPT NLP with |S| <= --ms",
    )
    parser.add_argument(
        "--ms", type=float, default=1.3, help="design --method nlp: sensitivity peak bound M_s"
    )
    parser.add_argument(
        "--objective",
        choices=("distance", "performance"),
        default="distance",
        help="design --method nlp: log-distance to the shipped gains (default) or the "
        "performance figure (force-loop integral gain; impedance stiffness)",
    )
    parser.add_argument(
        "--discretization",
        choices=("zoh", "sap"),
        default="sap",
        help="plant between samples: Drake's semi-implicit SAP step, the loop the simulation "
        "closes (default), or the exact ZOH of the continuous plant (undamped contact spring)",
    )
    parser.add_argument("--simulate", action="store_true", help="contact: identify by simulation")
    parser.add_argument("--store", action="store_true", help="contact: store in the table")
    parser.add_argument("--plots", metavar="DIR", help="write PNG figures here")


def _positive(name: str, value) -> float | None:
    if value is None:
        return None
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite stiffness > 0 N/m, got {value!r}")
    return v


#: The preset analysed when a target needs the other robot than the default scenario's.
ARM_DEFAULT, STAGE_DEFAULT = "shaft_bearing", "micro_peg"


def _scenario_for_target(args: argparse.Namespace, scenario):
    """(scenario, note): without --scenario/--scenario-file, an arm target gets ARM_DEFAULT."""
    from precise_insert.cli import scenario_from_args

    user = getattr(args, "scenario", None) is not None or bool(getattr(args, "scenario_file", None))
    wants = {"impedance": "arm", "hybrid": "arm", "admittance": "stage"}.get(args.target)
    if user or wants is None or scenario.robot.kind == wants:
        return scenario, None
    name = ARM_DEFAULT if wants == "arm" else STAGE_DEFAULT
    substitute = scenario_from_args(argparse.Namespace(**{**vars(args), "scenario": name}))
    return substitute, (
        f"no --scenario given and {args.target!r} drives an {wants}: analysed {name!r} "
        f"(the {wants} presets: {', '.join(_presets_of(wants))})"
    )


def _presets_of(kind: str) -> list[str]:
    from precise_insert.scenarios import make_scenario, preset_names

    return [n for n in preset_names() if make_scenario(n).robot.kind == kind]


def run(args: argparse.Namespace, scenario) -> dict:
    """Run the analysis; returns a JSON-ready dict."""
    from precise_insert.controllers import analysis, contact_stiffness

    scenario, note = _scenario_for_target(args, scenario)
    out = _run(args, scenario, analysis, contact_stiffness)
    if note:
        out["note"] = note
    return out


def _run(args: argparse.Namespace, scenario, analysis, contact_stiffness) -> dict:

    if args.plots:
        from precise_insert.checks import output_dir

        output_dir("--plots", args.plots, create=True)
    k_env = _positive("--k-env", args.k_env)
    if args.target == "contact":
        return _contact(args, scenario, contact_stiffness)
    if args.target == "validate":
        return _validate(args, scenario)
    if k_env is None:
        ident = contact_stiffness.identified_stiffness(scenario)
        k_env, source = ident.k_normal, f"identified ({ident.method})"
    else:
        source = "given (--k-env)"
    if args.target == "design":
        return _design(args, scenario, k_env, source)
    model = analysis.scenario_analysis_model(scenario)  # shared by the result and the sweep
    result = analysis.analyze_scenario(
        scenario, args.target, k_env=k_env, model=model, discretization=args.discretization
    )
    result.k_env_source = source
    if args.plots:
        from precise_insert.controllers.analysis_result import save_figures

        save_figures(result, args.plots, f"{scenario.name}_{args.target}")
    out = result.to_json()
    out.update({"target": args.target, "scenario": scenario.name})
    from precise_insert.controllers.analysis_design import stiffness_sweep

    out["k_env_range"] = stiffness_sweep(
        scenario, args.target, k_nominal=k_env, discretization=args.discretization, model=model
    )
    return out


def _contact(args, scenario, cs) -> dict:
    ident = (
        cs.identify_contact_stiffness(scenario)
        if args.simulate or args.store
        else (cs.identified_stiffness(scenario))
    )
    if args.store:
        cs.save_table([ident])
    out = ident.to_json()
    out.update({"target": "contact", "stored": bool(args.store)})
    return out


def _design(args, scenario, k_env: float, source: str) -> dict:
    from precise_insert.controllers.analysis_design import design_robust

    lo = _positive("--k-env-min", args.k_env_min) or k_env / 10.0
    hi = _positive("--k-env-max", args.k_env_max) or k_env * 10.0
    if hi < k_env or lo > k_env:
        raise ValueError(
            f"--k-env-min/--k-env-max must contain k_env = {k_env:.4g} N/m, "
            f"got [{lo:.4g}, {hi:.4g}]"
        )
    if args.candidates < 0:
        raise ValueError(f"--candidates must be >= 0, got {args.candidates!r}")
    target = args.controller or ("admittance" if scenario.robot.kind == "stage" else "hybrid")
    factor = math.sqrt(hi / lo)
    if getattr(args, "method", "random") == "nlp":
        from precise_insert.controllers.analysis_design_nlp import design_nlp

        ms = float(args.ms)
        if not (math.isfinite(ms) and ms > 1):
            raise ValueError(f"--ms must be a finite sensitivity peak > 1, got {args.ms!r}")
        out = design_nlp(
            scenario,
            target,
            k_nominal=math.sqrt(hi * lo),
            factor=factor,
            ms=ms,
            objective=args.objective,
            starts=args.candidates,
            discretization=args.discretization,
        )
    else:
        out = design_robust(
            scenario,
            target,
            k_nominal=math.sqrt(hi * lo),
            factor=factor,
            candidates=args.candidates,
            discretization=args.discretization,
        )
    out.update({"scenario": scenario.name, "k_env": k_env, "k_env_source": source})
    out["target"] = "design"
    out["controller"] = target
    return out


def _validate(args, scenario) -> dict:
    from precise_insert.controllers import analysis_validate as V
    from precise_insert.controllers.contact_stiffness import identified_stiffness, operating_force
    from precise_insert.scenarios import make_scenario

    user = getattr(args, "scenario", None) is not None or bool(getattr(args, "scenario_file", None))
    arm = scenario if (user and scenario.robot.kind == "arm") else make_scenario("shaft_bearing")
    stage = scenario if (user and scenario.robot.kind == "stage") else make_scenario("micro_peg")
    cases = []
    if not user or scenario.robot.kind == "arm":
        k_arm = identified_stiffness(arm).k_normal
        f_arm = operating_force(arm)
        cases += [
            V.impedance_case(arm),
            V.impedance_contact_case(arm, k_env=k_arm, force=f_arm),
            V.hybrid_case(arm, k_env=k_arm),
        ]
    if not user or scenario.robot.kind == "stage":
        k_st = identified_stiffness(stage).k_normal
        cases.append(V.admittance_case(stage, k_env=k_st, force=operating_force(stage)))
    out = {"target": "validate", "cases": [c.to_json() for c in cases], "table": _table(cases)}
    if args.plots:
        from pathlib import Path

        from precise_insert.controllers.analysis_result import save_figure

        out["plots"] = [save_figure(V.validation_figure(cases), Path(args.plots) / "validate.png")]
    return out


def _table(cases) -> list[dict]:
    rows = []
    for c in cases:
        for metric in ("overshoot_pct", "rise_time", "settling_time", "steady_state_error"):
            rows.append(
                {
                    "case": f"{c.scenario}/{c.name}",
                    "metric": metric,
                    "simulated": c.metrics["simulated"].get(metric),
                    **{f"predicted_{d}": c.metrics[d].get(metric) for d in c.predicted},
                    **{f"within_20pct_{d}": c.agreement[d][metric] for d in c.predicted},
                }
            )
    return rows


def _fmt(x) -> str:
    return "-" if x is None else (f"{x:.4g}" if isinstance(x, float) else str(x))


def _format_nlp(result: dict) -> str:
    """Design by the NLP: the gains (or why none), worst margins, solver status and time."""
    rows = result["per_stiffness"]
    pm = [r["phase_margin_deg"] for r in rows if r["phase_margin_deg"] is not None]
    gm = [r["gain_margin_db"] for r in rows if r["gain_margin_db"] is not None]
    solver = result["solver"] or {}
    if result["found"]:
        head = f"found {_fmt_gains(result['gains'])}"
    elif result.get("rejected"):
        head = f"NONE found (the NLP's {_fmt_gains(result['rejected']['gains'])} fail the check)"
    else:
        head = "NONE found (no admissible start)"
    return (
        f"design {result['controller']} on {result['scenario']} by NLP (M_s <= {result['ms']:g}, "
        f"objective {result['objective']}) over k_env {result['k_env_interval'][0]:.3g}.."
        f"{result['k_env_interval'][1]:.3g} N/m: {head}; worst PM "
        f"{_fmt(min(pm)) if pm else '-'} deg, GM {_fmt(min(gm)) if gm else '-'} dB; IPOPT "
        f"{solver.get('status')} in {solver.get('iterations')} iterations, "
        f"{solver.get('wall_time_s', 0.0):.1f} s (shipped {_fmt_gains(result['shipped_gains'])}, "
        f"meets: {result['shipped_meets']})"
    )


def _fmt_gains(values: dict) -> str:
    return "{" + ", ".join(f"{k}: {v:.4g}" for k, v in values.items()) + "}"


def format_human(result: dict) -> str:
    """A few lines for the terminal (the CLI puts a substitution ``note`` first)."""
    t = result["target"]
    if t == "contact":
        return (
            f"{result['scenario']}: k_normal {result['k_normal']:.4g} N/m, k_lateral "
            f"{_fmt(result['k_lateral'])} N/m at {result['operating_force']:g} N "
            f"({result['method']})"
        )
    if t == "validate":
        lines = ["case | metric | simulated | zoh | sap | within 20 % (zoh, sap)"]
        for r in result["table"]:
            lines.append(
                f"{r['case']} | {r['metric']} | {_fmt(r['simulated'])} | "
                f"{_fmt(r.get('predicted_zoh'))} | {_fmt(r.get('predicted_sap'))} | "
                f"{r.get('within_20pct_zoh')}, {r.get('within_20pct_sap')}"
            )
        return "\n".join(lines + [f"plot: {p}" for p in result.get("plots", [])])
    if t == "design" and result.get("method") == "nlp":
        return _format_nlp(result)
    if t == "design":
        head = "found gains" if result["found"] else "NONE found in the bounds; best gains"
        return (
            f"design {result['controller']} on {result['scenario']} over k_env "
            f"{result['k_env_interval'][0]:.3g}..{result['k_env_interval'][1]:.3g} N/m "
            f"({result['requirement']}): {head} {_gains_text(result['gains'])}; shipped gains "
            f"{_gains_text(result['shipped_gains'])} "
            f"{'meet' if result['shipped_meets'] else 'do not meet'} it"
        )
    rho = result["spectral_radius"]
    verdict = "stable" if result["stable"] else "UNSTABLE"
    lines = [
        f"{result['scenario']} {t}: {verdict}: sampled-data closed loop spectral radius "
        f"{rho:.4f} ({'<' if result['stable'] else '>='} 1); continuous idealisation "
        f"{'stable' if result['continuous_stable'] else 'unstable'}",
        f"loop: {result['loop']}",
        f"margins at {result['break_point']}: PM {_margin(result['phase_margin_deg'], 'deg')}, "
        f"GM {_margin(result['gain_margin_db'], 'dB')}; meets 45 deg / 6 dB: "
        f"{'yes' if result['meets_margins'] else 'no'}"
        + ("" if result.get("loop_gain_stable", True) else f" ({result['margins_note']})"),
        f"k_env {result['k_env']:.4g} N/m, {result['k_env_source']}",
    ]
    zoh = result.get("zoh")
    if zoh:
        lines.append(
            f"same loop with the exact continuous plant (zoh, undamped contact spring): "
            f"{'stable' if zoh['stable'] else 'UNSTABLE'}, spectral radius "
            f"{zoh['spectral_radius']:.4f}"
        )
    sweep = result.get("k_env_range")
    if sweep:
        lo, hi = sweep["k_env_interval"]
        lines.append(
            f"over k_env {lo:.3g}..{hi:.3g} N/m ({len(sweep['rows'])} points): stable "
            f"everywhere {'yes' if sweep['stable_everywhere'] else 'no'}, margins met "
            f"everywhere {'yes' if sweep['meets_everywhere'] else 'no'}"
        )
    return "\n".join(lines + [f"plot: {p}" for p in result.get("plots", [])])


#: SI units of the searched gains (the z entries of vector gains).
GAIN_UNITS = {
    "force_kp": "N/N",
    "force_ki": "1/s",
    "force_damping": "N·s/m",
    "stiffness_z": "N/m",
    "damping_ratio": "",
    "mass_z": "kg",
    "damping_z": "N·s/m",
}


def _gains_text(gains: dict | None) -> str:
    if not gains:
        return "—"
    parts = [f"{k} {v:.4g} {GAIN_UNITS.get(k, '')}".rstrip() for k, v in gains.items()]
    return "{" + ", ".join(parts) + "}"


def _margin(value, unit: str) -> str:
    return "none (no crossover: infinite)" if value is None else f"{value:.4g} {unit}"
