"""The physical robot: the MJCF compiled with its drive, stepped by MuJoCo, and what its sensors report.

- ``params``: the physical parameters as frozen dataclasses (pure);
- ``delta``: the reduced model's delta derived from those parameters (pure);
- ``odometry``: the Kobuki's encoder odometry (pure);
- ``build``: compiles the MJCF, reads its parameters, adds the firmware's loop natively;
- ``sim``: the :class:`~twin.robot.sim.Twin`, stepped with (v, omega) commands;
- ``perturb``: payload, wear, friction, motor and battery changes through MjSpec;
- ``summary``: the ``twin model`` table.

May import: the core (``twin.errors``, ``twin.limits``, ``twin.schema``, ``twin.state``) and
``twin.reduced``. Never ``twin.control``, ``twin.io``, ``twin.studies``, ``twin.ros`` or the CLI.
"""
