"""Component config dataclasses nested in :class:`precise_insert.scenarios.Scenario`.

Each subsystem owns one module here (``controllers``, ``estimation``); the
modules hold plain dataclasses and their validation only, and import nothing
from the rest of the package, so every layer may depend on them.
"""
