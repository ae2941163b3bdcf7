"""The robosuite `Palletize` task: arm, gripper, pallet and buffer, and the executor that drives it."""
