"""Makes `robosuite.make("Palletize", ...)` work after `import pallet_suite` (helper for issue 7 fills this)."""


def register_robosuite_task() -> None:
    """Register the Palletize task with robosuite if robosuite is installed."""
