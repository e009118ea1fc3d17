import pytest

from envs.config import ConditionConfig, WorldConfig
from envs.objects import OBJECT_NAMES
from envs.world import GraspWorld


@pytest.fixture(scope="session")
def six_object_world():
    """One world holding the six objects as conditions 0..5, in OBJECT_NAMES order."""
    world = GraspWorld(WorldConfig(), [ConditionConfig(name) for name in OBJECT_NAMES])
    yield world
    world.close()
