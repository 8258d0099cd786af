"""Control: reference trajectories, the paper's control laws, the tracking loop and its metrics. Pure numerics.

- ``interfaces``: the typed Protocols the loop is made of (Plant, DeltaEstimator, KinematicLaw, Trajectory);
- ``trajectory``: references with analytic derivatives (the paper's curves, waypoint splines);
- ``laws``: the kinematic laws (eqs. 8-10) and the inverse-dynamics law (eq. 11);
- ``loop``: the loop itself: a controller tick, a logger, a few lines of stepping;
- ``metrics``: tracking errors and the paper-style metrics, as named data.

May import: the core and ``twin.reduced``. Never MuJoCo, ``twin.robot`` or anything above.
"""
