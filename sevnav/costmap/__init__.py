"""Costmap: camera model, ground projection onto a metric grid, severity cost, Nav2 export.

numpy / OpenCV / SciPy only: importing this package never imports torch, ompl or gymnasium.

Convention:
    Pixels ``(u, v) = (column, row)``; base frame x forward, y left, z up [m] (REP 103); grid
    ``cost[iy, ix]`` with ``origin`` the outer corner of cell (0, 0); cost float32 in [0, 1],
    lower is better, NaN unknown, lethal in a separate mask.
"""

from sevnav.costmap.camera import CameraModel, mounting_transform
from sevnav.costmap.cautious import (
    DEFAULT_CAUTION,
    DEFAULT_SAMPLING,
    MAX_SAMPLES,
    Sampling,
    cautious_probs,
)
from sevnav.costmap.cost_model import DEFAULT_COST_MODEL, CostModel
from sevnav.costmap.grid import DEFAULT_GRID, Costmap, GridSpec
from sevnav.costmap.inflation import inflate, inflation_cost, inscribed_mask
from sevnav.costmap.map_server import load_map_server, save_map_server
from sevnav.costmap.nav2_io import occupancy_grid_to_costmap, to_nav2_costmap, to_occupancy_grid
from sevnav.costmap.projection import GroundProjector
from sevnav.costmap.rolling import RollingCostmap
from sevnav.levels import cost_from_levels, expected_driveability, severity_cost

__all__ = [
    "DEFAULT_COST_MODEL",
    "DEFAULT_CAUTION",
    "DEFAULT_SAMPLING",
    "MAX_SAMPLES",
    "DEFAULT_GRID",
    "CameraModel",
    "CostModel",
    "Costmap",
    "GridSpec",
    "GroundProjector",
    "RollingCostmap",
    "Sampling",
    "cautious_probs",
    "cost_from_levels",
    "expected_driveability",
    "inflate",
    "inflation_cost",
    "inscribed_mask",
    "load_map_server",
    "mounting_transform",
    "occupancy_grid_to_costmap",
    "save_map_server",
    "severity_cost",
    "to_nav2_costmap",
    "to_occupancy_grid",
]
