"""The physical world: vehicles as arrays, the paper's kinematics, collisions, placement."""

from .world import LANE_STRIDE_M, OFF_ROAD, World

__all__ = ["LANE_STRIDE_M", "OFF_ROAD", "World"]
