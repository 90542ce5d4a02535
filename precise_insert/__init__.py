"""precise_insert: robotic precision insertion on Drake.

The public API is imported lazily so that ``import precise_insert`` stays
cheap (no Drake, torch or gymnasium at import time):

- :func:`make_scenario`, :class:`Scenario`, :func:`load_scenario` (scenarios)
- :func:`make_insertion_station`, :func:`add_insertion_station` (station)
- :func:`run_insertion` (built-in strategy runner)
"""

__version__ = "0.1.0"

_LAZY = {
    "Scenario": "precise_insert.scenarios",
    "make_scenario": "precise_insert.scenarios",
    "load_scenario": "precise_insert.scenarios",
    "preset_names": "precise_insert.scenarios",
    "make_insertion_station": "precise_insert.station",
    "add_insertion_station": "precise_insert.station",
    "run_insertion": "precise_insert.strategies",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'precise_insert' has no attribute {name!r}")
