"""I/O at the edge: configuration and scenario files, data files, results, recordings, the viewer, figures.

- ``config``: typed YAML reading with key paths in every error;
- ``scenario``: scenario files read, validated and resolved in one load step; ``scenario_schema``: the
  frozen records they become, each key's default, range and meaning declared once (no I/O);
- ``atomic``: outputs written under a temporary name and renamed;
- ``datafiles``: a robot's velocity CSV and delta files;
- ``results``: a run's time series as .npz;
- ``bags``, ``rosmsg``: ROS 1 and ROS 2 bags in and out, messages serialised in bulk; ``kobuki_msgs``: the
  Kobuki's own messages, registered from the package's .msg files in ``msg/``, and what the base puts in them;
- ``streamcsv``: the two-stream CSV (commands and measurements, each on its own clock); ``mrclam``: the MRCLAM
  data set's logs; ``convert``: logs that are not bags (MRCLAM, CSV, TUM and motion-capture poses) to a bag or
  the two-stream CSV (``twin convert``);
- ``recording``, ``viewer``: Rerun recordings, their playback and headless snapshots;
- ``live``, ``mujoco_viewer``, ``foxglove_live``: watching a run as it goes (the pace, MuJoCo's viewer, a
  Foxglove server); ``video``: a run rendered headless by MuJoCo and encoded as an MP4;
- ``figures``: paper-style PNGs (matplotlib).

May import: the core, ``twin.reduced``, ``twin.control`` and ``twin.robot``. Never ``twin.studies``,
``twin.ros`` or the CLI: results arrive as objects, whatever job made them.
"""
