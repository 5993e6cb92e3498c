"""The experiment layer: what a researcher runs, as subpackages that show its parts.

* :mod:`~leafnbv.scenarios.config`: scenario TOML files read into validated frozen dataclasses;
* :mod:`~leafnbv.scenarios.evaluation`: F1 and per-leaf surface metrics (pure functions);
* :mod:`~leafnbv.scenarios.offline`: the paper's offline runs;
* :mod:`~leafnbv.scenarios.mission`: the closed loop (plan, fly, capture, charge what was flown);
* :mod:`~leafnbv.scenarios.sweep`: specs, the results store and executors: every grid runs through it;
* :mod:`~leafnbv.scenarios.validate`: HPR against the rendered camera;
* :mod:`~leafnbv.scenarios.report`: tables and figures;
* :mod:`~leafnbv.scenarios.viz`: Rerun recordings and mission figures;
* :mod:`~leafnbv.scenarios.mavlink`: the scan as a MAVLink mission, dry-runs;
* :mod:`~leafnbv.scenarios.cli`: the ``leafnbv`` command.

The TOML presets (``demo.toml``, ``paper_offline.toml``, ``closed_loop_grid.toml``, ``sweeps/``) sit here too.
"""
