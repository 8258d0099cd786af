"""Jobs: what a command runs, as a Python API a notebook can call.

- ``excitation_run``: an excitation on the twin, recorded as /cmd_vel and /odom;
- ``identification``: ``twin identify`` (excite or load, fit, validate, compare);
- ``tracking``: a scenario on the twin and the reduced plant through the control loop, watched live by any
  ``Watcher`` (twin/io/live.py);
- ``run``: ``twin run`` (a scenario and its outputs);
- ``sweep_spec``, ``sweep``, ``sweep_report``: ``twin sweep`` and its consumers; ``variant``: one variant's row;
  ``batch_runs``, ``sweep_batch``: excitations, tracking runs and a sweep's rows for many variants stepped together
  (twin/batch);
- ``payload_step``: a payload added mid-run;
- ``video``: ``twin video`` (a recording read back, or a scenario run, rendered to an MP4).

May import everything below it: the core, ``twin.reduced``, ``twin.control``, ``twin.robot``, ``twin.batch``,
``twin.io``.
"""
