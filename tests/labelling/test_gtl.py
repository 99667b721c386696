"""GTL: entry and exit roads, the event frame and the maneuver of each track."""

from __future__ import annotations

import numpy as np

from intent_core.labelling import ground_truth, label_roads
from intent_core.labelling.gtl import NO_EVENT_FRAME
from tests.fakes.plus_junction import drive, plus_roadmap, tracks_of


def test_gtl_entry_exit_event_and_maneuver() -> None:
    straight = [(-30, 0, 0)] * 5 + [(0, 0, 0)] * 3 + [(20, 0, 0)] * 4  # W_in, overlap, E_out
    left = [(-30, 0, 0)] * 4 + [(0.5, 0.5, 45)] * 2 + [(0, 20, 90)] * 3  # W_in, unknown, N_out
    flicker = [(-30, 0, 0)] * 3 + [(0, 20, 90)] * 2 + [(0, 20, 150)] + [(0, 30, 90)] * 3  # flicker to unknown on the exit
    back_and_forth = [(0, 20, 90)] * 2 + [(-30, 0, 0)] * 2 + [(0, 20, 90)] * 2  # N_out, W_in, N_out again
    never = [(100, 100, 0)] * 3
    stays = [(-30, 0, 0)] * 4
    tracks = tracks_of(
        drive(1, straight, 10) + drive(2, left) + drive(3, flicker) + drive(4, back_and_forth) + drive(5, never) + drive(6, stays)
    )
    roadmap = plus_roadmap()
    gtl = ground_truth(tracks, label_roads(tracks, roadmap), roadmap, track_ids=np.array([1, 2, 3, 4, 5, 6, 7])).set_index("trackId")
    assert gtl.loc[1].tolist() == ["W_in", "E_out", "straight", 18]
    assert gtl.loc[2].tolist() == ["W_in", "N_out", "left", 6]
    assert gtl.loc[3].tolist() == ["W_in", "N_out", "left", 3], "an unknown flicker does not break the exit stretch"
    assert gtl.loc[4].tolist() == ["N_out", "N_out", "unknown", NO_EVENT_FRAME], "exit == entry"
    assert gtl.loc[5].tolist() == ["", "", "unknown", NO_EVENT_FRAME], "never on a unique road"
    assert gtl.loc[6].tolist() == ["W_in", "W_in", "unknown", NO_EVENT_FRAME]
    assert gtl.loc[7].tolist() == ["", "", "unknown", NO_EVENT_FRAME], "a track without rows"


def test_gtl_applies_transition_overrides() -> None:
    tracks = tracks_of(drive(1, [(-30, 0, 0)] * 3 + [(0, -20, 270)] * 3))
    plain = plus_roadmap()
    assert ground_truth(tracks, label_roads(tracks, plain), plain)["maneuver"].tolist() == ["right"]
    overridden = plus_roadmap([{"from": "W_in", "to": "S_out", "maneuver": "u_turn"}])
    assert ground_truth(tracks, label_roads(tracks, overridden), overridden)["maneuver"].tolist() == ["u_turn"]
