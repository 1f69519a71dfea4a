"""The thresholds every walk metric uses (one place; the definitions: :mod:`heeltoe_walk.metrics`)."""

from __future__ import annotations

FALL_TILT_DEG = 15.0  # trunk tilt that counts as a fall [deg]
FALL_HEIGHT_M = 0.4  # trunk height at or below which the robot has fallen [m]
CONTACT_FORCE_N = 20.0  # F_z above which a foot is in contact [N] (= controller's threshold)
CONTACT_HEIGHT_M = 0.003  # sole corner height that counts as touching [m]
POLYGON_TOLERANCE_M = 0.002  # ZMP distance to the support polygon still counted inside [m]
DEPARTURE_M = 0.002  # ZMP departure that marks the walk start when aligning [m]
CONTACT_GAP_S = 0.05  # contact gaps / intervals shorter than this are chatter [s]
EVENT_WINDOW_S = 0.15  # an actual heel-strike / toe-off this close to the planned one matches it [s]


class MetricsError(ValueError):
    """The bag lacks what a metric needs (names the topic)."""
