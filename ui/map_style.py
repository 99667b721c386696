"""How the map looks: colours by agent type and maneuver, and the intention-arrow rule. The
browser player (``ui.player``) draws with these, sent by ``ui.player.style``."""

from __future__ import annotations

from typing import Final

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


def arrow_legend_html() -> str:
    """What the intention arrows mean, for a line under the map: one swatch per maneuver in its
    arrow colour, and the length rule."""
    swatches = " ".join(
        f'<span style="display:inline-block;width:0.9em;height:0.9em;border-radius:2px;vertical-align:-0.1em;'
        f'background:{colour}"></span> {maneuver}'
        for maneuver, colour in INTENTION_COLOURS.items()
    )
    return (
        f'<div data-testid="intent-arrow-legend" style="font-size:0.85rem;color:#555">Intention arrows: {swatches} · '
        f"an arrow points where the model expects the vehicle to go, and is longer when the model is surer.</div>"
    )
