"""A vehicle whose TCP end goes away for good (a SITL killed mid-flight, issue 18's aircraft
taken out): the link says nothing on stdout, does not spin, and closes cleanly."""

from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import common as mavlink2

from convoy_mav.link.connection import Link


def test_a_closed_tcp_peer_is_quiet_and_does_not_spin(capfd):
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    port = srv.getsockname()[1]
    link = Link(f"tcp:127.0.0.1:{port}")
    try:
        peer, _ = srv.accept()
        mav = mavlink2.MAVLink(None, srcSystem=7, srcComponent=1)
        peer.sendall(mav.heartbeat_encode(1, 3, 0, 0, 0).pack(mav))
        deadline = time.monotonic() + 3.0
        while link.received == 0 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert link.received == 1
        peer.close()
        srv.close()                     # gone for good: nobody to reconnect to
        t_cpu = time.process_time()
        time.sleep(1.5)
        assert time.process_time() - t_cpu < 0.5      # the reader waits, it does not spin
    finally:
        link.close()
    out = capfd.readouterr().out
    assert "EOF on TCP socket" not in out and out.count("\n") <= 1, out
