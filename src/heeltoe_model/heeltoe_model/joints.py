"""The robot's joint and link-frame names, in the order every joint vector uses.

The 12 joints are the left leg then the right leg, each from the trunk down (hip yaw, hip roll,
hip pitch, knee, ankle pitch, ankle roll); :mod:`heeltoe_model.robot` writes the URDF with these
names and the contract (:mod:`heeltoe_msgs_py.contract`) publishes them on ``/joint_states``.
"""

from __future__ import annotations

from typing import Final

SIDES: Final = ("l_", "r_")
LEG_JOINTS: Final = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
JOINT_NAMES: Final[tuple[str, ...]] = tuple(s + j for s in SIDES for j in LEG_JOINTS)
"""The 12 joints, left leg then right leg, each from the trunk down."""
LEFT_JOINT_SLICE: Final = slice(0, 6)
RIGHT_JOINT_SLICE: Final = slice(6, 12)
LEG_FRAMES: Final = ("hip", "knee", "ankle", "sole", "toe", "heel")
"""The link frames of each leg (``<side><frame>``, e.g. ``l_sole``)."""
