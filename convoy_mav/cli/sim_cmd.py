"""`convoy-mav sim`: start N fake vehicles and print how to connect to each."""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading

from convoy_mav.errors import ConvoyMavError

NAME = "sim"
HELP = "start fake ArduPlane/PX4 vehicles on 127.0.0.1 (for MAVProxy, QGC, MAVSDK, upload)"
ORDER = 60
DESCRIPTION = (
    "Start N fake fixed-wing vehicles, each a MAVLink 2 endpoint on its own UDP port on "
    "127.0.0.1 (system ids from --sysid-base), and print one connection string per vehicle. "
    "A vehicle answers whoever last sent to it, like ArduPilot SITL. Ctrl-C stops them.")


def _pair(text: str, what: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}; expected {what}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise argparse.ArgumentTypeError(f"{text!r}; expected finite numbers ({what})")
    return a, b


def _wind(text: str) -> tuple[float, float]:
    speed, from_deg = _pair(text, "SPEED_MPS,FROM_DEG such as 10,270")
    if not 0 <= speed <= 60:
        raise argparse.ArgumentTypeError(f"{text!r}; wind speed must be 0..60 m/s")
    return speed, from_deg % 360.0


def _home(text: str) -> tuple[float, ...]:
    parts = text.split(",")
    try:
        vals = [float(p) for p in parts]
        if len(vals) not in (2, 3) or not all(math.isfinite(v) for v in vals):
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}; expected LAT,LON[,ALT_AMSL_M] in degrees/metres") from None
    if not (-90 <= vals[0] <= 90 and -180 <= vals[1] <= 180):
        raise argparse.ArgumentTypeError(f"{text!r}; latitude must be -90..90 and longitude -180..180")
    return tuple(vals)


def _bounded(parse, ok, expected: str):
    """An argparse type: parse(text), then require ok(value); the message says what was expected."""
    def convert(text: str):
        try:
            v = parse(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}; expected {expected}") from None
        if not ok(v):
            raise argparse.ArgumentTypeError(f"{text!r}; expected {expected}")
        return v
    return convert


_probability = _bounded(float, lambda v: 0.0 <= v <= 1.0, "a probability 0..1")
_positive = _bounded(float, lambda v: v > 0, "a number > 0")
_count = _bounded(int, lambda v: 1 <= v <= 250, "a whole number 1..250")
_port = _bounded(int, lambda v: 1024 <= v <= 65535, "a UDP port 1024..65535")

# --home LAT,LON without an altitude: sea level (the default home's 584 m belongs to CMAC only)
HOME_ALT_DEFAULT_M = 0.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicles", type=_count, default=1, metavar="N", help="number of vehicles (default 1)")
    p.add_argument("--autopilot", choices=("ardupilot", "px4"), default="ardupilot",
                   help="personality on the wire and in the air (default ardupilot)")
    p.add_argument("--port", type=_port, default=14550, metavar="BASE",
                   help="UDP port of the first vehicle; vehicle i gets BASE+i (default 14550)")
    p.add_argument("--shared-port", action="store_true",
                   help="all vehicles behind the one port BASE, as through a router")
    p.add_argument("--sysid-base", type=int, default=1, metavar="ID", help="system id of the first vehicle")
    p.add_argument("--speedup", type=_positive, default=1.0, metavar="X", help="simulated/wall time (default 1)")
    p.add_argument("--wind", type=_wind, default=(0.0, 0.0), metavar="SPEED,FROM_DEG",
                   help="steady wind: m/s and compass direction it blows from")
    p.add_argument("--loss", type=_probability, default=0.0, metavar="P", help="datagram loss per direction")
    p.add_argument("--signing-key", metavar="KEY",
                   help="MAVLink 2 signing: 64 hex digits or a passphrase (SHA-256, as MAVProxy)")
    p.add_argument("--home", type=_home, default=None, metavar="LAT,LON[,ALT]",
                   help="home of every vehicle, ALT in metres above sea level (without ALT: 0 m; "
                   "without --home: ArduPilot SITL's CMAC field, 584 m AMSL)")
    p.add_argument("--state-dir", metavar="DIR", help="keep each vehicle's mission and params here")
    p.add_argument("--airborne", action="store_true", help="start in the air, loitering")
    p.add_argument("--boot-s", type=_bounded(float, lambda v: 0 <= v <= 3600, "seconds 0..3600"), default=0.0,
                   metavar="S", help="power on like a real ArduPlane: for S simulated seconds no GPS fix, no "
                   "home, arming refused (pre-arm), and NO_SPACE to MISSION_COUNT in the first quarter "
                   "(default 0: ready at once)")


def run(args: argparse.Namespace) -> int:
    from convoy_mav.sim.fleet import DEFAULT_HOME, Fleet

    home, home_note = DEFAULT_HOME, "ArduPilot SITL's CMAC field, no --home given"
    if args.home is not None:
        # a place without an altitude is at sea level, not at CMAC's 584 m wherever it is
        home = (args.home[0], args.home[1], args.home[2] if len(args.home) == 3 else HOME_ALT_DEFAULT_M)
        home_note = "from --home" if len(args.home) == 3 else \
            f"--home gave no altitude: {HOME_ALT_DEFAULT_M:g} m; give LAT,LON,ALT for another"
    if not args.shared_port and args.port + args.vehicles - 1 > 65535:
        raise ConvoyMavError(f"--port: {args.port} + {args.vehicles} vehicles runs past 65535")
    fleet = Fleet(count=args.vehicles, autopilot=args.autopilot, base_port=args.port,
                  sysid_base=args.sysid_base, home=home, speedup=args.speedup, wind=args.wind,
                  loss=args.loss, signing_key=args.signing_key, state_dir=args.state_dir,
                  shared_port=args.shared_port, airborne=args.airborne, boot_s=args.boot_s)
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with fleet:
            print(f"{args.vehicles} fake {args.autopilot} vehicle(s), speed-up {args.speedup:g}"
                  + (", signed" if args.signing_key else "")
                  + (f", booting for {args.boot_s:g} s (no GPS fix, no home)" if args.boot_s else "") + "; Ctrl-C to stop")
            print(f"home {home[0]:.7f}, {home[1]:.7f}, {home[2]:.1f} m AMSL ({home_note})")
            for fv in fleet.vehicles:
                print(f"sysid {fv.sysid:3d}  {fv.endpoint}   (MAVSDK: udpout://127.0.0.1:{fv.port})")
            sys.stdout.flush()
            while not stop.wait(0.5):
                if fleet.error is not None:
                    raise ConvoyMavError(f"simulator stopped: {fleet.error}")
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    print("stopped")
    return 0
