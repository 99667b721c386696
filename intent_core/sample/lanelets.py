"""The sample locations' lanelet2 maps, drawn from the same road geometry the traffic drives on.

Per arm: an inbound and an outbound lanelet sharing the dashed centre line (kerbs outside), a
zebra crossing; per route through the junction, a lanelet with virtual bounds along the route's
arc (at a roundabout onto the ring, round it and off). One unknown tag (``intent:arm``) rides along on every road lanelet, so readers can show that
unknown tags survive.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from intent_core.maps.lanelet_writer import LaneletDraft, LineDraft
from intent_core.sample.geometry import Location, junction_route, unit

MAP_OVERRUN_M: Final[float] = 3.0
"""The arm lanelets reach this far past the view's edge, as a real map reaches past the video's."""
MAP_SAMPLE_SPACING_M: Final[float] = 2.0
CROSSWALK_HALF_WIDTH_M: Final[float] = 2.0
ARC_POINT_STEP: Final[int] = 4
"""Every 4th point of a route's arc (about 1.6 m apart), as densely as real maps draw curves."""
ROAD_TAGS: Final[dict[str, str]] = {"subtype": "road", "location": "urban", "one_way": "yes"}


def _along(location: Location, arm_angle_deg: float, distances_m: np.ndarray, lateral_m: float) -> np.ndarray:
    """Points at ``distances_m`` (N,) from the centre along an arm, ``lateral_m`` to its left -> (N, 2)."""
    direction = unit(arm_angle_deg)
    normal = np.array([-direction[1], direction[0]])
    return np.asarray(location.center + distances_m[:, None] * direction + lateral_m * normal)


def location_lanelets(location: Location) -> tuple[list[LineDraft], list[LaneletDraft]]:
    """The lines and lanelets of a sample location's map, in dataset metres."""
    lines: list[LineDraft] = []
    lanelets: list[LaneletDraft] = []
    width = location.lane_width_m
    radius = location.junction_radius_m
    for arm in location.arms:
        far = location.arm_length_m(arm) + MAP_OVERRUN_M
        count = max(2, int(np.ceil((far - radius) / MAP_SAMPLE_SPACING_M)) + 1)
        outward = np.linspace(radius, far, count)
        inward = outward[::-1]
        lines += [
            LineDraft(f"{arm.name}_centre", _along(location, arm.angle_deg, inward, 0.0), {"type": "line_thin", "subtype": "dashed"}),
            LineDraft(f"{arm.name}_in_kerb", _along(location, arm.angle_deg, inward, width), {"type": "curbstone", "subtype": "high"}),
            LineDraft(f"{arm.name}_out_kerb", _along(location, arm.angle_deg, outward, -width), {"type": "curbstone", "subtype": "high"}),
        ]
        arm_tags = {**ROAD_TAGS, "intent:arm": arm.name}
        lanelets += [
            LaneletDraft(f"{arm.name}_centre", f"{arm.name}_in_kerb", arm_tags),
            LaneletDraft(f"{arm.name}_centre", f"{arm.name}_out_kerb", arm_tags, left_inverted=True),
        ]
        crossing = location.crosswalk_m
        across = np.linspace(-width, width, 5)
        direction = unit(arm.angle_deg)
        for side, offset in (("near", -CROSSWALK_HALF_WIDTH_M), ("far", CROSSWALK_HALF_WIDTH_M)):
            centre = location.center + (crossing + offset) * direction
            lines.append(
                LineDraft(
                    f"{arm.name}_zebra_{side}",
                    centre + across[:, None] * np.array([-direction[1], direction[0]]),
                    {"type": "zebra_marking"},
                )
            )
        lanelets.append(LaneletDraft(f"{arm.name}_zebra_near", f"{arm.name}_zebra_far", {"subtype": "crosswalk", "one_way": "no"}))
    for entry, exit_ in location.routes():
        bounds = []
        for lateral in (0.0, width):
            # The traffic's own route, its lane's centre line and kerb (at a roundabout onto the ring, round it and off).
            arc = junction_route(location, entry, exit_, lateral - width / 2)[0]
            bounds.append(np.concatenate([arc[:-1:ARC_POINT_STEP], arc[-1:]]))
        key = f"{entry.name}{exit_.name}"
        lines += [LineDraft(f"{key}_left", bounds[0], {"type": "virtual"}), LineDraft(f"{key}_right", bounds[1], {"type": "virtual"})]
        lanelets.append(LaneletDraft(f"{key}_left", f"{key}_right", {**ROAD_TAGS, "turn_direction": location.true_maneuver(entry, exit_)}))
    return lines, lanelets
