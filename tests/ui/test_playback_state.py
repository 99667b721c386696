"""Playback state: jumps to a time land on a frame inside the recording."""

from __future__ import annotations

from ui.playback_state import PlaybackState, jump_to_time


def test_jump_to_a_time_pauses_on_a_frame_inside_the_recording() -> None:
    assert jump_to_time(PlaybackState(playing=True), 12.5, 25.0, 1000) == PlaybackState(frame=312, playing=False)
    assert jump_to_time(PlaybackState(), 99.0, 25.0, 1000).frame == 999
    assert jump_to_time(PlaybackState(), -3.0, 25.0, 1000).frame == 0
