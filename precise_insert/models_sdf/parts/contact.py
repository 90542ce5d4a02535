"""SDF ``<drake:proximity_properties>`` text from :class:`ContactProperties`."""

from precise_insert.models_sdf.geometry import ContactProperties
from precise_insert.models_sdf.sdf_text import fmt


def _common(contact: ContactProperties) -> str:
    text = (
        f"<drake:hunt_crossley_dissipation>{fmt(contact.hunt_crossley_dissipation)}"
        "</drake:hunt_crossley_dissipation>"
        f"<drake:mu_dynamic>{fmt(contact.mu_dynamic)}</drake:mu_dynamic>"
        f"<drake:mu_static>{fmt(contact.mu_static)}</drake:mu_static>"
    )
    if contact.relaxation_time > 0:
        text += f"<drake:relaxation_time>{fmt(contact.relaxation_time)}</drake:relaxation_time>"
    return text


def compliant_properties(contact: ContactProperties) -> str:
    """Proximity properties of a compliant-hydroelastic peg geometry."""
    text = (
        "<drake:proximity_properties><drake:compliant_hydroelastic/>"
        f"<drake:hydroelastic_modulus>{fmt(contact.peg_hydroelastic_modulus)}"
        "</drake:hydroelastic_modulus>"
        f"<drake:mesh_resolution_hint>{fmt(contact.peg_resolution_hint)}"
        "</drake:mesh_resolution_hint>"
    )
    if contact.hydroelastic_margin > 0:
        text += (
            f"<drake:hydroelastic_margin>{fmt(contact.hydroelastic_margin)}"
            "</drake:hydroelastic_margin>"
        )
    return text + _common(contact) + "</drake:proximity_properties>"


def rigid_properties(contact: ContactProperties) -> str:
    """Proximity properties of a rigid-hydroelastic hole geometry.

    Friction and dissipation equal the peg's, so Drake's combination rules
    (harmonic mean of μ; the compliant side's dissipation against a rigid one)
    give exactly the configured values.
    """
    text = "<drake:proximity_properties><drake:rigid_hydroelastic/>"
    if contact.hydroelastic_margin > 0:
        text += (
            f"<drake:hydroelastic_margin>{fmt(contact.hydroelastic_margin)}"
            "</drake:hydroelastic_margin>"
        )
    return text + _common(contact) + "</drake:proximity_properties>"


def point_properties(contact: ContactProperties, stiffness: float) -> str:
    """Proximity properties of a point-contact geometry (no hydroelastic role).

    Args:
        contact: friction and dissipation (the hydroelastic fields are unused).
        stiffness: ``drake:point_contact_stiffness``, N/m. Both sides of a pair
            get it, so the pair's combined stiffness is stiffness/2.
    """
    return (
        "<drake:proximity_properties>"
        f"<drake:point_contact_stiffness>{fmt(stiffness)}</drake:point_contact_stiffness>"
        + _common(contact)
        + "</drake:proximity_properties>"
    )
