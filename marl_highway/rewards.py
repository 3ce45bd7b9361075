"""The reward of eq. (6) and the per-step outcome of every live agent."""

from __future__ import annotations

from numba import njit, vectorize


@vectorize(["float64(float64, float64, boolean, float64, float64, boolean)"], cache=True)
def reward(v_mps, v_max_mps, collision, collision_reward, speed_weight, normalised):
    """Eq. (6): r = -100 on collision, else r = -10 (v_e - v_e,max)^2.

    With ``normalised`` the speed deficit is taken relative to v_max, (v - v_max) / v_max.
    """
    if collision:
        return collision_reward
    deficit = (v_mps - v_max_mps) / v_max_mps if normalised else v_mps - v_max_mps
    return -speed_weight * deficit * deficit


@njit(cache=True)
def outcomes(live, is_ego, x_m, v_mps, v_max_mps, collision, finish_m, terminate_on_collision,
             collision_reward, speed_weight, normalised, r_out, terminated_out, collision_out):
    """Reward, termination and collision of each live agent; returns how many egos stay."""
    egos_left = 0
    for k in range(live.size):
        i = live[k]
        collision_out[k] = collision[i]
        r_out[k] = reward(v_mps[i], v_max_mps[i], collision[i], collision_reward, speed_weight, normalised)
        done = is_ego[i] and (x_m[i] >= finish_m or (terminate_on_collision and collision[i]))
        terminated_out[k] = done
        egos_left += is_ego[i] and not done
    return egos_left
