"""Robust gain design: margins of the sampled-data loop over a contact-stiffness interval.

For the scenario's controller, find the gains closest to the shipped ones
(distance in log space) whose sampled-data loop is stable with phase margin
>= 45° and gain margin >= 6 dB at every stiffness of ``samples`` log-spaced
points of [k/factor, k·factor] (k: the identified stiffness by default).
Search: the shipped gains, ``candidates`` log-uniform draws inside
:data:`BOUNDS` (seeded generator), then a bisection along the log-line from
the shipped gains to the nearest passing draw. If no draw passes, the result
says so and gives the best one (largest worst-case margin surplus).
"""

import dataclasses
import math

import numpy as np

from precise_insert.controllers.admittance import StageAdmittanceController
from precise_insert.controllers.analysis import (
    SCENARIO_DISCRETIZATION,
    _task_force_dirs,
    _timing,
    analyze_loop,
)
from precise_insert.controllers.analysis_linearize import (
    linearize_admittance,
    linearize_arm_controller,
)
from precise_insert.controllers.analysis_loop import measurement_model
from precise_insert.controllers.analysis_model import linear_plant, scenario_analysis_model
from precise_insert.controllers.analysis_result import (
    REQUIRED_GAIN_MARGIN_DB,
    REQUIRED_PHASE_MARGIN_DEG,
)

#: Searched gains and their bounds per controller (SI units of the gains dataclasses).
BOUNDS = {
    "hybrid": {"force_kp": (0.01, 3.0), "force_ki": (0.1, 50.0), "force_damping": (10.0, 5000.0)},
    "impedance": {"stiffness_z": (20.0, 5000.0), "damping_ratio": (0.3, 3.0)},
    "admittance": {"mass_z": (0.05, 1e3), "damping_z": (5.0, 1e6), "stiffness_z": (50.0, 2e4)},
}
_BISECTIONS = 6

#: Every preset's shipped contact loop: (preset, controller) — the arm presets' force-loop
#: controller (seed 002/003's impedance, seed 004's hybrid) and the stage admittance.
SHIPPED_LOOPS = (
    ("frame_insert", "impedance"),
    ("peg_skill", "impedance"),
    ("shaft_bearing", "hybrid"),
    ("micro_peg", "admittance"),
    ("pin_header", "admittance"),
    ("triode", "admittance"),
    ("round_peg_20um", "admittance"),
)


def gains_with(target: str, gains, values: dict):
    """Copy of ``gains`` with the searched values set (z entries for vector gains)."""
    v = dict(values)
    if target == "hybrid":
        return dataclasses.replace(gains, **v)
    if target == "impedance":
        S = np.array(gains.stiffness, dtype=float)
        S[5, 5] = v.pop("stiffness_z")
        return dataclasses.replace(gains, stiffness=S.tolist(), **v)
    out = {}
    for name, field in (("mass_z", "mass"), ("damping_z", "damping"), ("stiffness_z", "stiffness")):
        arr = list(getattr(gains, field))
        arr[2] = v[name]
        out[field] = arr
    return dataclasses.replace(gains, **out)


def gains_values(target: str, gains) -> dict:
    """The searched values of ``gains``."""
    if target == "hybrid":
        return {k: float(getattr(gains, k)) for k in BOUNDS["hybrid"]}
    if target == "impedance":
        return {
            "stiffness_z": float(np.array(gains.stiffness)[5, 5]),
            "damping_ratio": float(gains.damping_ratio),
        }
    return {
        "mass_z": float(gains.mass[2]),
        "damping_z": float(gains.damping[2]),
        "stiffness_z": float(gains.stiffness[2]),
    }


def _surplus(res) -> float:
    """min(PM − 45°, 7.5·(GM − 6 dB)); −50 with an unstable loop gain, −100 − … if unstable."""
    if not res.stable:
        return -100.0 - 100.0 * (res.spectral_radius - 1.0)
    if not res.extras.get("loop_gain_stable", True):  # margins would not bound the loop
        return -50.0
    m = res.margins
    pm = math.inf if m.phase_margin_deg is None else m.phase_margin_deg - REQUIRED_PHASE_MARGIN_DEG
    gm = (
        math.inf if m.gain_margin_db is None else 7.5 * (m.gain_margin_db - REQUIRED_GAIN_MARGIN_DB)
    )
    return float(min(pm, gm, 1e3))


class _Evaluator:
    def __init__(self, scenario, target, k_values, discretization, model=None):
        self.s, self.target, self.disc = scenario, target, discretization
        self.model = model or scenario_analysis_model(scenario)
        self.h, self.timing = (
            scenario.control_period,
            _timing(scenario.control_period, scenario.time_step),
        )
        g = getattr(scenario.controller, target)
        self.preload = -float(g.force_reference) if target == "hybrid" else 0.0
        self.plants = {k: linear_plant(self.model, k_env=k, preload=self.preload) for k in k_values}
        self.meas = measurement_model(scenario.estimation, self.h)

    def rows(self, gains) -> list[dict]:
        """Per-stiffness margins of ``gains`` (empty if the gains are rejected).

        The law does not depend on k_env, so it is linearised once.
        """
        lp0 = next(iter(self.plants.values()))
        if self.target == "admittance":
            try:  # the LeafSystem's own discrete-time bound (ω·h, d·h/m)
                StageAdmittanceController(gains=gains, control_period=self.h, q0=np.zeros(6))
            except ValueError:
                return []
            lc = linearize_admittance(lp0, gains, self.h)
        else:
            try:
                lc = linearize_arm_controller(self.model, lp0, gains, self.h, preload=self.preload)
            except ValueError:  # gains violate the controller's discrete-time bound
                return []
        brk = "command_z" if self.target == "impedance" else "force_measured_z"
        out = []
        for k, lp in self.plants.items():
            res = analyze_loop(
                self.target,
                lp,
                lc,
                self.timing,
                measurement=self.meas,
                break_point=brk,
                break_dirs=_task_force_dirs(lp) if brk == "command_z" else None,
                k_env=k,
                discretization=self.disc,
            )
            out.append(
                {
                    "k_env": float(k),
                    "stable": res.stable,
                    "phase_margin_deg": res.margins.phase_margin_deg,
                    "gain_margin_db": res.margins.gain_margin_db,
                    "surplus": _surplus(res),
                }
            )
        return out


def stiffness_sweep(
    scenario,
    target: str,
    *,
    k_nominal: float,
    factor: float = 10.0,
    samples: int = 5,
    gains=None,
    discretization: str = SCENARIO_DISCRETIZATION,
    model=None,
) -> dict:
    """The shipped (or given) gains' loop at ``samples`` stiffnesses of [k/factor, k·factor].

    ``model``: a prebuilt :func:`scenario_analysis_model` of ``scenario`` (saves its build).

    Returns:
        JSON-ready dict: per-stiffness rows (k_env N/m, stable, PM deg, GM dB),
        ``stable_everywhere`` and ``meets_everywhere`` (PM >= 45°, GM >= 6 dB).
    """
    ks = np.geomspace(k_nominal / factor, k_nominal * factor, samples)
    ev = _Evaluator(scenario, target, ks, discretization, model)
    rows = ev.rows(gains if gains is not None else getattr(scenario.controller, target))
    return {
        "k_env_interval": [float(ks[0]), float(ks[-1])],
        "discretization": discretization,
        "rows": [{k: v for k, v in r.items() if k != "surplus"} for r in rows],
        "stable_everywhere": bool(rows) and all(r["stable"] for r in rows),
        "meets_everywhere": bool(rows) and _worst(rows) >= 0,
    }


def _worst(rows) -> float:
    return min(r["surplus"] for r in rows) if rows else -math.inf


def design_robust(
    scenario,
    target: str,
    *,
    k_nominal: float,
    factor: float = 10.0,
    samples: int = 5,
    candidates: int = 40,
    seed: int = 0,
    discretization: str = SCENARIO_DISCRETIZATION,
    bounds: dict | None = None,
) -> dict:
    """Robust gains for ``target`` over [k_nominal/factor, k_nominal·factor]; see the module.

    Returns:
        JSON-ready dict: found, gains (the searched values), shipped, per-stiffness
        rows of the result and of the shipped gains, search settings.
    """
    if target not in BOUNDS:
        raise ValueError(f"target must be one of {tuple(BOUNDS)}, got {target!r}")
    if not (math.isfinite(k_nominal) and k_nominal > 0):
        raise ValueError(f"k_nominal must be a finite stiffness > 0 N/m, got {k_nominal!r}")
    if not (math.isfinite(factor) and factor >= 1):
        raise ValueError(f"factor must be >= 1, got {factor!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ValueError(f"samples must be an integer >= 1, got {samples!r}")
    ks = np.geomspace(k_nominal / factor, k_nominal * factor, samples)
    ev = _Evaluator(scenario, target, ks, discretization)
    base = getattr(scenario.controller, target)
    v0 = gains_values(target, base)
    bounds = BOUNDS[target] if bounds is None else bounds
    if set(bounds) != set(BOUNDS[target]):
        raise ValueError(f"bounds must name {sorted(BOUNDS[target])}, got {sorted(bounds)!r}")
    rng = np.random.default_rng(seed)
    shipped_rows = ev.rows(base)
    tried = [(v0, shipped_rows)]
    for _ in range(candidates):
        v = {
            n: float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
            for n, (lo, hi) in bounds.items()
        }
        tried.append((v, ev.rows(gains_with(target, base, v))))

    def dist(v):
        return math.sqrt(sum(math.log(v[n] / v0[n]) ** 2 for n in v0 if v0[n] > 0))

    passing = [(dist(v), v, r) for v, r in tried if r and _worst(r) >= 0]
    if passing:
        _, best, rows = min(passing, key=lambda x: x[0])
        lo_t, hi_t = 0.0, 1.0
        for _ in range(_BISECTIONS):  # shrink toward the shipped gains along the log-line
            t = 0.5 * (lo_t + hi_t)
            v = {n: v0[n] ** (1 - t) * best[n] ** t if v0[n] > 0 else best[n] for n in v0}
            r = ev.rows(gains_with(target, base, v))
            if r and _worst(r) >= 0:
                hi_t, best, rows = t, v, r
            else:
                lo_t = t
        found = True
    else:
        best, rows = max(tried, key=lambda x: _worst(x[1]))
        found = False
    return {
        "target": target,
        "found": found,
        "requirement": (
            f"sampled-data loop stable, PM >= {REQUIRED_PHASE_MARGIN_DEG:g} deg and GM >= "
            f"{REQUIRED_GAIN_MARGIN_DB:g} dB at every k_env of the interval"
        ),
        "k_env_interval": [float(ks[0]), float(ks[-1])],
        "k_env_samples": ks.tolist(),
        "gains": best,
        "shipped_gains": v0,
        "shipped_meets": bool(shipped_rows and _worst(shipped_rows) >= 0),
        "per_stiffness": rows,
        "shipped_per_stiffness": shipped_rows,
        "bounds": {n: list(b) for n, b in bounds.items()},
        "candidates": candidates,
        "seed": seed,
        "discretization": discretization,
    }
