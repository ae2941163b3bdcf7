"""Random-play queries on the quick preset, shared by the labelling tests (built once per session)."""
import pytest

from pallet_suite.labelling.dataset import Record
from pallet_suite.labelling.states import mid_episode_queries


@pytest.fixture(scope="session")
def quick_queries(quick):
    return mid_episode_queries(quick, 4, seed=3)


@pytest.fixture(scope="session")
def quick_records(quick_queries):
    return [Record(10 + i, q) for i, q in enumerate(quick_queries)]
