"""Variants stepped as a batch: N twins of one scenario in lock-step in one process (``twin sweep --backend batch``).

- :mod:`twin.batch.numerics`: the per-tick arithmetic on arrays of variants (odometry, ground truth, the on-line
  estimators); pure numpy, no MuJoCo. The kinematic laws are twin/control/laws.py's own, on arrays.
- :mod:`twin.batch.lanes`: :class:`~twin.batch.lanes.TwinBatch`, the twins' physics stepped one control period at a
  time, each with its own compiled model and data; the C calls per variant, the checks on arrays.
- :mod:`twin.batch.runs`: an excitation and a tracking run of every twin of a batch at once.
- :mod:`twin.batch.sweep`: a sweep's variants through those runs, giving the rows of
  :func:`twin.studies.sweep.run_variant`.

docs/performance.md ("Variants as a batch") says what it costs and how its rows compare with the unbatched path's.
"""
