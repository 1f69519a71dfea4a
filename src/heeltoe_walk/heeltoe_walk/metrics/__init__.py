"""What a walk achieved, from its bag: the figures ``walk.py`` prints and the report tabulates.

Core module (no rclpy here: :func:`heeltoe_walk.bag.read_bag_any` picks the bag decoder, and
:func:`load_walk_data` accepts rclpy or ``mcap_ros2``-decoded messages alike).
Messages are read duck-typed, so any decoder's objects work.

Ground truth comes from the simulator: ``/heeltoe_sim/odom`` (base pose) and ``/joint_states``
give the feet by forward kinematics (Pinocchio on the generated URDF); the ankle wrenches say
which foot carries load.

Definitions (every threshold is a module constant):

* **Fall**: trunk tilt ``acos(R_zz) >= 15°`` or trunk (base_link) height ``<= 0.4 m`` at any odom
  sample; the fall time is the first such sample.  ``completed`` = no fall; ``recording_covers_plan`` says whether the
  recording reaches the end of the plan (``steps_completed`` counts the steps).
* **Walk start** ``t0`` [s, sim time]: ``plan_params['walk_start_time']`` if given; else the stamp
  of the controller's first ``/diagnostics`` status reporting ``WALKING``; else the shift that
  aligns the first 2 mm departure of the controller's ``/heeltoe_controller/zmp_reference`` from
  its initial value with the same departure of the planned ZMP; else the first controller ZMP
  reference; else the first odom sample.  Plan time τ (stamps of the plan topics, starting at 0)
  maps to sim time ``t0 + τ``.
* **Steps completed**: step k (k = 1..N, right foot first, eq. 3.1-3.2) ends at
  ``t_start + k t_s``; counted when that instant lies before the fall (or the end of the
  recording).  ``touchdowns`` counts the contact onsets of a foot that moved forward by more than
  a quarter step since its previous contact (ground truth, for cross-checking).
* **Contact and support polygon**: a foot is in contact when its ankle F_z > 20 N; its contact
  region is the set of its four sole corners (heel/toe edge × ±u/2) whose height is within
  3 mm of the ground z = 0 (4 corners: flat; 2: the heel or toe edge the foot rotates on).  If a
  loaded foot has no corner within 3 mm of z = 0 (a sim contact offset), the corners within 3 mm
  of its lowest corner are used.  The support polygon is the convex hull of all contact regions;
  the measured ZMP counts as inside when its distance to the polygon is <= 2 mm (the tolerance
  absorbs the contact solver's penetration and the FT sensor noise).
* **ZMP tracking**: ``/heeltoe_controller/zmp_measured`` vs ``/heeltoe_controller/zmp_reference``
  matched by stamp, RMS per axis over the walk (t0 .. t0 + plan duration, before any fall).
* **Feet rotation**: sole pitch θ (about +y, eq. (2.5)-(2.7) sign convention of REP-103:
  θ > 0 lifts the heel) from FK.  Heel strike angle = ``-θ`` at a contact onset (toe up > 0); toe-off
  angle = ``max θ`` over a contact interval that ends in a lift-off.  Planned events come from FK
  of ``/heeltoe_planner/joint_trajectory`` on the ``/heeltoe_planner/com_reference`` trunk pose,
  contact = lowest sole corner within 3 mm of the ground; the k-th actual event of a foot is
  compared with the k-th planned one.
* **Energy** ``E = Σ_k Σ_j |τ_j q̇_j| Δt_k`` [J] over the walk window (mechanical work at the
  joints, positive and negative work both cost), **peak knee torque** ``max |τ_knee|`` [N m],
  **knee angle range** ``max q_knee - min q_knee`` [deg].
* **Real-time factor**: Δ(sim time of ``/clock``) / Δ(receive wall time) over the bag.

Modules (one concept each; every public name is re-exported here, import from
``heeltoe_walk.metrics``): :mod:`.thresholds` (the constants above, :class:`MetricsError`),
:mod:`.walk_data` (bag -> :class:`WalkData`), :mod:`.foot_kinematics` (FK of the feet, sole
pitch, trunk tilt), :mod:`.support` (convex hull, signed distance, support polygon per ZMP tick),
:mod:`.sampling` (nearest samples, contact runs), :mod:`.zmp` (tracking, inside share),
:mod:`.foot_pitch` (heel strikes, toe-offs, planned vs actual), :mod:`.progress` (steps, trunk
distance and speed), :mod:`.effort` (energy, knee), :mod:`.estimation` (the controller's
estimate vs ground truth), :mod:`.timing` (RTF, tick timing), :mod:`.acceptance` (pass/fail),
:mod:`.summary` (JSON-safe values, terminal lines, table rows), :mod:`.analysis`
(:func:`analyse_walk`, :func:`compute_metrics`).
"""

from __future__ import annotations

from heeltoe_walk.metrics.acceptance import ACCEPTANCE, acceptance
from heeltoe_walk.metrics.analysis import DEFAULT_PLAN, WalkAnalysis, analyse_walk, compute_metrics
from heeltoe_walk.metrics.effort import effort
from heeltoe_walk.metrics.estimation import estimation_error
from heeltoe_walk.metrics.foot_kinematics import FootKinematics, sole_pitch, trunk_tilt
from heeltoe_walk.metrics.foot_pitch import foot_events, pitch_summary, planned_feet
from heeltoe_walk.metrics.progress import steps_completed, touchdowns, trunk_progress
from heeltoe_walk.metrics.sampling import contact_intervals, interp_rows, nearest_index
from heeltoe_walk.metrics.summary import iter_metric_rows, json_safe, summarise
from heeltoe_walk.metrics.support import SupportTicks, contact_region, convex_hull, polygon_signed_distance, support_ticks
from heeltoe_walk.metrics.thresholds import (
    CONTACT_FORCE_N,
    CONTACT_GAP_S,
    CONTACT_HEIGHT_M,
    DEPARTURE_M,
    EVENT_WINDOW_S,
    FALL_HEIGHT_M,
    FALL_TILT_DEG,
    POLYGON_TOLERANCE_M,
    MetricsError,
)
from heeltoe_walk.metrics.timing import timing
from heeltoe_walk.metrics.walk_data import (
    NEEDED_TOPICS,
    WalkData,
    drop_resends,
    last_episode,
    load_walk_data,
    read_walk_bag,
)
from heeltoe_walk.metrics.zmp import tracking_error, zmp_metrics

# the names these helpers had when metrics was one module
_intervals = contact_intervals
_nearest = nearest_index
_interp_rows = interp_rows
_clean = json_safe

__all__ = [
    "ACCEPTANCE",
    "CONTACT_FORCE_N",
    "CONTACT_GAP_S",
    "CONTACT_HEIGHT_M",
    "DEFAULT_PLAN",
    "DEPARTURE_M",
    "EVENT_WINDOW_S",
    "FALL_HEIGHT_M",
    "FALL_TILT_DEG",
    "NEEDED_TOPICS",
    "POLYGON_TOLERANCE_M",
    "FootKinematics",
    "MetricsError",
    "SupportTicks",
    "WalkAnalysis",
    "WalkData",
    "acceptance",
    "analyse_walk",
    "compute_metrics",
    "contact_intervals",
    "contact_region",
    "convex_hull",
    "drop_resends",
    "effort",
    "estimation_error",
    "foot_events",
    "interp_rows",
    "iter_metric_rows",
    "json_safe",
    "last_episode",
    "load_walk_data",
    "nearest_index",
    "pitch_summary",
    "planned_feet",
    "polygon_signed_distance",
    "read_walk_bag",
    "sole_pitch",
    "steps_completed",
    "summarise",
    "support_ticks",
    "timing",
    "touchdowns",
    "tracking_error",
    "trunk_progress",
    "trunk_tilt",
    "zmp_metrics",
]
