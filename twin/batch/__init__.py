"""Variants stepped as a batch: N twins in lock-step in one process, their per-tick arithmetic on arrays.

- :mod:`twin.batch.numerics`: the per-tick arithmetic on arrays of variants (odometry, ground truth, the on-line
  estimators); pure numpy, no MuJoCo. The kinematic laws are twin/control/laws.py's own, on arrays.
- :mod:`twin.batch.lanes`: :class:`~twin.batch.lanes.TwinBatch`, the twins stepped one control period at a time, each
  with its own compiled model, data and drive.

The jobs made of them live with the other jobs: twin/studies/batch_runs.py (an excitation and a tracking run of a
batch) and twin/studies/sweep_batch.py (``twin sweep --backend batch``). docs/performance.md ("Variants as a batch")
says what it costs and how its rows compare with the unbatched path's.

May import: the core, ``twin.reduced``, ``twin.control`` and ``twin.robot``. Never ``twin.io``, ``twin.studies``,
``twin.ros`` or the CLI.
"""
