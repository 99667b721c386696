"""Where a point in dataset metres lies on a background image, and back.

Below both the recordings (``intent_core.data``) and the maps (``intent_core.maps``), which each
place things on a background: neither imports the other for it.
"""

from __future__ import annotations

import numpy as np


def meters_to_background_px(
    x_m: np.ndarray | float, y_m: np.ndarray | float, m_per_px: float, origin_m: tuple[float, float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """Map dataset metres to background-image pixels.

    Args:
        x_m, y_m: positions in the frame of ``xCenter``/``yCenter``, any shape (y grows upward).
        m_per_px: metres per background pixel (``RecordingMeta.background_m_per_px``; inD:
            ``orthoPxToMeter * 12``).
        origin_m: the dataset position of the image's top-left corner (``background_origin_m``).

    Returns:
        (u_px, v_px), same shape as the input; v grows downward as in image rows.
    """
    return (np.asarray(x_m, dtype=float) - origin_m[0]) / m_per_px, (origin_m[1] - np.asarray(y_m, dtype=float)) / m_per_px


def background_px_to_meters(
    u_px: np.ndarray | float, v_px: np.ndarray | float, m_per_px: float, origin_m: tuple[float, float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`meters_to_background_px`."""
    return origin_m[0] + np.asarray(u_px, dtype=float) * m_per_px, origin_m[1] - np.asarray(v_px, dtype=float) * m_per_px
