"""The project's error types: one base for everything a user can fix.

:class:`LeafnbvError` is what the command line turns into one ``error:``
line and exit status 2; any other exception is a bug and keeps its
traceback.  Every subclass (bad scenario, bad plant file, unreachable
vehicle, ...) lives beside the code that raises it.

Errors cross process boundaries (sweep workers, pools): an exception whose
``__init__`` takes other arguments than its message does not survive
pickling unless it says how to rebuild itself, so the base class keeps the
arguments its constructor was called with and :meth:`__reduce__` replays
them, whatever a subclass's ``__init__`` does with them.
"""

from __future__ import annotations


class LeafnbvError(Exception):
    """A problem the user can fix: says what was wrong, where, and what to do."""

    def __new__(cls, *args, **kwargs):
        self = super().__new__(cls, *args)
        self._init_args, self._init_kwargs = args, kwargs  # what the constructor was given, for pickling
        return self

    def __reduce__(self):
        return _rebuild, (type(self), self._init_args, self._init_kwargs)


def _rebuild(cls, args, kwargs):
    return cls(*args, **kwargs)


class LeafnbvWarning(UserWarning):
    """Something the user should know that did not stop the job; the command line prints it as one
    ``warning:`` line."""
