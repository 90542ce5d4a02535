"""Controller configs (filled in by the controllers layer)."""


from dataclasses import dataclass


@dataclass
class ControllerConfig:
    """Which controller drives the station by default, and its gains.

    Attributes:
        kind: "default" picks the robot's natural controller (stage: position
            steps; arm: Cartesian impedance).
    """

    kind: str = "default"

    def validate(self) -> None:
        """Raise ValueError naming the field on an impossible value."""
