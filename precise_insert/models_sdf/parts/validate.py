"""Input checks of the part generators (ValueError/TypeError naming the field)."""

import math

from precise_insert.checks import instance as _instance
from precise_insert.checks import non_negative as _non_negative
from precise_insert.checks import number as _number
from precise_insert.checks import positive as _positive
from precise_insert.models_sdf.geometry import (
    HOLE_STYLES,
    PEG_SHAPES,
    ContactProperties,
    HoleGeometry,
    PegGeometry,
)


def check_peg(peg: PegGeometry, name: str = "geometry") -> None:
    """Raise if ``peg`` cannot be modelled."""
    _instance(name, peg, PegGeometry)
    if peg.shape not in PEG_SHAPES:
        raise ValueError(f"{name}.shape must be one of {PEG_SHAPES}, got {peg.shape!r}")
    for field in ("radius", "length", "mass"):
        _positive(f"{name}.{field}", getattr(peg, field))
    _non_negative(f"{name}.chamfer", peg.chamfer)
    if peg.chamfer >= min(peg.radius, peg.length):
        raise ValueError(
            f"{name}.chamfer {peg.chamfer!r} m must be < radius {peg.radius!r} m and < length "
            f"{peg.length!r} m"
        )
    if isinstance(peg.num_pins, bool) or not isinstance(peg.num_pins, int) or peg.num_pins < 1:
        raise ValueError(f"{name}.num_pins must be an integer >= 1, got {peg.num_pins!r}")
    if peg.num_pins > 1:
        _positive(f"{name}.pitch", peg.pitch)
        if peg.pitch <= 2.0 * peg.radius:
            raise ValueError(
                f"{name}.pitch {peg.pitch!r} m must exceed the pin diameter {2 * peg.radius!r} m"
            )
    check_pin_offsets(peg, name)


def check_pin_offsets(peg: PegGeometry, name: str = "peg") -> None:
    """Raise unless ``peg.pin_offsets`` is empty or one finite offset per pin, each < the radius."""
    offsets = peg.pin_offsets
    if not isinstance(offsets, (list, tuple)) or (offsets and len(offsets) != peg.num_pins):
        raise ValueError(f"{name}.pin_offsets must be empty or one offset (m) per pin "
                         f"({peg.num_pins}), got {offsets!r}")
    for k, value in enumerate(offsets):
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not number or not math.isfinite(value):
            raise ValueError(f"{name}.pin_offsets[{k}] must be a finite number (m), got {value!r}")
        if abs(value) >= peg.radius:
            raise ValueError(f"{name}.pin_offsets[{k}] {value!r} m must be smaller than the pin "
                             f"radius {peg.radius!r} m (a pitch error, not a misplaced pin)")


def check_contact(contact: ContactProperties) -> None:
    """Raise if ``contact`` holds an impossible value."""
    _instance("contact", contact, ContactProperties)
    _positive("contact.peg_hydroelastic_modulus", contact.peg_hydroelastic_modulus)
    _positive("contact.peg_resolution_hint", contact.peg_resolution_hint)
    for field in (
        "hunt_crossley_dissipation",
        "mu_static",
        "mu_dynamic",
        "hydroelastic_margin",
        "relaxation_time",
    ):
        _non_negative(f"contact.{field}", getattr(contact, field))
    if contact.mu_dynamic > contact.mu_static:
        raise ValueError(
            f"contact.mu_dynamic {contact.mu_dynamic!r} must be <= contact.mu_static "
            f"{contact.mu_static!r}"
        )


def check_hole(hole: HoleGeometry, peg: PegGeometry) -> None:
    """Raise if ``hole`` cannot receive ``peg``."""
    _instance("hole", hole, HoleGeometry)
    if hole.style not in HOLE_STYLES:
        raise ValueError(f"hole.style must be one of {HOLE_STYLES}, got {hole.style!r}")
    if not isinstance(hole.interference, bool):
        raise TypeError(f"hole.interference must be a bool, got {hole.interference!r}")
    if not isinstance(hole.top_face_rings, bool):
        raise TypeError(f"hole.top_face_rings must be a bool, got {hole.top_face_rings!r}")
    clearance = _number("hole.clearance", hole.clearance)
    if clearance <= 0 and not hole.interference:
        raise ValueError(
            f"hole.clearance must be > 0 unless hole.interference is True, got {hole.clearance!r} m"
        )
    if clearance <= -peg.radius:
        raise ValueError(f"hole.clearance {hole.clearance!r} m removes the whole hole")
    _positive("hole.depth", hole.depth)
    _non_negative("hole.chamfer", hole.chamfer)
    _positive("hole.outer_half_width", hole.outer_half_width)
    if (
        isinstance(hole.num_sides, bool)
        or not isinstance(hole.num_sides, int)
        or hole.num_sides < 8
    ):
        raise ValueError(f"hole.num_sides must be an integer >= 8, got {hole.num_sides!r}")
    if hole.chamfer >= hole.depth:
        raise ValueError(f"hole.chamfer {hole.chamfer!r} m must be < hole.depth {hole.depth!r} m")


def check_model(model: object, allowed: tuple[str, ...], point_stiffness: object) -> None:
    """Raise if ``model`` is not one of ``allowed`` or ``point_stiffness`` is not > 0 (N/m)."""
    if not isinstance(model, str) or model not in allowed:
        raise ValueError(f"model must be one of {allowed}, got {model!r}")
    _positive("point_stiffness", point_stiffness)
