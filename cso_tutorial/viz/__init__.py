"""Pictures shared by every package: the floor plan, the robot and a scan (:mod:`.plots`), and a
snapshot slider for notebooks (:mod:`.widgets`). Each domain package keeps the plots of its own
concepts beside it (``mapping.plots``, ``planning.plots``, ``exploration.render``, ``cso.plots``).
"""

from .plots import draw_floorplan, draw_robot, draw_scan
from .widgets import snapshot_slider, static_frames

__all__ = ["draw_floorplan", "draw_robot", "draw_scan", "snapshot_slider", "static_frames"]
