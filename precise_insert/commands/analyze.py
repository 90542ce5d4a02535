"""``precise-insert analyze impedance|hybrid|design``: controller analysis.

Analyses the arm controllers of the scenario's ``controller`` config (the
shipped 7-DOF arm model, whatever the scenario's robot) on the linear analysis
model of :mod:`precise_insert.controllers.analysis`.
"""

import argparse
import math


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the target and the analysis options."""
    parser.add_argument("target", choices=("impedance", "hybrid", "design"))
    parser.add_argument(
        "--k-env", type=float, default=1e4, help="environment spring stiffness, N/m (default 1e4)"
    )
    parser.add_argument(
        "--k-env-max",
        type=float,
        default=1e5,
        help="upper environment stiffness for design, N/m (default 1e5)",
    )
    parser.add_argument("--plots", metavar="DIR", help="write Bode and step PNGs here")


def run(args: argparse.Namespace, scenario) -> dict:
    """Run the analysis; returns a JSON-ready dict."""
    from precise_insert.controllers import analysis

    if args.plots:
        from precise_insert.checks import output_dir

        output_dir("--plots", args.plots)
    k_env = float(args.k_env)
    if not (math.isfinite(k_env) and k_env > 0):
        raise ValueError(f"--k-env must be a finite stiffness > 0 N/m, got {args.k_env!r}")
    h = scenario.control_period
    model = analysis.arm_analysis_model()
    if args.target == "design":
        k_max = float(args.k_env_max)
        if not (math.isfinite(k_max) and k_max >= k_env):
            raise ValueError(f"--k-env-max must be >= --k-env, got {args.k_env_max!r}")
        hyb = analysis.analyze_hybrid(
            model, scenario.controller.hybrid, k_env=k_env, control_period=h
        )
        design = analysis.design_gains(
            m_z=hyb["task_mass_z"], k_env_range=(k_env, k_max), control_period=h
        )
        worst = design["predicted"]["worst"]
        result = {
            "target": "design",
            "model": analysis.MODEL_NOTE + "; 1-DOF reduction along z",
            "task_mass_z": hyb["task_mass_z"],
            "k_env_range": [k_env, k_max],
            "gains": design["gains"],
            "predicted_overshoot": worst["overshoot"],
            "predicted_settling_time": worst["settling_time"],
            "predicted_peak_force": worst["peak_force"],
            "stable": worst["stable"],
            "per_environment": design["predicted"]["per_environment"],
            "solver": design["solver"],
            "poles": [],
            "gain_margin_db": None,
            "phase_margin_deg": None,
            "passive": None,
        }
        return result
    if args.target == "impedance":
        result = analysis.analyze_impedance(
            model, scenario.controller.impedance, k_env=k_env, control_period=h
        )
    else:
        result = analysis.analyze_hybrid(
            model, scenario.controller.hybrid, k_env=k_env, control_period=h
        )
    if args.plots:
        result["plots"] = analysis.save_plots(result, args.plots, args.target)
    result["target"] = args.target
    result["control_period"] = h
    return {k: v for k, v in result.items() if not k.startswith("_")}


def format_human(result: dict) -> str:
    """A few lines for the terminal."""
    lines = [f"analysis: {result['target']}  ({result['model']})"]
    if result["target"] == "design":
        lines.append(f"gains: {result['gains']}")
        lines.append(
            f"predicted: overshoot {result['predicted_overshoot']:.3f}, settling "
            f"{result['predicted_settling_time']:.3f} s, peak force "
            f"{result['predicted_peak_force']:.2f} N, stable {result['stable']}"
        )
        return "\n".join(lines)
    gm, pm = result.get("gain_margin_db"), result.get("phase_margin_deg")
    lines.append(f"stable: {result['stable']}  min damping ratio {result['min_damping_ratio']:.3f}")
    if gm is not None or pm is not None:
        lines.append(f"force loop: gain margin {gm} dB, phase margin {pm} deg")
    lines.append(f"passive: {result['passive']} (worst at {result['worst_frequency']:.3g} rad/s)")
    d = result["discrete"]
    lines.append(
        f"discrete check at h={result['control_period']} s: ok {d['ok']}, "
        f"max ω·h {d['omega_h_max']:.3g}"
    )
    for path in result.get("plots", []):
        lines.append(f"plot: {path}")
    return "\n".join(lines)
