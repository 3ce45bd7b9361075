"""The reward of eq. (6), and the compiled step that scores every live agent with it."""

from __future__ import annotations

from numba import njit, vectorize

from .observations import observe_truth_paper
from .world.world import ACTION, COLLISION, IS_EGO, LANE, V, V_MAX, X, step_world


@vectorize(["float64(float64, float64, boolean, float64, float64, boolean)"], cache=True)
def reward(v_mps, v_max_mps, collision, collision_reward, speed_weight, normalised):
    """Eq. (6): r = -100 on collision, else r = -10 (v_e - v_e,max)^2.

    With ``normalised`` the speed deficit is taken relative to v_max, (v - v_max) / v_max.
    """
    if collision:
        return collision_reward
    deficit = (v_mps - v_max_mps) / v_max_mps if normalised else v_mps - v_max_mps
    return -speed_weight * deficit * deficit


# Rows of the per-step outcome arrays of the live agents: floats, then ints.
R, OUT_X, OUT_V = range(3)
TERMINATED, COLLIDED, OUT_LANE = range(3)
# The env's constants, packed into one float array: each argument of a compiled call costs time.
(P_DT, P_FINISH, P_TERMINATE_ON_COLLISION, P_COLLISION_REWARD, P_SPEED_WEIGHT, P_NORMALISED, P_N_ACTIONS,
 P_N_D, P_N_V, P_X_MAX, P_SIGNED) = range(11)


@njit(cache=True)
def step_and_score(f, ints, sorted_, live, live_action, p, fout, iout, obs):
    """Check the actions, step the world, score every live agent by eq. (6) and decide
    its episode end, in one call; with an ``obs`` buffer of one row per live agent and no
    agent done, also the paper observations of the ground truth.

    ``fout`` (3, live) receives reward, x, v; ``iout`` (3, live) terminated, collided and
    1-based lane. Returns (egos still on the road, agents terminated, agents collided,
    bad): ``bad`` is the live position of the first action outside 0 .. n_actions - 1, in
    which case nothing was stepped; else -1.
    """
    n_actions = p[P_N_ACTIONS]
    for k in range(live.size):
        if live_action[k] < 0 or live_action[k] >= n_actions:
            return 0, 0, 0, k
    action = ints[ACTION]
    for k in range(live.size):
        action[live[k]] = live_action[k]
    step_world(f, ints, sorted_, action, p[P_DT])
    finish_m, terminate_on_collision = p[P_FINISH], p[P_TERMINATE_ON_COLLISION] != 0
    egos_left = terminated = collided = 0
    for k in range(live.size):
        i = live[k]
        hit = ints[COLLISION, i] != 0
        ego = ints[IS_EGO, i] != 0
        done = ego and (f[X, i] >= finish_m or (terminate_on_collision and hit))
        fout[R, k] = reward(f[V, i], f[V_MAX, i], hit, p[P_COLLISION_REWARD], p[P_SPEED_WEIGHT], p[P_NORMALISED] != 0)
        fout[OUT_X, k], fout[OUT_V, k] = f[X, i], f[V, i]
        iout[TERMINATED, k], iout[COLLIDED, k], iout[OUT_LANE, k] = done, hit, ints[LANE, i] + 1
        egos_left += ego and not done
        terminated += done
        collided += hit
    if terminated == 0 and obs.shape[0] == live.size:
        observe_truth_paper(sorted_, f, ints, live, int(p[P_N_D]), int(p[P_N_V]), p[P_X_MAX], p[P_SIGNED] != 0, obs)
    return egos_left, terminated, collided, -1
