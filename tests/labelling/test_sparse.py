"""Sparse label requests: the chosen cell's window plus random cells, labelled like a full map there."""
import dataclasses

import numpy as np
import pytest

from pallet_suite.errors import PalletError
from pallet_suite.labelling.dataset import Record
from pallet_suite.labelling.farm import LabelFarm
from pallet_suite.labelling.labeller import Labeller, shortcuts
from pallet_suite.labelling.sparse import SparseConfig, sparse_request


def _with_cell(query):
    """The query aimed at a cell needing physics (as a recorded policy step would be)."""
    todo = np.argwhere(shortcuts(query.state, query.box, query.orientation).to_simulate)
    return dataclasses.replace(query, cell=tuple(int(c) for c in todo[len(todo) // 2])) if len(todo) else query


def test_request_is_window_plus_random_cells_plus_shortcuts(quick_queries):
    query = _with_cell(quick_queries[2])  # the one with cells needing physics
    physics = shortcuts(query.state, query.box, query.orientation).to_simulate
    request = sparse_request(query, SparseConfig(window=5, random_cells=6))
    x, y = query.cell
    window = np.zeros_like(physics)
    window[max(x - 2, 0):x + 3, max(y - 2, 0):y + 3] = True
    assert request[window].all() and request[~physics].all()  # the window, and every free shortcut cell
    assert (request & physics & ~window).sum() == min(6, (physics & ~window).sum())
    assert np.array_equal(request, sparse_request(query))  # the draw depends on the query only
    other = sparse_request(dataclasses.replace(query, seed=query.seed + 1))
    assert not np.array_equal(other, request) or (physics & ~window).sum() <= 6
    with pytest.raises(PalletError):
        SparseConfig(window=4)


def test_sparse_labels_equal_full_labels_on_their_cells_for_fewer_simulations(quick, quick_queries):
    labeller = Labeller.for_scenario(quick)
    queries = [_with_cell(quick_queries[2])]
    records = [Record(i, q, labelled=sparse_request(q, SparseConfig(window=1, random_cells=2)))
               for i, q in enumerate(queries)]
    with LabelFarm(quick) as farm:
        sparse = farm.run(records)
    full_sims = 0
    for record, item in zip(records, sparse):
        q = record.query
        full = labeller.label(q.state, q.box, q.orientation, q.seed)
        full_sims += full.sims
        assert np.array_equal(item.labelled, record.labelled)
        assert np.array_equal(item.label[item.labelled], full.feasible[item.labelled])
    assert sum(item.sims for item in sparse) < full_sims
