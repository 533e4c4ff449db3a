"""The co-simulation, knowing nothing of RL: scenario loading and validation, lane geometry, the
SUMO adapter (``sumo``: the only module that imports libsumo), the Bullet adapter (``bullet``),
frames (SUMO's front bumper and degrees <-> Bullet's centre and radians), the road image, the
sensors, and ``cosim``, the one control step that keeps SUMO and Bullet in lockstep."""
