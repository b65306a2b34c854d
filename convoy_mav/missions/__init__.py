"""Missions: a Plan turned into each aircraft's MAVLink mission items, in its autopilot's dialect."""
