"""A part of a person near the robot: its ISO/TS 15066 body region and the contact force it may take (pure)."""

from __future__ import annotations

from dataclasses import dataclass

from avnsi_gym.scene.scenarios import BODY_REGIONS


@dataclass(frozen=True)
class BodyPart:
    """One body part of a person, carrying its ISO/TS 15066 limits.

    ``quasi_static_force_n`` is its region's permissible quasi-static force (Table A.2). A part that moves
    can withdraw from a contact, which makes the contact transient: then the permissible force is that
    value times ``transient_force_factor``.
    """

    region: str
    quasi_static_force_n: float
    moving: bool = False
    transient_force_factor: float = 2.0

    def __post_init__(self) -> None:
        if self.region not in BODY_REGIONS:
            raise ValueError(f"unknown body region {self.region!r}; available: {', '.join(BODY_REGIONS)}")

    @property
    def permissible_force_n(self) -> float:
        """The contact force this part may take [N]: transient if it moves, else quasi-static."""
        limit = self.quasi_static_force_n
        if self.moving:
            limit *= self.transient_force_factor
        return limit

    def force_ratio(self, force_n: float) -> float:
        """``force_n`` over the permissible force (1 = at the limit)."""
        return force_n / self.permissible_force_n
