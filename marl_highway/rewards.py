"""The reward of eq. (6)."""

from __future__ import annotations

from numba import vectorize


@vectorize(["float64(float64, float64, boolean, float64, float64, boolean)"], cache=True)
def reward(v_mps, v_max_mps, collision, collision_reward, speed_weight, normalised):
    """Eq. (6): r = -100 on collision, else r = -10 (v_e - v_e,max)^2.

    With ``normalised`` the speed deficit is taken relative to v_max, (v - v_max) / v_max.
    """
    if collision:
        return collision_reward
    deficit = (v_mps - v_max_mps) / v_max_mps if normalised else v_mps - v_max_mps
    return -speed_weight * deficit * deficit
