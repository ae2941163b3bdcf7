"""ObservationCodec: a trained policy reads another catalog's boxes on the scale of the catalog it was trained on."""
import numpy as np

from pallet_suite.pallet import PalletState
from pallet_suite.scenario import load_scenario
from pallet_suite.train.observation import ObservationCodec


def test_boxes_are_read_against_the_reference_catalog_and_decoded_back(paper):
    flat = load_scenario("holdout_flat")  # its densest box is 4,000 kg/m^3, the paper's 5,000
    box = flat.box_types[0]
    own, trained = ObservationCodec(flat), ObservationCodec(flat, reference=paper)
    rows = trained.encode(PalletState(flat), (box, None, None, None, None))["buffer"]
    strongest = max(b.rigidity for b in paper.box_types)
    assert np.isclose(rows[0, 3], box.density / max(b.density for b in paper.box_types))
    assert np.isclose(rows[0, 4], box.rigidity / strongest) and not rows[1:].any()
    assert not np.allclose(rows, own.encode(PalletState(flat), (box, None, None, None, None))["buffer"])
    assert trained.buffer(rows) == [box, None, None, None, None]
