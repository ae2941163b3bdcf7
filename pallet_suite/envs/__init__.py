"""Gymnasium environments: the teleport palletizing env (`pallet_suite/Palletize-v0`)."""
