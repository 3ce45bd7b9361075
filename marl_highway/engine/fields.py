"""Named rows of the engine's packed arrays: numba reads IntEnum members as constants."""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class HighwayParam(IntEnum):
    """One highway's constants, packed in a float array (compiled calls pay per argument)."""

    DT_S = 0
    FINISH_M = 1
    TERMINATE_ON_COLLISION = 2
    COLLISION_REWARD = 3
    SPEED_WEIGHT = 4
    NORMALISED = 5
    N_D = 6
    N_V = 7
    X_MAX_M = 8
    SIGNED = 9
    COMMS = 10  # Comms member
    RANGE_M = 11
    MAX_AGE_S = 12
    SENSOR_RANGE_M = 13
    DEAD_RECKONING = 14
    MIN_GAP_M = 15
    MAX_STEPS = 16
    P_SPEED_CHANGE = 17  # a scripted driver's chance per step of a new wanted speed
    SPEED_MIN_MPS = 18
    SPEED_MAX_MPS = 19
    LANES = 20
    N_PER_LANE = 21  # scripted traffic vehicles per lane
    RECEIVE = 22  # Comms.BEACONS: the channel's constant reception probability
    DRAWS = 23  # Comms.BEACONS: whether reception is drawn (RECEIVE < 1)
    LATENCY_S = 24  # Comms.BEACONS
    PENETRATION = 25  # the share of vehicles with V2X (the batch draws who, per episode)
    EGOS_EQUIPPED = 26
    # Who owns the queue through the air. 0: the batch, sized for the most a step can send,
    # each step's loss draws made from the counter-based stream of the highway's episode.
    # 1: a network's (the env's), its uniforms drawn ahead from the network's Generator and
    # the queue grown when low (``comms.flight.ROOM_LOW``, the caller's to act on).
    NETWORK_QUEUE = 27
    AUTORESET = 28  # an ended episode's highway starts the next inside the call (else it waits)


class Comms(IntEnum):
    """What a highway's compiled step does after scoring: observe the truth; deliver to
    everyone in range, lossless and at once (``comms.window``), or through the air
    (``comms.flight.beacon_step``: constant reception, fixed latency), then observe the
    tables; or nothing more, the caller's network delivering and observing outside it."""

    TRUTH = 0
    DIRECT = 1
    BEACONS = 2
    OUTSIDE = 3


class LearnerParam(IntEnum):
    ALGORITHM = 0  # Algorithm member
    ALPHA = 1
    DISCOUNT = 2
    EPSILON_START = 3
    EPSILON_DECAY = 4
    EPSILON_PER_STEP = 5
    Q_INIT = 6
    PLANNING_STEPS = 7
    N_ACTIONS = 8


class Algorithm(IntEnum):
    QLEARNING = 0
    SARSA = 1
    DYNA_Q = 2
    EXPECTED_SARSA = 3


class Outcome(IntEnum):
    """Columns of an episode's outcome as the compiled run writes it."""

    COLLIDED = 0
    REACHED = 1
    STALLED = 2
    DISTANCE_M = 3
    STEPS = 4
    RETURN = 5
    EPSILON = 6
    MEAN_SPEED_MPS = 7
    MIN_TTC_S = 8
    SHARE_TTC_BELOW = 9
    LINKS = 10  # sent, all the episode's steps
    RECEIVED = 11  # of those, received
    AGE_SUM_S = 12  # with comms.metrics: the age of information summed over (pair, step), and how many
    AGES = 13
    ERROR_SUM_M = 14  # the table entries' position error summed over (entry, step), and how many
    ERRORS = 15


def pack(enum: type[IntEnum], **values: float) -> np.ndarray:
    """The float array of ``enum``'s rows; a missing or unknown name is an error."""
    names = {m.name.lower() for m in enum}
    given = set(values)
    if given != names:
        missing, unknown = sorted(names - given), sorted(given - names)
        raise ValueError(f"{enum.__name__}: missing {missing}, unknown {unknown}")
    out = np.empty(len(enum))
    for m in enum:
        out[m] = values[m.name.lower()]
    return out
