"""Shared test configuration.

Tests marked ``slow`` (long fuzzing, a million-cycle leak loop) are deselected
unless the run selects markers itself: ``python -m pytest -m slow`` runs them,
plain ``python -m pytest`` does not.  Deselected, not skipped: they do not
appear as skips hiding anything in the default summary.
"""


def pytest_collection_modifyitems(config, items):
    if config.getoption("-m"):
        return  # an explicit marker expression decides
    keep, drop = [], []
    for item in items:
        (drop if item.get_closest_marker("slow") else keep).append(item)
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = keep
