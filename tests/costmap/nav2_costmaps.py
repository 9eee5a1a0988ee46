"""Small asymmetric costmaps shared by the Nav2 export and map_server tests."""

import numpy as np

from sevnav.costmap.grid import Costmap

NAN = np.nan


def asym_costmap(frame_id="base_link"):
    """3 rows (y) × 4 columns (x); every cell distinct, one lethal, two unknown."""
    cost = np.array(
        [[0.0, 0.25, 0.5, 0.75], [1.0, NAN, 0.1, 0.9], [0.3, 0.6, NAN, 0.05]], dtype=np.float32
    )
    lethal = np.zeros(cost.shape, bool)
    lethal[2, 3] = True  # ix=3, iy=2
    cost[lethal] = 1.0
    return Costmap(cost, lethal, 0.2, origin=(-1.5, 4.0), frame_id=frame_id)


def random_costmap(rng, shape=(23, 31)):
    cost = rng.random(shape).astype(np.float32)
    cost[rng.random(shape) < 0.15] = NAN
    lethal = rng.random(shape) < 0.1
    cost[lethal] = 1.0
    return Costmap(cost, lethal, 0.05, origin=(2.5, -0.75), frame_id="odom")
