"""Typed analysis results: named python-control models, margins, figures, JSON.

Figures are built with ``matplotlib.figure.Figure`` directly (no pyplot, no
backend selection) and written atomically.
"""

import dataclasses
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import control as ct
import numpy as np

from precise_insert.controllers.analysis_sampled import Margins

#: Robust-design and README requirement on the sampled-data loop.
REQUIRED_PHASE_MARGIN_DEG = 45.0
REQUIRED_GAIN_MARGIN_DB = 6.0


def model_summary(sys: ct.StateSpace, *, matrices: bool = False) -> dict:
    """States/inputs/outputs of a named model (and its matrices if asked)."""
    out = {
        "name": sys.name,
        "dt": sys.dt if sys.dt not in (None, True) else None,
        "states": list(sys.state_labels),
        "inputs": list(sys.input_labels),
        "outputs": list(sys.output_labels),
    }
    if matrices:
        out.update({k: np.asarray(getattr(sys, k)).tolist() for k in ("A", "B", "C", "D")})
    return out


def damping_of_discrete(poles: np.ndarray, dt: float) -> np.ndarray:
    """Damping ratio of discrete poles via s = ln(z)/dt (1 for z = 0 or s = 0)."""
    poles = np.asarray(poles, dtype=complex)
    out = np.ones(poles.size)
    nz = np.abs(poles) > 0
    s = np.log(poles[nz]) / dt
    mag = np.abs(s)
    out[nz] = np.where(mag > 0, -s.real / np.where(mag > 0, mag, 1.0), 1.0)
    return out


@dataclass
class LoopAnalysis:
    """One analysed sampled-data loop.

    Attributes:
        controller: "impedance", "hybrid" or "admittance".
        loop: which loop was checked, in words (timing, hold, latency, force path).
        break_point: where the loop gain was taken ("command_z", "force_measured_z").
        k_env: contact stiffness used, N/m.
        k_env_source: "identified (…)" or "given".
        control_period: h, s. plant_step: δ, s.
        stable: the sampled-data closed loop is asymptotically stable (spectral radius < 1).
        spectral_radius: max |z| of the closed-loop poles.
        continuous_stable: the same loop with sampling, hold and latency removed
            (the idealisation the old analysis reported).
        margins: of the loop gain at ``break_point``.
        poles: discrete closed-loop poles (complex, |z| ascending).
        plant, controller_model, sensor, loop_gain, closed_loop: named models.
        model: description of the analysis model.
        measurement: description of the force path.
        passivity: continuous-idealisation positive-realness at the force port.
        figures: name → matplotlib Figure (not serialised; see :func:`save_figures`).
        extras: further JSON-ready figures of merit.
    """

    controller: str
    loop: str
    break_point: str
    k_env: float
    k_env_source: str
    control_period: float
    plant_step: float
    stable: bool
    spectral_radius: float
    continuous_stable: bool
    margins: Margins
    poles: np.ndarray
    plant: ct.StateSpace
    controller_model: ct.StateSpace
    sensor: ct.StateSpace | None
    loop_gain: ct.StateSpace
    closed_loop: ct.StateSpace
    model: str
    measurement: str
    passivity: dict | None = None
    figures: dict = field(default_factory=dict)
    extras: dict = field(default_factory=dict)

    def meets_margins(
        self,
        phase_margin_deg: float = REQUIRED_PHASE_MARGIN_DEG,
        gain_margin_db: float = REQUIRED_GAIN_MARGIN_DB,
    ) -> bool:
        """Stable, PM >= phase_margin_deg and GM >= gain_margin_db (None GM: infinite).

        Conservative: a loop gain with unstable poles (the loop opened at the break
        point is itself unstable) never meets the margins, since its classical
        margins do not bound the closed loop.
        """
        if not self.extras.get("loop_gain_stable", True):
            return False
        m = self.margins
        pm_ok = m.phase_margin_deg is None or m.phase_margin_deg >= phase_margin_deg
        gm_ok = m.gain_margin_db is None or m.gain_margin_db >= gain_margin_db
        return bool(self.stable and pm_ok and gm_ok)

    @property
    def models(self) -> dict[str, ct.StateSpace]:
        """The named models: plant, controller, sensor (if any), loop_gain, closed_loop."""
        out = {"plant": self.plant, "controller": self.controller_model}
        if self.sensor is not None:
            out["sensor"] = self.sensor
        out.update({"loop_gain": self.loop_gain, "closed_loop": self.closed_loop})
        return out

    def to_json(self, *, matrices: bool = False) -> dict:
        """JSON-ready dict (figures as the paths saved in ``extras['plots']``, if any)."""
        poles = np.asarray(self.poles)
        return {
            "controller": self.controller,
            "loop": self.loop,
            "break_point": self.break_point,
            "k_env": self.k_env,
            "k_env_source": self.k_env_source,
            "control_period": self.control_period,
            "plant_step": self.plant_step,
            "stable": self.stable,
            "stability_checked": "sampled-data closed loop (spectral radius < 1)",
            "spectral_radius": self.spectral_radius,
            "continuous_stable": self.continuous_stable,
            **dataclasses.asdict(self.margins),
            "meets_margins": self.meets_margins(),
            "required_margins": {
                "phase_margin_deg": REQUIRED_PHASE_MARGIN_DEG,
                "gain_margin_db": REQUIRED_GAIN_MARGIN_DB,
            },
            "poles": [[float(p.real), float(p.imag)] for p in poles],
            "min_damping_ratio": float(damping_of_discrete(poles, self.control_period).min()),
            "margins_note": (
                "classical margins of a stable loop gain"
                if self.extras.get("loop_gain_stable", True)
                else "the loop gain has unstable poles (the loop opened at the break point is "
                "unstable): its margins do not bound the closed loop; read 'stable'"
            ),
            "model": self.model,
            "measurement": self.measurement,
            "passivity": self.passivity,
            "models": {k: model_summary(v, matrices=matrices) for k, v in self.models.items()},
            **self.extras,
        }


def bode_figure(result: LoopAnalysis, title: str | None = None):
    """Bode plot of the loop gain up to Nyquist, with the margins in the title."""
    from matplotlib.figure import Figure

    h = result.control_period
    w = np.logspace(-1, math.log10(0.999 * math.pi / h), 400)
    resp = ct.frequency_response(result.loop_gain, w)
    mag = np.abs(np.squeeze(resp.complex))
    phase = np.degrees(np.unwrap(np.angle(np.squeeze(resp.complex))))
    fig = Figure(figsize=(6.4, 5.0))
    ax = fig.subplots(2, 1, sharex=True)
    ax[0].semilogx(w, 20 * np.log10(np.maximum(mag, 1e-300)))
    ax[0].axhline(0.0, color="grey", lw=0.5)
    ax[0].set_ylabel("|L|, dB")
    ax[1].semilogx(w, phase)
    ax[1].axhline(-180.0, color="grey", lw=0.5)
    ax[1].set_ylabel("∠L, deg")
    ax[1].set_xlabel("ω, rad/s (to Nyquist π/h)")
    m = result.margins
    ax[0].set_title(
        title
        or f"{result.controller}: L at {result.break_point}, k_env={result.k_env:.3g} N/m\n"
        f"PM {_fmt(m.phase_margin_deg)}°, GM {_fmt(m.gain_margin_db)} dB, "
        f"stable {result.stable}",
        fontsize=9,
    )
    fig.tight_layout()
    return fig


def _fmt(x) -> str:
    return "∞" if x is None else f"{x:.1f}"


def save_figure(fig, path) -> str:
    """Write ``fig`` as PNG atomically; returns the path."""
    from precise_insert.atomic import write_atomically

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    write_atomically(Path(path), lambda f: f.write(buf.getvalue()))
    return str(path)


def save_figures(result: LoopAnalysis, directory, prefix: str) -> list[str]:
    """Save every figure of ``result`` as ``{prefix}_{name}.png``; returns the paths."""
    out = Path(directory)
    paths = [save_figure(fig, out / f"{prefix}_{name}.png") for name, fig in result.figures.items()]
    result.extras["plots"] = paths
    return paths
