"""Sensor and observer configs (filled in by the estimation layer)."""


from dataclasses import dataclass

WRENCH_SOURCES = ("true", "sensed", "estimated")


@dataclass
class EstimationConfig:
    """Which wrench controllers and learners see.

    Attributes:
        wrench_source: "true" (plant's contact wrench), "sensed" (F/T sensor
            model) or "estimated" (EKF observer, arm only).
    """

    wrench_source: str = "true"

    def validate(self) -> None:
        """Raise ValueError naming the field on an impossible value."""
        if self.wrench_source not in WRENCH_SOURCES:
            raise ValueError(
                f"estimation.wrench_source must be one of {WRENCH_SOURCES}, "
                f"got {self.wrench_source!r}"
            )
