"""Lanelet2 maps: read and placed in dataset metres, drawn as backgrounds, turned into roadmaps.

The maps know nothing of the datasets: a dataset's adapter finds and loads its maps, and
:func:`intent_core.data.map_roadmap.roadmap_for_location` starts a location's roadmap from one.
"""
