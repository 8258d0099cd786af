"""The physical robot: the MJCF compiled with its drive, stepped by MuJoCo, and what its sensors report.

- ``params``: the physical parameters as frozen dataclasses (pure);
- ``delta``: the reduced model's delta derived from those parameters (pure);
- ``odometry``: the paper profile's encoder odometry (pure); ``kobuki``: the real base's command path,
  PID, gyro and odometry (pure); ``channel``: the command channel every plant uses (pure); ``steps``:
  periods as whole physics steps (pure);
- ``build``: compiles the MJCF, reads its parameters, adds the firmware's loop natively;
- ``physics``: one twin's own MjModel and MjData, settling state, checks, ground truth;
- ``drive``, ``paper_drive``, ``firmware_drive``: the wheel controller of each drive profile (a strategy);
- ``sensors/``: the sensors (one Protocol; one class per file and a line in its list);
- ``assemble``: makes each part for a profile; ``sim``: the :class:`~twin.robot.sim.Twin` they make up and
  :func:`~twin.robot.sim.build_twin`, which builds one (compile, settle, calibrate) apart from its constructor;
- ``perturb``: payload, wear, friction, motor and battery changes through MjSpec;
- ``summary``: the ``twin model`` table.

May import: the core (``twin.errors``, ``twin.limits``, ``twin.schema``, ``twin.state``) and
``twin.reduced``. Never ``twin.control``, ``twin.io``, ``twin.studies``, ``twin.ros`` or the CLI.
"""
