"""Scenario files: TOML read into frozen dataclasses, every key checked where it is loaded.

``load_scenario(path)`` reads any scenario (its top-level ``kind`` says which:
``mission``, ``closed_loop_grid`` or ``offline``); a bad value raises
:class:`ConfigError` naming the file, the section and the key.
"""

from leafnbv.scenarios.config.mission import load_scenario
from leafnbv.scenarios.config.offline import ConfigError

__all__ = ["ConfigError", "load_scenario"]
