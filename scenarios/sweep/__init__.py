"""Sweeps: a scenario plus axes expanded into runs named by a hash of their configuration, a crash-safe
store of their results, and the executors that compute them.  Every grid (``offline``, a closed-loop
grid, ``sweep``) runs through this one engine."""
