"""Mask network configs (mask.json's `network`, a user's file) reject every value no network can have, by field."""
from __future__ import annotations

import json
import math

import pytest

from pallet_suite.errors import CheckpointError
from pallet_suite.masks.cellnet import CellNetConfig
from pallet_suite.masks.config import MAX_SIZE, NetworkConfigError
from pallet_suite.masks.learned import load_checkpoint, make_learned_mask, save_checkpoint
from pallet_suite.masks.unet import MAX_DEPTH, UNetConfig

NOT_SIZES = [0, -4, 4.5, 8.0, True, math.nan, math.inf, "8", None, [8], MAX_SIZE + 1]
CELLS = CellNetConfig().to_dict()
UNET = UNetConfig(8, 10, (4, 8)).to_dict()


@pytest.mark.parametrize("value", NOT_SIZES, ids=repr)
@pytest.mark.parametrize("field", ["in_channels", "width"])
def test_cellnet_sizes_must_be_positive_integers(field, value):
    with pytest.raises(NetworkConfigError, match=f"'{field}'"):
        CellNetConfig.from_dict({**CELLS, field: value})


@pytest.mark.parametrize("value", NOT_SIZES, ids=repr)
@pytest.mark.parametrize("field", ["in_channels", "height"])
def test_unet_sizes_must_be_positive_integers(field, value):
    with pytest.raises(NetworkConfigError, match=f"'{field}'"):
        UNetConfig.from_dict({**UNET, field: value})


@pytest.mark.parametrize("widths", [[], [0, 8], [-4, 8], [4.5], [True, 8], [math.nan], [8, MAX_SIZE + 1], "6,12", 6,
                                    None, {"a": 1}, [8] * (MAX_DEPTH + 1)], ids=repr)
def test_unet_widths_must_be_a_short_list_of_positive_integers(widths):
    with pytest.raises(NetworkConfigError, match="'widths"):
        UNetConfig.from_dict({**UNET, "widths": widths})


@pytest.mark.parametrize("config, cls", [(CELLS, CellNetConfig), (UNET, UNetConfig)], ids=["cells", "unet3d"])
def test_unknown_missing_and_non_mapping_configs_are_refused(config, cls):
    with pytest.raises(NetworkConfigError, match=r"unknown fields \['depth'\]"):
        cls.from_dict({**config, "depth": 3})
    key = next(iter(config))
    with pytest.raises(NetworkConfigError, match=f"lacks {key}"):
        cls.from_dict({k: v for k, v in config.items() if k != key})
    for data in ([1, 2], "width", None):
        with pytest.raises(NetworkConfigError, match="mapping"):
            cls.from_dict(data)
    with pytest.raises(NetworkConfigError, match="'kind'"):
        cls.from_dict({**config, "kind": "transformer"})


def test_valid_configs_round_trip_up_to_the_limits():
    for config in (CellNetConfig(1, 1), CellNetConfig(MAX_SIZE, MAX_SIZE)):
        assert CellNetConfig.from_dict(config.to_dict()) == config
    for config in (UNetConfig(1, 1, (1,)), UNetConfig(MAX_SIZE, MAX_SIZE, (MAX_SIZE,) * MAX_DEPTH)):
        assert UNetConfig.from_dict(config.to_dict()) == config
    assert UNetConfig.from_dict({**UNET, "kind": "unet3d"}) == UNetConfig.from_dict(UNET)


def test_a_config_built_in_code_is_checked_too():
    with pytest.raises(NetworkConfigError, match="'width'"):
        CellNetConfig(width=0)
    with pytest.raises(NetworkConfigError, match=r"'widths\[1\]'"):
        UNetConfig(8, 10, (4, -1))


@pytest.fixture
def checkpoint(quick, tmp_path):
    """A per-cell mask checkpoint for the quick grid and a function that rewrites its mask.json."""
    mask = make_learned_mask(quick)
    folder = save_checkpoint(tmp_path / "ck", mask.model, mask.encoding, threshold=0.3)

    def edit(**changes) -> None:
        meta = json.loads((folder / "mask.json").read_text())
        for key, value in changes.items():
            (meta["network"] if key in meta["network"] else meta)[key] = value
        (folder / "mask.json").write_text(json.dumps(meta))

    return folder, edit


@pytest.mark.parametrize("value", [0, 1, 5.0, -0.1, math.nan, math.inf, True, "0.5", None, [0.5]], ids=repr)
def test_a_checkpoint_threshold_outside_0_1_is_refused(checkpoint, value):
    folder, edit = checkpoint
    assert load_checkpoint(folder)[2]["threshold"] == 0.3
    edit(threshold=value)
    with pytest.raises(CheckpointError, match="'threshold' must be a number strictly between 0 and 1"):
        load_checkpoint(folder)


@pytest.mark.parametrize("field, value", [("width", -4), ("width", True), ("width", math.nan),
                                          ("in_channels", 2.5), ("depth", 2)])
def test_a_checkpoint_with_a_bad_network_field_names_it(checkpoint, field, value):
    folder, edit = checkpoint
    edit(network={**CELLS, field: value})
    with pytest.raises(CheckpointError, match=f"{folder / 'mask.json'}: .*{field}"):
        load_checkpoint(folder)
