import os

import matplotlib
import pytest
from hypothesis import settings

matplotlib.use("Agg")
settings.register_profile("ci", max_examples=60, deadline=None)
settings.register_profile("dev", max_examples=30, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture
def far_finish():
    """Overrides that keep an episode going: no finish line in reach, no step limit."""
    return {"road": {"finish_m": 1e6, "length_m": 1e6}, "episode": {"max_steps": 10**6}}
