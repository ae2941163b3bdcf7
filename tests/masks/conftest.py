"""Fixtures of the mask tests: a small paper pile, a soft box beside a hard one."""
import pytest

from pallet_suite.pallet import PalletState
from tests.conftest import HARD6, SOFT6


@pytest.fixture()
def pile(paper):
    state = PalletState(paper)
    state.place(SOFT6, 0, 0, 0)
    state.place(HARD6, 0, 6, 0)
    return state
