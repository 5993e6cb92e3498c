"""The ``leafnbv`` command: argument parsing and printing only; each job is a function elsewhere."""

from leafnbv.scenarios.cli.main import main

__all__ = ["main"]
