"""
Recording to MCAP (ROS 2 profile, as rosbag2 writes it), reading, replay and the run report.

Layers, as in rosbag2: storage (``schema``, ``writer``, ``reader``), transport (``recorder``,
``node_recording`` for the bearing node, ``replay`` for ``mcap_replay``) and the report
(``report``, ``bearing_sim report``). For analysis code::

    from rotor_bearing_sim.recording.reader import open_recording
    rec = open_recording('runs/demo.mcap')
    vib = rec.vibration()            # t (absolute, s), x, y, vx, vy, ax, ay
    forces = rec.contact_forces()    # t, cage_angle, q (n, Nb)
    rec.commands, rec.parameters, rec.recovery.describe()
"""
