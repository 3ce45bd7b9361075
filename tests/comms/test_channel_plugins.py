"""Channel models are plug-ins: one registered dataclass, named by comms.model, its fields the parameters."""

from dataclasses import dataclass

import numpy as np
import pytest

import comms
import marl_highway
import scenarios
from comms.channels import Channel, model, param


@model("test_halving")
@dataclass(frozen=True)
class Halving(Channel):
    """A model as a newcomer writes one: each message arrives with probability ``keep``."""

    keep: float = param(0.5, 0.0, 1.0)

    @property
    def constant_reception(self):  # one number for every message: the compiled paths take it
        return self.keep

    def success(self, d_m):
        return np.full_like(d_m, self.keep, dtype=float)


def test_a_registered_model_is_a_scenario_choice_with_its_parameters():
    assert "test_halving" in comms.MODELS
    sc = scenarios.load("paper-n5", comms={"model": "test_halving", "channel": {"keep": 0.25}})
    assert sc.comms.make_channel() == Halving(keep=0.25)
    with pytest.raises(ValueError, match=r"comms\.channel\.keep = 2\.0: allowed range is \[0\.0, 1\.0\]"):
        scenarios.load("paper-n5", comms={"model": "test_halving", "channel": {"keep": 2.0}})


@pytest.mark.parametrize("keep", [0.0, 0.5, 1.0])
def test_a_constant_model_takes_the_compiled_path_and_delivers_its_share(keep):
    env = marl_highway.parallel_env("paper-n5", comms={"model": "test_halving", "channel": {"keep": keep},
                                                       "metrics": False})
    assert env.comms_path == "direct" if keep == 1.0 else env.comms_path in ("beacons", "direct")
    env.reset(seed=0)
    sent = delivered = 0
    for _ in range(40):
        env.step(dict.fromkeys(env.agents, 2))
        stats = env.comm_stats()
    sent, delivered = stats["sent"], stats["delivered"]
    assert sent > 0 and abs(delivered / sent - keep) < 0.05
