"""Planners: from a pallet state and a buffer to one placement."""
