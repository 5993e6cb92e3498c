"""Pure view planning, as in the paper: numpy, scipy and Open3D only (never pybullet, sim, flight or scenarios).

* :mod:`~leafnbv.planner.views`: candidate views on the quarter cylinder, tour costs, budgets;
* :mod:`~leafnbv.planner.visibility` (and :mod:`~leafnbv.planner.hpr`): which model points a view sees;
* :mod:`~leafnbv.planner.state`: what has been observed;
* :mod:`~leafnbv.planner.gains`: count and CIG;
* :mod:`~leafnbv.planner.policies`: greedy and receding horizon under a budget;
* :mod:`~leafnbv.planner.methods`: the paper's method names and the policy each one is;
* :mod:`~leafnbv.planner.oracle`: the optimal tour as a MILP.
"""
