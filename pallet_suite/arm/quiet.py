"""robosuite without its chatter: its logger's warnings and infos are dropped unless asked for.

Importing robosuite logs about five warnings (no private macro file, no robosuite_models, no mink
IK) and every `robosuite.make` logs the controller file it loads. None of it concerns this task,
so the commands keep robosuite's logger to errors unless `--verbose`.
"""
from __future__ import annotations

import logging

ROBOSUITE_LOGGER = "robosuite_logs"


class _ErrorsOnly(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.ERROR


_FILTER = _ErrorsOnly()


def quiet_robosuite(verbose: bool = False) -> None:
    """Keep robosuite's logger to errors (verbose: let everything through again)."""
    logger = logging.getLogger(ROBOSUITE_LOGGER)
    if verbose:
        logger.removeFilter(_FILTER)
    elif _FILTER not in logger.filters:
        logger.addFilter(_FILTER)


def import_robosuite(verbose: bool = False):
    """`import robosuite` with the Palletize task registered, quiet unless `verbose`."""
    quiet_robosuite(verbose)
    import robosuite

    import pallet_suite.arm.environments.palletize  # noqa: F401  (registers the task)

    return robosuite
