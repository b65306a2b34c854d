"""The ground side of MAVLink: every exchange a ground station makes with the autopilots.

Modules (import what you need; nothing is opened or started at import time):
- `connection`: `Link` (one pymavlink connection as GCS 255/190, heartbeat, per-target routing),
  `GroundStation` (several links, vehicles found by system id), `parse_endpoint`.
- `protocol`: `MissionClient` (upload / download / clear / set current / commands),
  `Timeouts`, `same_mission` (item-by-item verification, ArduPilot storage aware).
- `backends`: `PymavlinkBackend`, `MavsdkBackend`, `open_backend` (same behaviour and errors).
- `upload`: `upload_fleet` (pre-checks, backups, parallel verified upload, restore), `parse_map`.
- `start`: start primitives (arm, mode, MISSION_START, change speed, set current item,
  `VehicleClock`); the start schedule, circle correction and phase keeping are
  `convoy_mav.control` (`control.fleet.start_fleet`), which this package never imports.
- `signing`: `parse_signing_key`; `errors`: `MissionAckError` and the other typed LinkErrors.
- `bench`: `python -m convoy_mav.link.bench`.
"""
