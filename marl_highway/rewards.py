"""The reward of eq. (6), and the compiled step that scores every live agent with it."""

from __future__ import annotations

from numba import njit, vectorize

from .world.world import COLLISION, LANE, V_MAX, V, X, step_world


@vectorize(["float64(float64, float64, boolean, float64, float64, boolean)"], cache=True)
def reward(v_mps, v_max_mps, collision, collision_reward, speed_weight, normalised):
    """Eq. (6): r = -100 on collision, else r = -10 (v_e - v_e,max)^2.

    With ``normalised`` the speed deficit is taken relative to v_max, (v - v_max) / v_max.
    """
    if collision:
        return collision_reward
    deficit = (v_mps - v_max_mps) / v_max_mps if normalised else v_mps - v_max_mps
    return -speed_weight * deficit * deficit


# Rows of the per-step outcome array of the live agents.
R, TERMINATED, COLLIDED, OUT_X, OUT_V, OUT_LANE = range(6)


@njit(cache=True)
def step_and_score(f, ints, sorted_, is_ego, action, live, live_action, dt, finish_m, terminate_on_collision,
                   collision_reward, speed_weight, normalised, out):
    """The physical step, then eq. (6) and the episode end of every live agent, in one call.

    ``out`` (6, live) receives reward, terminated, collided, x, v and lane per live agent;
    returns how many egos stay on the road.
    """
    for k in range(live.size):
        action[live[k]] = live_action[k]
    step_world(f, ints, sorted_, action, dt)
    egos_left = 0
    for k in range(live.size):
        i = live[k]
        hit = ints[COLLISION, i] != 0
        done = is_ego[i] and (f[X, i] >= finish_m or (terminate_on_collision and hit))
        out[R, k] = reward(f[V, i], f[V_MAX, i], hit, collision_reward, speed_weight, normalised)
        out[TERMINATED, k], out[COLLIDED, k] = done, hit
        out[OUT_X, k], out[OUT_V, k], out[OUT_LANE, k] = f[X, i], f[V, i], ints[LANE, i] + 1
        egos_left += is_ego[i] and not done
    return egos_left
