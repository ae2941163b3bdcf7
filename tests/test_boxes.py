import numpy as np
import pytest

from pallet_suite.boxes import ORIENTATIONS, Box, BoxSequence
from pallet_suite.errors import PalletError


def test_six_distinct_orientations_with_stable_indices():
    box = Box((8, 6, 4), 500, 0.5)
    sizes = [box.oriented_size(o) for o in range(len(ORIENTATIONS))]
    assert len(set(sizes)) == 6
    assert sizes[0] == (8, 6, 4) and sizes[1] == (6, 8, 4)  # 0 and 1: upright (z-only turns)
    assert all(sorted(s) == [4, 6, 8] for s in sizes)


@pytest.mark.parametrize("size, density, rigidity", [
    ((6, -1, 6), 500, 0.5), ((6, 6, float("nan")), 500, 0.5), ((6, 6, 6), 0, 0.5), ((6, 6, 6), 500, float("inf"))])
def test_bad_boxes_are_refused(size, density, rigidity):
    with pytest.raises(PalletError):
        Box(size, density, rigidity)


def test_sequence_is_seeded_and_buffer_refills(paper):
    def order(seed):
        seq = BoxSequence(paper.boxes, paper.buffer_size, np.random.default_rng(seed))
        taken = []
        while seq.remaining:
            slot = next(i for i, b in enumerate(seq.buffer) if b is not None)
            taken.append(seq.take(slot))
        return taken

    assert order(3) == order(3)
    assert order(3) != order(4)
    assert sorted(map(repr, order(3))) == sorted(map(repr, paper.boxes))
    seq = BoxSequence(paper.boxes[:2], 5, np.random.default_rng(0))
    assert sum(b is not None for b in seq.buffer) == 2
    with pytest.raises(PalletError, match="empty"):
        seq.take(4)


def test_sequence_without_rng_keeps_the_order_given(paper):
    boxes = list(paper.box_types) * 2
    sequence = BoxSequence(boxes, 1, None)
    taken = [sequence.take(0) for _ in range(len(boxes))]
    assert taken == boxes
