"""A fleet of fake vehicles in one process, driven by one scheduler thread.

    with Fleet(count=5, autopilot="ardupilot") as fleet:
        fleet.endpoints          # ["udpout:127.0.0.1:PORT", ...] for pymavlink / MAVProxy
        fleet.vehicles[0].sysid, .port, .aircraft, .mission, .drop_link(2.0), .reboot()

Each vehicle binds its own UDP port on 127.0.0.1 (or, with `shared_port=True`, all of them sit
behind one port as through a router, each with its own system id) and replies to the address
that last sent to it. A ground station must therefore send first (MAVProxy, MAVSDK and QGC
send heartbeats; a raw pymavlink client should send a HEARTBEAT before waiting for one).

Each vehicle handles what it received on its personality's main-loop tick (ArduPilot: 50 Hz,
so an n-item upload takes about (n+1) x 20 ms, as measured on ArduPlane SITL; PX4 at once).
With `tlog_dir`, every datagram a vehicle puts out is also logged to `vehicle-<sysid>.tlog`
(before link faults, and whether or not a ground station is listening: a flight record),
timestamped with simulated time (for dry-run analysis).

Time: flight runs at `speedup` x wall time (`math.inf`: as fast as the CPU allows), or, with
`lockstep=True`, only when the caller calls `advance(dt_s)`. Telemetry and protocol timers
always run on wall time (see vehicle.py for why).
"""

from __future__ import annotations

import math
import selectors
import threading
import time
from dataclasses import replace
from pathlib import Path

from convoy_mav.sim.transport import LinkFaults, UdpPort
from convoy_mav.sim.vehicle import SimError, Vehicle, VehicleConfig, signing_key_from

DEFAULT_HOME = (-35.363262, 149.165237, 584.0)      # ArduPilot SITL's CMAC field


class FleetVehicle:
    """A vehicle in a fleet, as the fleet's user sees it (thread-safe accessors)."""

    def __init__(self, fleet: "Fleet", vehicle: Vehicle, port: UdpPort, shared: bool):
        self._fleet = fleet
        self.vehicle = vehicle
        self._port = port
        self._shared = shared
        self.down_until_s: float | None = None      # per-vehicle link drop (shared port)
        self.inbox: list[bytes] = []
        self.inbox_due_s: float | None = None
        self.loop_period_s = vehicle.personality.main_loop_period_s
        self.tlog = None
        self._tlog_epoch_us = 0

    def emit(self, datagrams: list[bytes], now_s: float) -> None:
        """Send what the vehicle produced (and log it, timestamped with simulated time)."""
        if not datagrams:
            return
        if self.tlog is not None:
            t_us = self._tlog_epoch_us + int(self.vehicle.aircraft.time_s * 1e6)
            for d in datagrams:
                self.tlog.write(d, t_us)
        if self.link_up(now_s):
            self._port.send(datagrams, now_s)

    def deliver(self, datagrams: list[bytes], now_s: float) -> None:
        """Queue received datagrams; they are handled on the vehicle's next main-loop tick."""
        if not datagrams or not self.link_up(now_s):
            return
        self.inbox.extend(datagrams)
        if self.inbox_due_s is None:
            p = self.loop_period_s
            self.inbox_due_s = now_s if p <= 0 else (math.floor(now_s / p) + 1) * p

    @property
    def sysid(self) -> int:
        return self.vehicle.sysid

    @property
    def port(self) -> int:
        return self._port.port

    @property
    def endpoint(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    @property
    def aircraft(self):
        return self.vehicle.aircraft

    @property
    def mission(self):
        """Mission items as stored (as a download would return them)."""
        with self._fleet._lock:
            return list(self.vehicle.mission)

    @property
    def params(self) -> dict[str, float]:
        with self._fleet._lock:
            return dict(self.vehicle.params)

    @property
    def mission_rejection(self) -> str | None:
        """PX4: why its feasibility check refuses the stored mission (None: it takes it)."""
        with self._fleet._lock:
            return self.vehicle.mission_rejection

    def load_mission(self, items) -> None:
        """Store a mission directly (fixtures; a GCS uploads over MAVLink)."""
        with self._fleet._lock:
            self.vehicle.load_mission(items)

    def drop_link(self, seconds: float) -> None:
        """Lose every datagram to and from this vehicle for `seconds` wall seconds."""
        now = time.monotonic()
        with self._fleet._lock:
            if self._shared:
                self.down_until_s = now + seconds
            else:
                self._port.drop(seconds, now)

    def link_up(self, now_s: float) -> bool:
        if self.down_until_s is not None and now_s >= self.down_until_s:
            self.down_until_s = None
        return self.down_until_s is None

    def reboot(self) -> None:
        """Reboot as if commanded: silent for reboot_s, then back with its stored state."""
        with self._fleet._lock:
            self.vehicle.reboot(time.monotonic())

    def call(self, fn):
        """Run fn(vehicle) under the fleet lock (for tests and tools poking the flight model)."""
        with self._fleet._lock:
            return fn(self.vehicle)


class Fleet:
    """N fake vehicles, one scheduler thread; a context manager that stops everything on exit."""

    def __init__(self, count: int = 1, *, autopilot: str = "ardupilot", base_port: int | None = None,
                 sysid_base: int = 1, home: tuple[float, float, float] = DEFAULT_HOME,
                 speedup: float = 1.0, wind: tuple[float, float] = (0.0, 0.0), gust_mps: float = 0.0,
                 loss: float = 0.0, duplicate: float = 0.0, reorder: float = 0.0,
                 latency_s: float = 0.0, jitter_s: float = 0.0,
                 signing_key: bytes | str | None = None, state_dir: str | Path | None = None,
                 shared_port: bool = False, airborne: bool = False, start_alt_m: float = 100.0,
                 airspeed_mps: float = 22.0, max_bank_deg: float = 45.0, lockstep: bool = False,
                 seed: int = 0, physics_dt_s: float = 0.1, telemetry: bool = True,
                 params: dict[str, float] | None = None, home_spacing_m: float = 0.0,
                 headings_deg: list[float] | None = None,
                 tlog_dir: str | Path | None = None, boot_s: float = 0.0):
        if not isinstance(count, int) or not 1 <= count <= 250:
            raise SimError(f"count: {count!r}; expected 1..250 vehicles")
        if not 1 <= sysid_base <= 256 - count:
            raise SimError(f"sysid_base: {sysid_base}; expected 1..{256 - count} for {count} vehicles")
        if not (speedup > 0):
            raise SimError(f"speedup: {speedup}; expected a factor > 0 (math.inf: as fast as possible)")
        if base_port is not None and not 1 <= base_port <= 65535 - (0 if shared_port else count - 1):
            raise SimError(f"base_port: {base_port}; expected a UDP port with room for {count} vehicles")
        if len(home) != 3:
            raise SimError(f"home: {home!r}; expected (lat_deg, lon_deg, alt_amsl_m)")
        if headings_deg is not None and len(headings_deg) != count:
            raise SimError(f"headings_deg: {len(headings_deg)} headings for {count} vehicles; expected one each")
        self.count = count
        self.speedup = float(speedup)
        self.lockstep = lockstep
        self.faults = LinkFaults(loss=loss, duplicate=duplicate, reorder=reorder,
                                 latency_s=latency_s, jitter_s=jitter_s)
        self.shared_port = shared_port
        key = signing_key_from(signing_key) if signing_key is not None else None
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._ports: list[UdpPort] = []
        self.vehicles: list[FleetVehicle] = []
        self.sim_time_s = 0.0
        self.loop_count = 0
        self.error: BaseException | None = None
        intervals = None if telemetry else {}
        try:
            if shared_port:
                self._ports.append(UdpPort(base_port or 0, faults=self.faults, seed=seed))
            now = time.monotonic()
            from convoy_mav import geo
            for i in range(count):
                port = self._ports[0] if shared_port else None
                if port is None:
                    port = UdpPort((base_port + i) if base_port else 0, faults=self.faults, seed=seed + i)
                    self._ports.append(port)
                lat, lon, alt = home
                if home_spacing_m:
                    lat, lon, _ = geo.enu2geodetic(i * home_spacing_m, 0.0, 0.0, home[0], home[1], home[2])
                cfg = VehicleConfig(
                    sysid=sysid_base + i, autopilot=autopilot, home_lat_deg=float(lat),
                    home_lon_deg=float(lon), home_alt_amsl_m=float(alt), airspeed_mps=airspeed_mps,
                    max_bank_deg=max_bank_deg, wind_speed_mps=float(wind[0]), wind_from_deg=float(wind[1]),
                    gust_mps=gust_mps, airborne=airborne, start_alt_m=start_alt_m, seed=seed + i,
                    start_heading_deg=float(headings_deg[i]) if headings_deg is not None else 0.0,
                    signing_key=key, physics_dt_s=physics_dt_s, params=dict(params or {}), boot_s=boot_s,
                    state_path=(Path(state_dir) / f"vehicle-{sysid_base + i}.json") if state_dir else None)
                if intervals is not None:
                    cfg = replace(cfg, intervals_s={"HEARTBEAT": 1.0})
                self.vehicles.append(FleetVehicle(self, Vehicle(cfg, now_s=now), port, shared_port))
            if tlog_dir is not None:
                from convoy_mav.formats.tlog import TlogWriter
                epoch_us = int(time.time() * 1e6)
                for fv in self.vehicles:
                    fv.tlog = TlogWriter(Path(tlog_dir) / f"vehicle-{fv.sysid}.tlog")
                    fv._tlog_epoch_us = epoch_us
        except BaseException:
            self._close_ports()
            raise

    # -- public ----------------------------------------------------------------------------
    @property
    def endpoints(self) -> list[str]:
        return [v.endpoint for v in self.vehicles]

    @property
    def ports(self) -> list[int]:
        return [v.port for v in self.vehicles]

    def start(self) -> "Fleet":
        if self._thread is None:
            self._t0_wall = time.monotonic()
            self._sim_at_t0 = self.sim_time_s
            self._thread = threading.Thread(target=self._run, name="convoy-mav-fleet", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._close_ports()

    def __enter__(self) -> "Fleet":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def advance(self, dt_s: float) -> None:
        """Lock-step: fly every vehicle `dt_s` simulated seconds now (only with lockstep=True)."""
        if not self.lockstep:
            raise SimError("advance: the fleet runs on its own clock; create it with lockstep=True")
        now = time.monotonic()
        with self._lock:
            self._advance_all(dt_s, now)

    # -- loop ------------------------------------------------------------------------------
    def _close_ports(self) -> None:
        for p in self._ports:
            p.close()
        self._ports = []
        for fv in self.vehicles:
            if fv.tlog is not None:
                fv.tlog.close()
                fv.tlog = None

    def _advance_all(self, dt_s: float, now: float) -> None:
        for fv in self.vehicles:
            fv.emit(fv.vehicle.advance(dt_s), now)
        self.sim_time_s += dt_s

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        try:
            for p in self._ports:
                sel.register(p.sock, selectors.EVENT_READ)
            step = self.vehicles[0].vehicle.config.physics_dt_s
            budget_s = 0.02                         # flight work per loop before I/O again
            while not self._stop.is_set():
                now = time.monotonic()
                with self._lock:
                    self._io(now)
                    if not self.lockstep:
                        target = (math.inf if math.isinf(self.speedup)
                                  else self._sim_at_t0 + (now - self._t0_wall) * self.speedup)
                        t_end = now + budget_s
                        while self.sim_time_s + step <= target and time.monotonic() < t_end:
                            self._advance_all(step, now)
                        if not math.isinf(self.speedup) and target - self.sim_time_s > 5.0 * self.speedup:
                            # far behind (CPU-bound): drop the backlog instead of bursting
                            self._sim_at_t0 = self.sim_time_s
                            self._t0_wall = now
                    for p in self._ports:
                        p.flush(time.monotonic())
                    self.loop_count += 1
                    wait = self._wait_s(time.monotonic())
                if wait > 0:
                    sel.select(wait)
        except BaseException as exc:        # surfaced to the user by .error; never silent
            self.error = exc
            raise
        finally:
            sel.close()

    def _wait_s(self, now: float) -> float:
        if not self.lockstep:
            if math.isinf(self.speedup):
                return 0.0
            step = self.vehicles[0].vehicle.config.physics_dt_s
            next_step_wall = self._t0_wall + (self.sim_time_s + step - self._sim_at_t0) / self.speedup
            wait = next_step_wall - now
            wait = max(0.0, min(wait, 0.01))
        else:
            wait = 0.01
        for p in self._ports:
            d = p.next_due_s
            if d is not None:
                wait = min(wait, max(0.0, d - now))
        for fv in self.vehicles:
            if fv.inbox_due_s is not None:
                wait = min(wait, max(0.0, fv.inbox_due_s - now))
        return wait

    def _io(self, now: float) -> None:
        for p in self._ports:
            datagrams = p.read(now)
            if datagrams:
                for fv in self.vehicles:
                    if fv._port is p:
                        fv.deliver(datagrams, now)
        for fv in self.vehicles:
            v = fv.vehicle
            if fv.inbox_due_s is not None and now >= fv.inbox_due_s:
                inbox, fv.inbox, fv.inbox_due_s = fv.inbox, [], None
                for d in inbox:
                    fv.emit(v.receive(d, now), now)
                if v.take_pending_reboot():
                    fv._port.flush(now)               # the ACK leaves before the vehicle goes silent
                    v.reboot(now)
            fv.emit(v.poll(now), now)
