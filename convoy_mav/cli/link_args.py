"""Options every command that talks to vehicles takes (upload, start): one definition."""

from __future__ import annotations

import argparse


def add_link_arguments(p: argparse.ArgumentParser) -> None:
    """--connect (repeatable), --map and --signing-key."""
    p.add_argument("--connect", action="append", default=[], metavar="URL",
                   help="udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT or /dev/ttyACM0,57600; "
                        "repeat for several links")
    p.add_argument("--map", metavar="NAME=SYSID,...", help="aircraft to system id, overriding plan.json")
    p.add_argument("--signing-key", metavar="KEY",
                   help="MAVLink 2 signing: a passphrase (SHA-256, as MAVProxy) or 64 hex digits")
