"""The walk aids beyond the thesis' preview control, one concept per module (lipm_walking_controller's
stabilizer).  Each aid (:class:`WalkAid`) has a frozen config and explicit state,
``prepare(config, geometry)`` for a new plan or parameter set (between ticks; its state carries
over), ``reset()`` (a new walk), and per tick an ``update`` after the preview law and/or the
offset it gives the commanded soles (``sole_z_shift``, ``turn_sole``, ``sole_target``).  The
per-plan tables they share are one value object, :class:`ContactGeometry`, computed off the tick.

- :mod:`.contact_geometry`: lowest sole edges, in-swing, CoP segments, load share, CoP targets;
- :mod:`.edge_margin`: the single-support ZMP edge margin (a per-plan shift of the law's aim);
- :mod:`.force_difference`: foot force difference control (relative foot height Δz);
- :mod:`.ankle_damping`: ankle damping control (foot pitch θ and roll φ);
- :mod:`.touchdown`: touchdown adaptation (height offset of an early landing);
- :mod:`.swing_feedback`: swing foot feedback (swing sole through the measured trunk pose).
"""

from typing import Any, Protocol

from heeltoe_controller.stabilizer.ankle_damping import ANKLE_LIMIT, AnkleDamping, AnkleDampingConfig
from heeltoe_controller.stabilizer.contact_geometry import SWING_TOLERANCE, ContactGeometry, lowest_edge
from heeltoe_controller.stabilizer.edge_margin import edge_margin
from heeltoe_controller.stabilizer.force_difference import ForceDifferenceConfig, ForceDifferenceControl
from heeltoe_controller.stabilizer.swing_feedback import SwingFeedbackConfig, SwingFootFeedback
from heeltoe_controller.stabilizer.touchdown import TOUCHDOWN_LEAK, TouchdownAdaptation, TouchdownConfig


class WalkAid(Protocol):
    """What the controller calls on every aid."""

    def prepare(self, config: Any, geometry: ContactGeometry | None) -> None: ...

    def reset(self) -> None: ...


__all__ = [
    "ANKLE_LIMIT",
    "AnkleDamping",
    "AnkleDampingConfig",
    "ContactGeometry",
    "ForceDifferenceConfig",
    "ForceDifferenceControl",
    "SWING_TOLERANCE",
    "SwingFeedbackConfig",
    "SwingFootFeedback",
    "TOUCHDOWN_LEAK",
    "TouchdownAdaptation",
    "TouchdownConfig",
    "WalkAid",
    "edge_margin",
    "lowest_edge",
]
