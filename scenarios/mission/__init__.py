"""The closed loop: the planner chooses, the quadrotor flies, the camera sees, the budget pays what was flown.

:func:`run_mission` flies one mission and returns its record; :mod:`~leafnbv.scenarios.mission.outputs`
writes a mission's folder; :mod:`~leafnbv.scenarios.mission.run` runs a scenario file into a folder.
"""

from leafnbv.scenarios.mission.session import run_mission

__all__ = ["run_mission"]
