"""Fake vehicles: simulated fixed-wing autopilots (ArduPilot / PX4 personalities).

Import-light on purpose: nothing is imported here. The air side lives in
``convoy_mav.sim.kinematics`` (Dubins point-mass physics), ``convoy_mav.sim.guidance`` (L1
guidance) and ``convoy_mav.sim.aircraft`` (``Aircraft``, ``SimItem``, ``Event``).
"""
