"""How the map looks: colours by agent type and maneuver, and the intention-arrow rule. The
browser player (``ui.player``) draws with these, and tests check the rule here."""

from __future__ import annotations

from typing import Final

import numpy as np

from intent_core.data.agents import AgentType

AGENT_COLOURS: Final[dict[str, str]] = {
    AgentType.CAR: "#e4572e",
    AgentType.TRUCK_BUS: "#f3a712",
    AgentType.VAN: "#ff8c61",
    AgentType.MOTORCYCLE: "#b5179e",
    AgentType.PEDESTRIAN: "#29bf12",
    AgentType.BICYCLE: "#4cc9f0",
}
OTHER_AGENT_COLOUR: Final[str] = "#c77dff"
INTENTION_COLOURS: Final[dict[str, str]] = {"straight": "#4361ee", "left": "#f72585", "right": "#ffbe0b"}
INTENTION_TURN_DEG: Final[dict[str, float]] = {"straight": 0.0, "left": 55.0, "right": -55.0}
ARROW_MIN_LENGTH_M: Final[float] = 4.0
"""An arrow at zero confidence; each grows by ARROW_LENGTH_PER_CONFIDENCE_M times its own confidence."""
ARROW_LENGTH_PER_CONFIDENCE_M: Final[float] = 5.0


def agent_colour(agent_type: str) -> str:
    """The fill colour of an agent type (value), with one colour for types not listed."""
    return AGENT_COLOURS.get(agent_type, OTHER_AGENT_COLOUR)


def hex_to_rgb(colour: str) -> tuple[int, int, int]:
    """``#rrggbb`` -> (r, g, b)."""
    colour = colour.lstrip("#")
    return int(colour[0:2], 16), int(colour[2:4], 16), int(colour[4:6], 16)


def arrow_lengths_m(confidence: np.ndarray) -> np.ndarray:
    """Each arrow's length (A,) from its vehicle's confidence (A,): longer when surer."""
    return ARROW_MIN_LENGTH_M + ARROW_LENGTH_PER_CONFIDENCE_M * np.asarray(confidence, dtype=float)
