"""Plain data describing the parts and their contact properties.

These dataclasses are the contract between the scenario layer (which nests and
validates them) and the SDF generators in this package (which turn them into
files). They hold data only: no Drake imports, no validation side effects.
All lengths are in metres, masses in kilograms, moduli in pascals.
"""

from dataclasses import dataclass, field

PEG_SHAPES = ("round", "square")
CONTACT_MODELS = ("primitive", "convex", "point")
# Drake MultibodyPlantConfig.discrete_contact_approximation values we support.
CONTACT_APPROXIMATIONS = ("sap", "lagged", "similar")
HOLE_STYLES = ("plate", "pcb", "bearing", "frame")


@dataclass
class PegGeometry:
    """The inserted part (peg, pin header, shaft or object).

    Attributes:
        shape: cross-section, "round" (radius is the radius) or "square"
            (radius is the half side).
        radius: peg radius or half side, m. For a pin header: one pin.
        length: peg length along its axis, m (for a pin header: pin length).
        chamfer: 45° chamfer leg at the tip edge, m (0 = sharp edge).
        mass: total mass of the part, kg.
        num_pins: number of pins; >1 makes a pin header (pins on a row along x).
        pitch: centre distance between neighbouring pins, m (only num_pins > 1).
        pin_offsets: the pitch errors: x offset of each pin from its place on
            the nominal pitch, m, one per pin (empty: none). The holes stay on
            the nominal pitch, so an offset eats into that pin's clearance on
            one side. Pins are rigid: a header pin of Ø0.88 mm and 3 mm free
            length bends at ≈ 3.6e5 N/m at its tip (3EI/L³, brass), so 30 mN
            of interference is 0.08 µm of bending: offsets beyond the
            clearance jam, as they would at the paper's force limit.
    """

    shape: str = "round"
    radius: float = 0.5e-3
    length: float = 10e-3
    chamfer: float = 50e-6
    mass: float = 0.01
    num_pins: int = 1
    pitch: float = 0.0
    pin_offsets: list[float] = field(default_factory=list)


@dataclass
class HoleGeometry:
    """The receiving part: a plate, PCB, bearing or frame with hole(s).

    Attributes:
        style: "plate" | "pcb" | "bearing" | "frame" (visual style and the
            outer body shape; the hole geometry follows the peg's shape).
        clearance: radial clearance between peg and hole wall, m. Must be
            > 0 unless ``interference`` is True.
        depth: hole depth (plate thickness), m.
        chamfer: 45° chamfer leg at the hole entry edge, m (0 = sharp).
        outer_half_width: half width of the plate/body around the hole, m.
        num_sides: facets of a round hole's wall (polygon inscribed radius =
            hole radius, so the facets never narrow the hole).
        interference: permit clearance <= 0 (press fit), only when asked.
        top_face_rings: split the top face of a single-mesh hole (the n-gon
            ring between the chamfer and the outer edge) into rings of
            near-equilateral triangles instead of 2n slivers that run from the
            bore to the outer edge. Same surface, finer triangulation, so
            fewer far triangles are contact candidates of a peg resting on a
            wide plate: Skill-v0 (peg_skill, 0.1 m plate) ran 1.10× more slide
            executions per CPU second, same skill outcomes, end poses within
            ~20 µm (``BENCHMARKS_speed2_draft.md``). Off by default: the
            contact polygons differ, so trajectories are not bitwise equal.
            No effect on pin rows (convex pieces).
    """

    style: str = "plate"
    clearance: float = 10e-6
    depth: float = 5e-3
    chamfer: float = 50e-6
    outer_half_width: float = 5e-3
    num_sides: int = 64
    interference: bool = False
    top_face_rings: bool = False


@dataclass
class ContactProperties:
    """Hydroelastic and friction properties of the peg–hole pair.

    The peg is compliant hydroelastic; the hole part is rigid hydroelastic.

    Attributes:
        peg_hydroelastic_modulus: Pa. Penetration grows as load/(modulus·size);
            1e7–1e9 Pa keeps SAP well conditioned.
        hunt_crossley_dissipation: s/m.
        mu_static: static Coulomb friction coefficient.
        mu_dynamic: dynamic Coulomb friction coefficient (<= mu_static).
        peg_resolution_hint: edge length of the peg's pressure-field mesh, m.
            Its facet error is r(1 − cos(π/n)), n = ⌈2πr/h⌉.
        hydroelastic_margin: contact margin, m (Drake's ``margin``).
        relaxation_time: SAP linear-dissipation relaxation time, s.
        model: "primitive" (compliant hydroelastic cylinder/box + a thin
            compliant chamfer piece; the default and the most faithful),
            "convex" (one compliant convex piece per pin, ~1.8× faster,
            softer tip) or "point" (rigid exact primitives with point contact
            against convex wall pieces, ~6× faster, for speed studies only:
            flat-on-flat contact sinks). See BENCHMARKS.md.
        approximation: Drake's discrete contact approximation, one of
            ``CONTACT_APPROXIMATIONS``. "sap" damps contact with the linear
            Kelvin–Voigt model (``relaxation_time``; ``hunt_crossley_dissipation``
            is ignored); "lagged" and "similar" are SAP's Hunt–Crossley variants
            (``hunt_crossley_dissipation`` damps, ``relaxation_time`` is ignored).
    """

    peg_hydroelastic_modulus: float = 5e8
    hunt_crossley_dissipation: float = 5.0
    mu_static: float = 0.3
    mu_dynamic: float = 0.3
    peg_resolution_hint: float = 0.5e-3
    hydroelastic_margin: float = 0.0
    relaxation_time: float = 0.0
    model: str = "primitive"
    approximation: str = "sap"
