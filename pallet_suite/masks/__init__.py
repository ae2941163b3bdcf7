"""Action masks: which cells of the pallet a box may go to."""
