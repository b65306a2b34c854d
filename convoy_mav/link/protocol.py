"""The ground side of the MAVLink mission protocol (DG `services/mission.md`) over a `Link`.

Choices (stated, configurable in `Timeouts`):
- Upload: MISSION_COUNT is resent every `count_timeout_s` (0.6 s; the DG default is 1.5 s, but
  then every lost COUNT costs 1.5 s) until the first request. After that the vehicle drives the
  transfer and re-requests by itself (ArduPilot ~1 s, PX4 250 ms); if nothing arrives for the
  retransmission timeout we re-send the last requested item (in case it was lost) and the items
  after it that we already sent, plus one more each time (at most SEND_AHEAD_MAX ahead), in case
  the vehicle's requests were lost: a vehicle takes the item it expects whether or not its request
  got through, and ignores or NACKs any other. On a lossy link this saves most of the vehicle's
  own re-request time (ArduPilot waits about 1 s). After the last item the ACK is awaited through
  the same retries; if it never comes, the verifying download decides. Both MISSION_REQUEST
  (ArduPilot) and MISSION_REQUEST_INT are answered with MISSION_ITEM_INT. A request for an older
  seq than the newest requested is a stale or reordered duplicate and ignored; a repeat of the
  newest within `dup_window_s` is a network duplicate and ignored (real re-requests come
  >= 250 ms apart).
- MISSION_ACK INVALID_SEQUENCE during an upload is not fatal (ArduPilot keeps the transfer open);
  any other non-ACCEPTED ACK raises MissionAckError with its code. An ACCEPTED before every item
  was requested is a stale ACK and ignored.
- Retransmission timeouts adapt to the link: 4 x the smoothed measured exchange time (Karn's
  rule), between 80 ms and the ceilings above (0.3 s upload, 0.25 s download, the DG's plan-item
  value), so a 20 ms loopback ArduPilot is nudged after 80 ms and a slow radio is not flooded.
  An item is given up after `retries` tries AND `patience_s` (5 s) without progress, so a link
  drop shorter than that is ridden out.
- Download: MISSION_REQUEST_LIST, then MISSION_REQUEST_INT per item (several outstanding at once
  for ArduPilot, one at a time for others, see `window`); MISSION_ITEM answers are accepted and
  converted; the final MISSION_ACK is sent three times, since a lost one only delays the vehicle.
- `retries` (default 10) is more than the DG's 5 because convoy-mav is expected to survive 30 %
  loss each way, where one exchange fails half the time: 11 tries fail together with p ~ 5e-4.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

from convoy_mav.link.connection import Link
from convoy_mav.link.errors import CommandError, MissionAckError, MissionTimeoutError
from convoy_mav.missions.items import MISSION_TYPE_MISSION, MissionItem
from convoy_mav.missions.storage import FRAME_ANY, known_differences, rules_for, stored_view

ACCEPTED = 0
SEND_AHEAD_MAX = 4               # upload: items sent unasked beyond the last request, at most
DOWNLOAD_RESTARTS = 6            # download: fresh starts after the vehicle aborted one (PX4)
MISSION_ERROR = 1
FINAL_PROBE_AFTER = 2            # upload: silent timeouts after the last item before probing
INVALID_SEQUENCE = 13
DENIED = 14
OPERATION_CANCELLED = 15
MAV_RESULT_ACCEPTED = 0
MISSION_STATE_NO_MISSION = 1
MISSION_CHECK_S = 4.0            # PX4: how long to wait for the mission check's verdict
MISSION_CHECK_SETTLE_S = 1.0     # ... ignoring MISSION_CURRENT from this soon after the upload
WORDS_LOOKBACK_S = 2.0           # a refusal's STATUSTEXT may come just before its COMMAND_ACK
WORDS_SETTLE_S = 0.2             # ... or just after it
MAV_RESULT_IN_PROGRESS = 5

Progress = Callable[[int, int], None]     # (items done, items total)


@dataclass(frozen=True)
class Timeouts:
    count_timeout_s: float = 0.6       # MISSION_COUNT / REQUEST_LIST / CLEAR_ALL answer
    item_timeout_s: float = 0.3        # upload: silence before we resend (and send ahead)
    download_item_timeout_s: float = 0.25
    retries: int = 10
    patience_s: float = 5.0            # ... and give up on an item only after this long without
                                       # progress (below ArduPilot's 8 s abandon)
    dup_window_s: float = 0.1
    command_timeout_s: float = 1.0


@dataclass(frozen=True)
class UploadResult:
    count: int
    acked: bool            # False: the final MISSION_ACK never came (verify by download decides)
    resent_items: int
    elapsed_s: float


class _Rto:
    """Retransmission timeout from measured exchange times, as TCP computes it (RFC 6298:
    smoothed RTT + 4 x its mean deviation; Karn's rule: only exchanges without a resend are
    sampled), between `floor_s` and `ceiling_s`. A steady link (a loopback ArduPilot answers on its
    next 20 ms tick) is nudged soon after its usual answer time; a jittery radio link gets room."""

    def __init__(self, ceiling_s: float, floor_s: float = 0.05, srtt: float | None = None,
                 rttvar: float | None = None):
        self.ceiling_s, self.floor_s = ceiling_s, floor_s
        self.srtt: float | None = srtt
        self.rttvar: float | None = rttvar if rttvar is not None else (None if srtt is None else srtt / 2)

    def sample(self, rtt_s: float) -> None:
        if self.srtt is None:
            self.srtt, self.rttvar = rtt_s, rtt_s / 2
        else:
            self.rttvar = 0.75 * self.rttvar + 0.25 * abs(self.srtt - rtt_s)
            self.srtt = 0.875 * self.srtt + 0.125 * rtt_s

    @property
    def timeout_s(self) -> float:
        if self.srtt is None:
            return self.ceiling_s
        return min(self.ceiling_s, max(self.floor_s, self.srtt + 4.0 * self.rttvar))


def _item_from_msg(msg) -> MissionItem:
    if msg.get_type() == "MISSION_ITEM":      # legacy float form: degrees
        x = int(round(msg.x * 1e7)) if msg.frame not in (2,) else int(msg.x)
        y = int(round(msg.y * 1e7)) if msg.frame not in (2,) else int(msg.y)
    else:
        x, y = int(msg.x), int(msg.y)
    return MissionItem(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                       autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2,
                       param3=msg.param3, param4=msg.param4, x=x, y=y, z=msg.z,
                       mission_type=getattr(msg, "mission_type", 0))


class MissionClient:
    """Mission upload / download / clear / set-current for one vehicle behind a Link."""

    backend = "pymavlink"

    def __init__(self, link: Link, sysid: int, compid: int = 1, timeouts: Timeouts = Timeouts(),
                 window: int = 1):
        self.link = link
        self.sysid = sysid
        self.compid = compid
        self.t = timeouts
        self.window = max(1, window)
        self._srtt: float | None = None     # smoothed exchange time, carried between transfers
        self._rttvar: float | None = None   # ... and its mean deviation
        self.sent = 0                        # datagrams this client sent (benchmarks count them)

    def _send(self, build) -> None:
        self.sent += 1
        self.link.send(build)

    # -- upload -----------------------------------------------------------------------------
    def upload(self, items: list[MissionItem], progress: Progress | None = None,
               mission_type: int = MISSION_TYPE_MISSION) -> UploadResult:
        items = [it.with_seq(i) for i, it in enumerate(items)]
        n = len(items)
        if n == 0:
            self.clear(mission_type)
            return UploadResult(0, True, 0, 0.0)
        t0 = time.monotonic()
        types = ("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK", "MISSION_COUNT")
        with self.link.subscribe(self.sysid, self.compid, types) as inbox:
            send_count = lambda mav: mav.mission_count_send(self.sysid, self.compid, n, mission_type)  # noqa: E731
            self._send(send_count)
            newest = -1                 # newest seq the vehicle requested
            sent_max = -1               # highest seq we sent
            answered_at = 0.0
            tries = 0
            resent = 0
            denied = None
            last_progress = time.monotonic()
            progress_at = last_progress      # last time the transfer moved forward
            rto = _Rto(self.t.item_timeout_s, srtt=self._srtt, rttvar=self._rttvar)
            count_rto = _Rto(self.t.count_timeout_s, srtt=self._srtt, rttvar=self._rttvar)
            clean = True                # no resend since the last request (Karn's rule)
            final_silent = 0            # silent timeouts after the last item was asked for and sent
            probing = False             # a REQUEST_LIST asks whether the vehicle has finished
            while True:
                self._srtt, self._rttvar = rto.srtt, rto.rttvar
                wait = count_rto.timeout_s if newest < 0 else rto.timeout_s
                msg = inbox.get(max(0.0, last_progress + wait - time.monotonic()))
                if msg is None:
                    tries += 1
                    if newest == n - 1:
                        # the last item was asked for and sent, and no ACK came: either our item or
                        # the ACK was lost. Resend the item (a vehicle that has it ignores it, PX4
                        # re-ACKs) and, from the second silence on, ask for the mission list: a
                        # finished vehicle answers MISSION_COUNT, an ArduPilot still waiting DENIED.
                        # Far quicker than sitting out `retries` timeouts for a lost ACK.
                        final_silent += 1
                        if final_silent > self.t.retries:
                            return UploadResult(n, False, resent, time.monotonic() - t0)
                        clean = False
                        self._send_item(items[n - 1])
                        resent += 1
                        if final_silent >= FINAL_PROBE_AFTER:
                            probing = True
                            self._send(lambda mav: mav.mission_request_list_send(self.sysid, self.compid,
                                                                                 mission_type))
                        last_progress = time.monotonic()
                        continue
                    if tries > self.t.retries and sent_max == n - 1:
                        # every item sent and the tail resent `retries` times with no answer: most
                        # likely the vehicle finished and its ACK was lost (a finished vehicle
                        # ignores further items); the verifying download decides, no need to wait
                        # out the patience
                        return UploadResult(n, False, resent, time.monotonic() - t0)
                    if tries > self.t.retries and time.monotonic() - progress_at > self.t.patience_s:
                        if sent_max == n - 1:
                            # every item sent, no ACK heard: the verifying download decides
                            return UploadResult(n, False, resent, time.monotonic() - t0)
                        if newest < 0 and denied is not None:
                            raise MissionAckError(self.sysid, "upload", denied, None)
                        what = ("MISSION_REQUEST for item 0" if newest < 0
                                else f"MISSION_REQUEST for item {newest + 1}")
                        raise MissionTimeoutError(self.sysid, "upload", what, tries, wait)
                    clean = False
                    if newest < 0:
                        self._send(send_count)
                    else:
                        # either our item or the vehicle's next request was lost: resend the item,
                        # and send the next one too (the vehicle takes the item it expects whether
                        # or not its request got through; an unexpected one it ignores or NACKs)
                        # the vehicle may also be further on (it took items sent ahead and its
                        # requests were lost): each silent timeout sends one more item ahead
                        top = min(n - 1, max(sent_max, newest) + 1, newest + SEND_AHEAD_MAX)
                        for k in range(newest, top + 1):
                            self._send_item(items[k])
                        resent += 1
                        sent_max = max(sent_max, top)
                    last_progress = time.monotonic()
                    continue
                if getattr(msg, "mission_type", 0) != mission_type:
                    continue
                if msg.get_type() == "MISSION_COUNT":
                    if not probing:
                        continue            # an answer to someone else's REQUEST_LIST
                    # finished (its ACK was lost): the verifying download decides. PX4 opened a
                    # download for the probe; an ACK closes it (ArduPilot ignores it)
                    self._send(lambda mav: mav.mission_ack_send(self.sysid, self.compid, ACCEPTED,
                                                                mission_type))
                    return UploadResult(n, False, resent, time.monotonic() - t0)
                if msg.get_type() == "MISSION_ACK":
                    if probing and msg.type == DENIED:
                        continue            # the probe: still receiving our upload
                    if msg.type == ACCEPTED:
                        if sent_max == n - 1:
                            if progress:
                                progress(n, n)
                            return UploadResult(n, True, resent, time.monotonic() - t0)
                        continue            # stale ACK from an earlier transfer
                    if msg.type == INVALID_SEQUENCE:
                        continue            # ArduPilot: not fatal, transfer stays open
                    if newest < 0 and msg.type == OPERATION_CANCELLED:
                        continue            # the end of an earlier transfer, not this one
                    if newest < 0 and msg.type in (DENIED, MISSION_ERROR) and (
                            tries < self.t.retries or time.monotonic() - progress_at < self.t.patience_s):
                        # busy with another transfer (ArduPilot DENIED, PX4 ERROR), or PX4's
                        # "No transfer" ERROR to an item of an earlier, abandoned transfer still on
                        # the way: ask again later. PX4 may be busy with a download of ours whose
                        # final ACKs were all lost: an ACK ends it (ArduPilot ignores one)
                        if msg.type == MISSION_ERROR and denied is None:
                            self._send(lambda mav: mav.mission_ack_send(self.sysid, self.compid, ACCEPTED,
                                                                        mission_type))
                        denied = msg.type
                        continue
                    if msg.type == MISSION_ERROR and sent_max == n - 1 and newest >= 0:
                        # PX4 finished on items we sent ahead (its ACK lost) and calls a resent
                        # item "No transfer": the verifying download decides
                        return UploadResult(n, False, resent, time.monotonic() - t0)
                    raise MissionAckError(self.sysid, "upload", msg.type, newest)
                seq = msg.seq
                if seq >= n or seq < newest or (newest < 0 and seq != 0) or seq > max(newest, sent_max) + 1:
                    continue                # stale, reordered, or nonsense
                now = time.monotonic()
                if seq == newest and now - answered_at < self.t.dup_window_s:
                    continue                # network duplicate of a request just answered
                if seq == newest:
                    resent += 1
                if clean and seq == newest + 1:
                    rto.sample(now - answered_at if newest >= 0 else now - t0)
                clean = seq != newest
                self._send_item(items[seq])
                if progress and seq > newest:
                    progress(seq, n)
                if seq > newest:
                    progress_at = now
                newest = seq
                sent_max = max(sent_max, seq)
                answered_at = now
                tries = 0
                last_progress = now

    def _send_item(self, it: MissionItem) -> None:
        self._send(lambda mav: mav.mission_item_int_send(
            self.sysid, self.compid, it.seq, it.frame, it.command, it.current, it.autocontinue,
            it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, it.mission_type))

    # -- download ---------------------------------------------------------------------------
    def download(self, progress: Progress | None = None,
                 mission_type: int = MISSION_TYPE_MISSION) -> list[MissionItem]:
        """The vehicle's mission. PX4 aborts a download with MAV_MISSION_ERROR when a request
        arrives out of order (a network duplicate or reordering: "Req. WP was unexpected"); the
        download then starts again, up to DOWNLOAD_RESTARTS times."""
        for restart in range(DOWNLOAD_RESTARTS + 1):
            try:
                return self._download_once(progress, mission_type)
            except MissionAckError as exc:
                if exc.code != MISSION_ERROR or exc.seq is None or restart == DOWNLOAD_RESTARTS:
                    raise
        raise AssertionError("unreachable")

    def _download_once(self, progress: Progress | None, mission_type: int) -> list[MissionItem]:
        with self.link.subscribe(self.sysid, self.compid,
                                 ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK")) as inbox:
            req_list = lambda mav: mav.mission_request_list_send(self.sysid, self.compid, mission_type)  # noqa: E731
            count = None
            denied = None
            list_rto = _Rto(self.t.count_timeout_s, srtt=self._srtt, rttvar=self._rttvar)
            started = time.monotonic()
            tries = 0
            while time.monotonic() - started <= self.t.patience_s or tries <= self.t.retries:
                tries += 1
                self._send(req_list)
                deadline = time.monotonic() + list_rto.timeout_s
                while count is None:
                    msg = inbox.get(deadline - time.monotonic())
                    if msg is None:
                        break
                    if getattr(msg, "mission_type", 0) != mission_type:
                        continue
                    if msg.get_type() == "MISSION_COUNT":
                        count = msg.count
                    elif msg.get_type() == "MISSION_ACK" and msg.type in (DENIED, 1):
                        denied = msg.type   # busy with another transfer (PX4 says ERROR): retry
                    elif msg.get_type() == "MISSION_ACK" and msg.type not in (ACCEPTED, OPERATION_CANCELLED):
                        raise MissionAckError(self.sysid, "download", msg.type)
                if count is not None:
                    break
            if count is None:
                if denied is not None:
                    raise MissionAckError(self.sysid, "download", denied)
                raise MissionTimeoutError(self.sysid, "download", "MISSION_COUNT", tries,
                                          list_rto.timeout_s)
            got = self._download_items(inbox, count, mission_type, progress)
            for _ in range(3):
                self._send(lambda mav: mav.mission_ack_send(self.sysid, self.compid, ACCEPTED,
                                                                mission_type))
            return got

    def _download_items(self, inbox, count: int, mission_type: int, progress: Progress | None
                        ) -> list[MissionItem]:
        """REQUEST_INT each item; up to `self.window` requests outstanding (1 = one at a time,
        which PX4's stateful download needs; ArduPilot answers each request on its own, so it
        is asked several ahead, as MAVProxy does)."""
        got: dict[int, MissionItem] = {}
        sent_at: dict[int, float] = {}
        tries: dict[int, int] = {}
        first_at: dict[int, float] = {}
        next_seq = 0
        rto = _Rto(self.t.download_item_timeout_s, srtt=self._srtt, rttvar=self._rttvar)
        while len(got) < count:
            now = time.monotonic()
            while len(sent_at) < self.window and next_seq < count:
                sent_at[next_seq] = first_at[next_seq] = now
                tries[next_seq] = 1
                self._request_item(next_seq, mission_type)
                next_seq += 1
            for seq, t in list(sent_at.items()):
                if now - t >= rto.timeout_s:
                    if tries[seq] > self.t.retries and now - first_at[seq] > self.t.patience_s:
                        raise MissionTimeoutError(self.sysid, "download", f"MISSION_ITEM_INT {seq}",
                                                  tries[seq], rto.timeout_s)
                    tries[seq] += 1
                    sent_at[seq] = now
                    self._request_item(seq, mission_type)
            wait = min(sent_at.values()) + rto.timeout_s - time.monotonic()
            msg = inbox.get(max(0.0, wait))
            if msg is None or getattr(msg, "mission_type", 0) != mission_type:
                continue
            mt = msg.get_type()
            if mt in ("MISSION_ITEM_INT", "MISSION_ITEM") and msg.seq in sent_at:
                if tries[msg.seq] == 1:
                    rto.sample(time.monotonic() - sent_at[msg.seq])
                got[msg.seq] = _item_from_msg(msg)
                del sent_at[msg.seq]
                if progress:
                    progress(len(got), count)
            elif mt == "MISSION_ACK" and msg.type not in (ACCEPTED, INVALID_SEQUENCE, OPERATION_CANCELLED,
                                                          DENIED):
                raise MissionAckError(self.sysid, "download", msg.type, min(sent_at, default=None))
        self._srtt, self._rttvar = rto.srtt, rto.rttvar
        return [got[i] for i in range(count)]

    def _request_item(self, seq: int, mission_type: int) -> None:
        self._send(lambda mav: mav.mission_request_int_send(self.sysid, self.compid, seq, mission_type))

    # -- clear / set current ----------------------------------------------------------------
    def clear(self, mission_type: int = MISSION_TYPE_MISSION) -> None:
        with self.link.subscribe(self.sysid, self.compid, ("MISSION_ACK",)) as inbox:
            for _ in range(self.t.retries + 1):
                self._send(lambda mav: mav.mission_clear_all_send(self.sysid, self.compid, mission_type))
                deadline = time.monotonic() + self.t.count_timeout_s
                while True:
                    msg = inbox.get(deadline - time.monotonic())
                    if msg is None:
                        break
                    if getattr(msg, "mission_type", 0) not in (mission_type, 255):
                        continue
                    if msg.type == ACCEPTED:
                        return
                    raise MissionAckError(self.sysid, "clear", msg.type)
        raise MissionTimeoutError(self.sysid, "clear", "MISSION_ACK", self.t.retries + 1,
                                  self.t.count_timeout_s)

    def set_current(self, seq: int) -> None:
        """MISSION_SET_CURRENT; success is a MISSION_CURRENT with that seq (there is no ACK)."""
        with self.link.subscribe(self.sysid, self.compid, ("MISSION_CURRENT",)) as inbox:
            for _ in range(self.t.retries + 1):
                self._send(lambda mav: mav.mission_set_current_send(self.sysid, self.compid, seq))
                deadline = time.monotonic() + self.t.count_timeout_s
                while True:
                    msg = inbox.get(deadline - time.monotonic())
                    if msg is None:
                        break
                    if msg.seq == seq:
                        return
        raise MissionTimeoutError(self.sysid, "set-current", f"MISSION_CURRENT seq {seq}",
                                  self.t.retries + 1, self.t.count_timeout_s)

    # -- commands ---------------------------------------------------------------------------
    def command(self, command: int, params: tuple[float, ...] = (), name: str | None = None,
                retries: int | None = None) -> int:
        """COMMAND_LONG with retransmission (confirmation counts up); returns MAV_RESULT,
        raising CommandError if refused or never acknowledged."""
        p = list(params) + [0.0] * (7 - len(params))
        name = name or f"MAV_CMD {command}"
        retries = self.t.retries if retries is None else retries
        asked_at = time.monotonic()
        with self.link.subscribe(self.sysid, self.compid, ("COMMAND_ACK",)) as inbox:
            for confirmation in range(retries + 1):
                self._send(lambda mav, c=confirmation: mav.command_long_send(
                    self.sysid, self.compid, command, min(c, 255), *p))
                deadline = time.monotonic() + self.t.command_timeout_s
                while True:
                    msg = inbox.get(deadline - time.monotonic())
                    if msg is None:
                        break
                    if msg.command != command:
                        continue
                    if msg.result == MAV_RESULT_IN_PROGRESS:
                        deadline = time.monotonic() + self.t.command_timeout_s
                        continue
                    if msg.result != MAV_RESULT_ACCEPTED:
                        raise CommandError(self.sysid, name, msg.result, self.vehicle_words(asked_at))
                    return msg.result
        raise CommandError(self.sysid, name, None, f"{retries + 1} tries of {self.t.command_timeout_s:g} s")

    def vehicle_words(self, since_s: float, lookback_s: float = WORDS_LOOKBACK_S,
                      settle_s: float = WORDS_SETTLE_S) -> str:
        """What the vehicle said (STATUSTEXT / PX4 EVENT, warning or worse) from lookback_s before
        `since_s` on, after waiting settle_s for texts sent just after a refusal: '' if nothing."""
        if settle_s > 0:
            time.sleep(settle_s)
        said = self.link.words(self.sysid, since_s - lookback_s) if hasattr(self.link, "words") else []
        return "vehicle says: " + " | ".join(f'"{t}"' for t in said[-4:]) if said else ""

    def mission_check(self, count: int, since_s: float, timeout_s: float = MISSION_CHECK_S) -> str | None:
        """PX4: wait for MISSION_CURRENT after an upload of `count` items and return why the
        vehicle refuses the mission (its feasibility check: mission_state NO_MISSION with items
        stored, mavlink_mission.cpp update_mission_state), or None if it takes it or does not
        say. The navigator checks a new mission within a few hundred milliseconds; samples
        from the first MISSION_CHECK_SETTLE_S after the upload may still describe the old one."""
        deadline = time.monotonic() + timeout_s
        settle = since_s + MISSION_CHECK_SETTLE_S
        with self.link.subscribe(self.sysid, None, ("MISSION_CURRENT",)) as inbox:
            while time.monotonic() < deadline:
                msg = inbox.get(deadline - time.monotonic())
                if msg is None:
                    break
                if time.monotonic() < settle or getattr(msg, "total", None) != count \
                        or not hasattr(msg, "mission_state"):
                    continue
                if msg.mission_state == MISSION_STATE_NO_MISSION:
                    words = [w for w in (self.link.words(self.sysid, since_s - 1.0) if hasattr(self.link, "words")
                                         else []) if "ission" in w]
                    return ("mission refused by the vehicle's mission check (MISSION_CURRENT "
                            "mission_state NO_MISSION with the mission stored)"
                            + ("; vehicle says: " + " | ".join(f'"{w}"' for w in words[-3:]) if words else ""))
                return None
        return None

    def request_message(self, mtype: str, msg_id: int, timeout_s: float = 3.0):
        """MAV_CMD_REQUEST_MESSAGE (512) for one message; falls back to the cached one."""
        with self.link.subscribe(self.sysid, None, (mtype,)) as inbox:
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                self._send(lambda mav: mav.command_long_send(
                    self.sysid, self.compid, 512, 0, msg_id, 0, 0, 0, 0, 0, 0))
                msg = inbox.get(min(0.25, deadline - time.monotonic()))   # 4 Hz: a lost request costs little
                if msg is not None:
                    return msg
        return self.link.latest(self.sysid, mtype)


def ardupilot_view(it: MissionItem) -> MissionItem:
    """`it` as ArduPlane hands it back (convoy_mav.missions.storage.ARDUPILOT)."""
    return stored_view("ardupilot", it)


def same_mission(sent: list[MissionItem], got: list[MissionItem], autopilot: str) -> str | None:
    """None if `got` (downloaded) holds `sent`, else a one-line reason naming the first item
    that differs. Each sent item is put through its autopilot's storage rules
    (convoy_mav.missions.storage) and compared with what came back: a field the autopilot is
    known to drop, round or rewrite is compared as it stores it, anything else must match.
    ArduPilot's home slot (seq 0) reads back as its own home: only its presence is compared."""
    if len(sent) != len(got):
        return f"vehicle holds {len(got)} items, expected {len(sent)}"
    rules = rules_for(autopilot)
    for a, b in zip(sent, got):
        if rules.home_seq is not None and a.seq == rules.home_seq:
            continue
        a2, b2 = stored_view(autopilot, a), b
        if a2.frame == FRAME_ANY:
            a2, b2 = replace(a2, frame=0), replace(b2, frame=0)
        if not a2.same_as(b2, param_tol=1e-3, z_tol_m=0.011):
            changed = known_differences(autopilot, a.command)
            rule = f" ({autopilot} storage rules applied: {', '.join(changed)})" if changed else ""
            return (f"item {a.seq} differs: sent cmd {a.command} frame {a.frame} "
                    f"p=({_f(a.param1)},{_f(a.param2)},{_f(a.param3)},{_f(a.param4)}) x={a.x} y={a.y} z={a.z:g}; "
                    f"got cmd {b.command} frame {b.frame} p=({_f(b.param1)},{_f(b.param2)},{_f(b.param3)},"
                    f"{_f(b.param4)}) x={b.x} y={b.y} z={b.z:g}{rule}")
    return None


def _f(v: float) -> str:
    return "nan" if math.isnan(v) else f"{v:g}"
