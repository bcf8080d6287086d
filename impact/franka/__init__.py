"""Driving a Franka Research 3 through Franka's own ``pylibfranka`` (optional extra ``impact[robot]``).

Layers: :mod:`connection` (connect, read one state, translate libfranka's exceptions), :mod:`safety`
(hard software limits checked every cycle), :mod:`control` (Cartesian impedance law on the project's
FR3 model), :mod:`loop` (the 1 kHz torque loop that stops cleanly on anything abnormal), :mod:`recorder`
(the rosbag2/MCAP log), :mod:`procedures` (the learning procedure and the Fig. 4 impact experiment).
Every time is the robot state's own (``RobotState.time``), never the wall clock.
"""
