"""The paper's labelling pipeline (section II-B): RLA, GTL, VFA, and the labels CSV."""

from intent_core.labelling.gtl import ground_truth
from intent_core.labelling.headings import HeadingSuggestion, suggest_for_polygon, suggest_heading_ranges
from intent_core.labelling.labels_csv import LABEL_COLUMNS, read_labels_csv, write_frames_csv, write_labels_csv
from intent_core.labelling.pipeline import LabelResult, RoadmapMismatchError, label_recording
from intent_core.labelling.rla import RoadLabels, label_roads, road_membership
from intent_core.labelling.vfa import exclusion_reasons

__all__ = [
    "LABEL_COLUMNS",
    "HeadingSuggestion",
    "LabelResult",
    "RoadLabels",
    "RoadmapMismatchError",
    "exclusion_reasons",
    "ground_truth",
    "label_recording",
    "label_roads",
    "read_labels_csv",
    "road_membership",
    "suggest_for_polygon",
    "suggest_heading_ranges",
    "write_frames_csv",
    "write_labels_csv",
]
