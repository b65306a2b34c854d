"""Helpers for the mission/export tests: real scenarios planned once per session, built both ways,
and a MAVSDK ground station that sees a heartbeat-only autopilot on 127.0.0.1 (for its importers)."""

from __future__ import annotations

import socket
import threading
import time
from contextlib import contextmanager
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "missions"
GOLDEN = REPO / "missions" / "examples"


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


_PLANS: dict = {}
_BUILT: dict = {}


def plan_for(name: str):
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    if name not in _PLANS:
        _PLANS[name] = make_plan(load_scenario(SCENARIOS / f"{name}.toml"))
    return _PLANS[name]


def built(name: str, timing: str = "mission", air_temp_c: float | None = None):
    """(plan, fleet, missions, seqs) for a bundled scenario, cached for the session.
    air_temp_c: plan for air of that temperature (default ISA)."""
    from convoy_mav.missions.build import build_fleet, build_missions, options_from_plan

    key = (name, timing, air_temp_c)
    if key not in _BUILT:
        plan = plan_for(name)
        fleet_key = (name, "fleet", air_temp_c)
        if fleet_key not in _BUILT:
            _BUILT[fleet_key] = build_fleet(plan, options_from_plan(plan, air_temp_c=air_temp_c))
        fleet, missions, seqs = build_missions(plan, timing=timing, fleet=_BUILT[fleet_key])
        _BUILT[key] = (plan, fleet, missions, seqs)
    return _BUILT[key]


def export_all(base: Path) -> dict:
    """{scenario: plan dir} written by write_plan_dir for the ArduPilot and PX4 scenarios."""
    from convoy_mav.export import write_plan_dir

    out = {}
    for name in ("default", "px4"):
        d = base / name
        write_plan_dir(plan_for(name), d, fleet=built(name)[1])
        out[name] = d
    return out


@contextmanager
def mavsdk_ground(autopilot_id: int):
    """A MAVSDK 4.x ground station connected to a heartbeat-only vehicle (sysid 1, fixed wing,
    MAV_AUTOPILOT autopilot_id) over 127.0.0.1; yields MissionRaw(system). MAVSDK's importers
    need a System, and read the autopilot type from its heartbeat."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw import MissionRaw
    from pymavlink import mavutil

    port = _free_udp_port()
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    stop = threading.Event()
    conn = None
    th = None
    try:
        assert int(m.add_any_connection(f"udpin://127.0.0.1:{port}")) == 0
        conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)

        def beat():
            while not stop.is_set():
                conn.mav.heartbeat_send(1, autopilot_id, 0, 0, 3)   # FIXED_WING, ACTIVE
                time.sleep(0.1)

        th = threading.Thread(target=beat, daemon=True)
        th.start()
        system = m.first_autopilot(5.0)
        assert system is not None, "MAVSDK saw no autopilot heartbeat on loopback"
        yield MissionRaw(system)
    finally:
        stop.set()
        if th is not None:
            th.join(2.0)
        if conn is not None:
            conn.close()
        m.destroy()


def fly_mission(plan, ap, f, items, seqs, *, start_heading_deg: float, max_bank_deg: float,
                t_end_s: float, release: bool = False, params: dict | None = None) -> list[float]:
    """Fly one built mission on the project's simulated autopilot (lock-step, no sockets) and
    return the times (s after T0) it entered the convoy disk while flying its circle item.
    release: the ground's release of form (b), setting the join item current at f.t_exit_s.
    params: vehicle parameters set before the flight (e.g. lab.arduplane.SITL_LIKE_PARAMS)."""
    import math

    from convoy_mav.geo import geodetic2enu
    from convoy_mav.sim.aircraft import Aircraft, SimItem

    ac = Aircraft(personality=ap.autopilot, home_lat_deg=plan.launch_lat_deg, home_lon_deg=plan.launch_lon_deg,
                  home_alt_amsl_m=plan.launch_alt_amsl_m,       # at the field: true airspeed, wider loiters
                  airspeed_mps=ap.airspeed_mps, max_bank_deg=max_bank_deg,
                  wind_speed_mps=plan.scenario.wind.speed_mps, wind_from_deg=plan.scenario.wind.from_deg,
                  start_heading_deg=start_heading_deg)
    for k, v in (params or {}).items():
        ac.params[k] = float(v)
    ac.set_mission([SimItem(seq=i.seq, frame=i.frame, command=i.command, param1=i.param1, param2=i.param2,
                            param3=i.param3, param4=i.param4, x=i.x, y=i.y, z=i.z) for i in items])
    # powered on and left to get its GPS origin before arming, as on the field: ArduPlane takes
    # the field elevation (EAS2TAS, the loiter widening) from the EKF origin only while disarmed
    ac.step(ac.params.get("SIM_ORIGIN_S", 0.0) + 1.0)
    t0 = ac.time_s
    assert ac.arm(True) and ac.set_mode("AUTO")
    released, inside, entries = False, False, []
    while ac.time_s - t0 < t_end_s:
        if release and not released and ac.time_s - t0 >= f.t_exit_s:
            ac.set_current(seqs["join"])
            released = True
        ac.step(0.2)
        e, n, _ = geodetic2enu(ac.lat_deg, ac.lon_deg, 0.0, plan.convoy_lat_deg, plan.convoy_lon_deg, 0.0)
        now_in = math.hypot(e, n) <= plan.sensor_radius_m
        if now_in and not inside and ac.current_seq == seqs["circle"]:
            entries.append(ac.time_s - t0)
        inside = now_in
    return entries
