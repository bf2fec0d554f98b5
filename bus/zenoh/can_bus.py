"""``hil_zenoh``: a python-can interface carrying CAN frames over Zenoh.

Registered through the ``can.interface`` entry point. With its defaults it behaves like any
python-can interface: ``can.Bus(interface="hil_zenoh", channel="left_leg")`` opened twice,
in one program or in two programs on one machine, gives two buses that hear each other;
``send`` delivers at once; received messages carry their reception time (``time.time()``).

Settings (keyword arguments, or python-can's config file and ``CAN_CONFIG``; parsed and
checked by :mod:`bus.zenoh.can_config`, which also says how environment variables apply):

* ``channel``: the bus name; a bus publishes on ``hil/<robot>/can/<channel>/<side>`` and
  hears every side of its channel (``hil/<robot>/can/<channel>/*``);
* ``side`` (``HIL_ZENOH_SIDE``, default ``pc``): who sends on this bus, ``pc`` (a
  controller: the project's PC, or any program of the user's) or ``boards`` (a board host:
  the emulator's own, which set it). Buses of either side hear each other alike; the keys
  differ so that Zenoh's access control can let only the PC command the boards and only
  the boards send STATUS (:mod:`bus.zenoh.security`);
* ``endpoint`` (``HIL_ZENOH_ENDPOINT``, default ``tcp/127.0.0.1:7447``): where buses meet —
  the first bus of the machine listens there, later ones connect (:mod:`bus.zenoh.rendezvous`).
  Across hosts set it to ``tcp/<address of one host>:7447`` on every host; ``none``: a
  session private to the process;
* ``connect``, ``listen`` (``HIL_ZENOH_CONNECT``, ``HIL_ZENOH_LISTEN``; comma-separated
  endpoints): explicit Zenoh endpoints instead of the rendezvous (e.g. the emulator's, or a
  router's); ``mode`` (``HIL_ZENOH_MODE``): ``peer`` (default) or ``client``;
* ``robot`` (default ``rig``), ``node`` (this bus's unique sender name; default
  host-pid-counter), ``fd`` (CAN FD bus, default true: FD frames are refused on a classic
  bus), ``receive_own_messages`` (default false), ``max_queue`` (receive queue bound: the
  oldest frames are dropped and counted in ``rx_overflow``; default none: unbounded);
* ``batch`` (default false): ``send`` only buffers and :meth:`ZenohCanBus.flush_batch`
  publishes the buffer as ONE sample (an empty batch too: it tells the peers the sender
  finished that tick); batch ``k`` of a node (``k`` = flushes before it) is what
  :meth:`ZenohCanBus.wait_for_batches` waits for. Without batching every ``send`` is one
  sample (batch seqs count them);
* ``preserve_timestamps`` (default false): simulated time. Sent frames carry
  ``msg.timestamp`` (exactly: ``round(msg.timestamp * 1e9)`` ns) and received frames keep
  their sender's timestamp. By default a sender stamps its wall-clock send time and a
  receiver its reception time (when the sample is decoded);
* ``polled`` (default false): decode received batches in the thread that reads the bus (no
  receive thread: faster; one reading thread at a time, and the bus must be read regularly:
  a full queue of undecoded samples blocks the session); else in Zenoh's callback thread;
  ``express`` (default false): true writes each sample to the link in the sending thread
  instead of queueing it for Zenoh's own (dearer per put, the same round trip:
  docs/design-notes.md);
* Python only: ``session`` (an open ``zenoh.Session`` to use, not closed by
  :meth:`~ZenohCanBus.shutdown`) or ``zenoh_config`` (a :class:`~bus.config.ZenohConfig`).

A bus opens or shares (:func:`bus.zenoh.rendezvous.acquire`) one session per distinct
setting in its process, and waits until it knows the buses already on its channel, so a
frame sent at once reaches them. A frame sent before a later peer's subscription has
arrived is lost for that peer, as on a real bus for a node not yet connected: the project's
nodes call :meth:`ZenohCanBus.wait_for_nodes` (liveliness tokens, one per node and bus) with
their peers' names before the first flush. The emulator's own nodes pass ``batch=True,
preserve_timestamps=True`` and their side (:func:`bus.can.transports.open_can_bus`); the
external PC's gateway is the ``boards`` side of the buses outside programs join.

Besides python-can's API, the raw path of :class:`bus.can.endpoint.CanEndpoint` (as on the
``memory`` bus): :meth:`ZenohCanBus.send_frames` adds ``(timestamp s, id, data, fd)``
records and :meth:`ZenohCanBus.drain_frames` returns received plain data frames as such
records, so the endpoint builds no :class:`can.Message` per frame. The paths mix freely,
on the same wire format (:mod:`bus.can.wire`: compact binary, never pickle). Receiving is
:mod:`bus.zenoh.can_rx`; nothing is dropped silently.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import socket
import threading
import time
import weakref
from collections.abc import Iterable
from typing import Any

import can
import zenoh

from bus import keys
from bus.can.message import RawFrame
from bus.can.wire import encode_batch, encode_frame, encode_one, encode_records, record_message
from bus.config import ZenohConfig
from bus.errors import ConfigError, PeerTimeoutError, TransportError
from bus.zenoh import rendezvous
from bus.zenoh.can_config import (
    BusSettings,
    HilZenohConfigError,
    HilZenohOpenError,
    parse_settings,
)
from bus.zenoh.can_rx import BatchReceiver
from bus.zenoh.session import open_session

JOIN_TIMEOUT_S = 1.0
"""How long a new bus waits to learn of the buses already on its channel."""

_counter = itertools.count()
_OPEN: weakref.WeakSet[ZenohCanBus] = weakref.WeakSet()  # this process's buses not shut down


def shutdown_open_buses() -> int:
    """Shut down every :class:`ZenohCanBus` of this process that is still open; returns how
    many. A node calls it before closing its session: a receive callback must never run into
    interpreter teardown (a Zenoh thread entering Python then aborted a node here)."""
    buses = list(_OPEN)
    for b in buses:
        b.shutdown()
    return len(buses)


def _acquire_session(s: BusSettings, zenoh_config: ZenohConfig | None) -> zenoh.Session:
    """This process's shared session for the settings (see :mod:`bus.zenoh.rendezvous`)."""
    if zenoh_config is None and s.endpoint is not None:
        ep, mode = s.endpoint, s.mode
        return rendezvous.acquire(
            ("rendezvous", ep, mode), lambda: rendezvous.open_rendezvous(ep, mode)
        )
    zc = zenoh_config or ZenohConfig(mode=s.mode, listen=s.listen, connect=s.connect)  # type: ignore[arg-type]
    return rendezvous.acquire(("config", zc.mode, zc.listen, zc.connect), lambda: open_session(zc))


class ZenohCanBus(can.BusABC):
    """One CAN bus shared over Zenoh by every node that opens the same ``channel``; the
    settings are those of the module doc."""

    def __init__(
        self,
        channel: Any = None,
        can_filters: can.typechecking.CanFilters | None = None,
        *,
        session: zenoh.Session | None = None,
        zenoh_config: ZenohConfig | None = None,
        **settings: Any,
    ) -> None:
        if channel is None or channel == "":
            raise HilZenohConfigError(
                "hil_zenoh needs a channel: the CAN bus name, e.g. channel='left_leg'"
            )
        own = session is None and zenoh_config is None
        s = parse_settings(settings, None if own else {})
        self.channel = str(channel)
        self.robot = s.robot
        self.node = s.node or f"{socket.gethostname()}-{os.getpid()}-{next(_counter)}"
        self._name = self.node.encode()
        self.side = s.side
        try:
            self.key = keys.can(s.robot, self.channel)
            self.tx_key = keys.can_side(s.robot, self.channel, s.side)
            rx_key = keys.can_side(s.robot, self.channel, "*")
            token_key = keys.can_node(s.robot, self.channel, self.node)  # validates the name
        except ConfigError as e:
            raise HilZenohConfigError(f"hil_zenoh: {e}") from e
        self._fd = s.fd
        self._can_protocol = can.CanProtocol.CAN_FD if s.fd else can.CanProtocol.CAN_20
        self._batch = s.batch
        self.receive_own_messages = s.receive_own_messages
        self.preserve_timestamps = s.preserve_timestamps
        self.channel_info = f"hil_zenoh {self.tx_key} as {self.node}"
        self._shared = session is None
        if session is None:
            try:
                session = _acquire_session(s, zenoh_config)
            except ConfigError as e:
                raise HilZenohConfigError(f"hil_zenoh channel {self.channel!r}: {e}") from e
            except TransportError as e:
                raise HilZenohOpenError(f"hil_zenoh channel {self.channel!r}: {e}") from e
        self.session = session
        self._cond = threading.Condition()  # guards peers
        self._tx: list[bytes] = []
        self._own: list[can.Message | RawFrame] = []
        self.peers: set[str] = set()  # other nodes on this bus, from liveliness tokens
        self.batch_seq = 0  # number of flushes so far = seq of the next batch
        self.frames_sent = 0
        try:
            self._pub = session.declare_publisher(
                self.tx_key,
                congestion_control=zenoh.CongestionControl.BLOCK,
                express=s.express,
                allowed_destination=zenoh.Locality.REMOTE,  # this session's: BatchReceiver.fan_out
            )
            self._in = BatchReceiver(
                session, rx_key, self.node, self.channel, polled=s.polled,
                max_queue=s.max_queue, stamp_rx=not s.preserve_timestamps,
            )  # fmt: skip
            # declared after the data subscriber: a peer that sees this token has seen it
            self._token = session.liveliness().declare_token(token_key)
            self._live = session.liveliness().declare_subscriber(
                f"{self.key}/nodes/*", self._on_liveliness, history=True
            )
            if self._shared:
                self._join(JOIN_TIMEOUT_S)
        except Exception:
            if self._shared:
                rendezvous.release(session)
            raise
        super().__init__(channel, can_filters=can_filters)
        _OPEN.add(self)

    def _join(self, timeout_s: float) -> None:
        """Wait (at most ``timeout_s``) until every bus already on the channel is known."""
        info = self.session.info
        if not info.peers_zid() and not info.routers_zid():
            return  # alone, or only buses of this session: they hear each other at once
        replies = self.session.liveliness().get(f"{self.key}/nodes/*", timeout=timeout_s)
        there = {keys.last_segment(str(r.ok.key_expr)) for r in replies if r.ok is not None}
        with contextlib.suppress(PeerTimeoutError):
            self.wait_for_nodes(there, timeout_s)

    # ------------------------------------------------------------------ sending

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self._is_shutdown:
            raise can.CanOperationError(f"{self.channel_info}: bus is shut down")
        if msg.is_fd and not self._fd:
            raise can.CanOperationError(f"{self.channel_info}: FD frame on a classic CAN bus")
        ts = round(msg.timestamp * 1e9) if self.preserve_timestamps else time.time_ns()
        self.frames_sent += 1
        if self._batch or self.receive_own_messages:
            self._tx.append(encode_frame(msg, ts))
            if self.receive_own_messages:
                self._own.append(_copy(msg, ts, self.channel))
            if not self._batch:
                self.flush_batch()
            return
        seq = self.batch_seq  # one frame, one sample: flush_batch's work, lean
        payload = encode_one(self._name, seq, msg, ts)
        self._pub.put(payload)
        self._in.fan_out(payload)
        self.batch_seq = seq + 1

    def send_frames(self, frames: list[RawFrame]) -> None:
        """Add ``(timestamp s, id, data, fd)`` records (:data:`~bus.can.message.RawFrame`:
        11-bit data frames, BRS = FD; ``data`` bytes) to the batch, in order: the frames
        ``send(data_message(id, data, fd, timestamp))`` would add, without the messages."""
        if self._is_shutdown:
            raise can.CanOperationError(f"{self.channel_info}: bus is shut down")
        if not self._fd and any(f[3] for f in frames):
            raise can.CanOperationError(f"{self.channel_info}: FD frame on a classic CAN bus")
        now_ns = None if self.preserve_timestamps else time.time_ns()
        encoded = encode_records(frames, now_ns)
        own = (
            [
                (_ns_s(ts) if now_ns is None else now_ns / 1e9, aid, d, fd)
                for ts, aid, d, fd in frames
            ]
            if self.receive_own_messages
            else []
        )
        if self._batch:
            self._tx.extend(encoded)
            self._own.extend(own)
            self.frames_sent += len(encoded)
            return
        for i, frame in enumerate(encoded):  # every frame on its own
            self._tx.append(frame)
            if own:
                self._own.append(own[i])
            self.frames_sent += 1
            self.flush_batch()

    def flush_batch(self) -> int:
        """Publish the buffered frames as one sample (also when empty); returns its seq."""
        seq = self.batch_seq
        payload = encode_batch(self.node, seq, self._tx)
        self._pub.put(payload)  # to other sessions
        self._in.fan_out(payload)  # to this session's other buses of the channel
        self._tx = []
        self.batch_seq = seq + 1
        if self._own:  # own records become messages only when read as messages
            self._in.deliver(self._own)
            self._own = []
        return seq

    def flush_tx_buffer(self) -> None:
        """Discard frames not yet flushed (python-can semantics of this method)."""
        self._tx = []
        self._own = []

    # ------------------------------------------------------------------ receiving

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        msg = self._in.pop(timeout, lambda: self._is_shutdown)
        if msg is None and self._is_shutdown:
            raise can.CanOperationError(f"{self.channel_info}: bus is shut down")
        return msg, False

    def drain_received(self) -> list[can.Message]:
        """Every frame received and not yet read, in order (filters applied)."""
        out = self._in.drain()
        if self._filters is not None:
            out = [m for m in out if self._matches_filters(m)]
        return out

    def drain_frames(self) -> list[can.Message | RawFrame]:
        """Every frame received and not yet read, in order (filters applied): a
        ``(timestamp s, id, data, fd)`` record for each plain 11-bit data frame with BRS = FD
        and no ESI, a :class:`can.Message` for the rest (the raw path, see the module doc)."""
        out = self._in.drain_raw()
        if self._filters is not None:
            ch = self.channel
            out = [
                f
                for f in out
                if self._matches_filters(record_message(f, ch) if isinstance(f, tuple) else f)
            ]
        return out

    @property
    def pending(self) -> int:
        """Frames received and not yet read."""
        self._in.pump(0.0)
        return len(self._in.rx)

    @property
    def last_batch_seq(self) -> dict[str, int]:
        """The seq of the last batch received from each other node."""
        return self._in.last_batch_seq

    def wait_for_batches(self, senders: Iterable[str], seq: int, timeout_s: float) -> None:
        """Block until every node in ``senders`` has delivered a batch with seq ≥ ``seq``.

        Raises PeerTimeoutError naming the missing peers and their last seq.
        """
        want = list(senders)
        seqs = self._in.last_batch_seq

        def done() -> bool:
            return all(seqs.get(s, -1) >= seq for s in want)

        if self._in.wait_until(done, timeout_s):
            return
        with self._in.lock:
            last = {s: seqs.get(s) for s in want}
        missing = {s: v for s, v in last.items() if v is None or v < seq}
        raise PeerTimeoutError(
            f"CAN bus '{self.channel}' ({self.key}): no batch {seq} within {timeout_s:g} s from "
            + ", ".join(f"'{s}' (last {'none' if v is None else v})" for s, v in missing.items())
            + "; check that those node processes are running and connected"
        )

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        node = keys.last_segment(str(sample.key_expr))
        if node == self.node:
            return
        with self._cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self.peers.add(node)
            else:
                self.peers.discard(node)
            self._cond.notify_all()

    def wait_for_nodes(self, nodes: Iterable[str], timeout_s: float = 10.0) -> None:
        """Block until every node in ``nodes`` is on this bus. Call it before the first
        flush: a batch published before a peer's subscription has arrived is lost."""
        want = set(nodes) - {self.node}
        with self._cond:
            if self._cond.wait_for(lambda: want <= self.peers, timeout_s):
                return
            missing = sorted(want - self.peers)
        raise PeerTimeoutError(
            f"CAN bus '{self.channel}' ({self.key}): node(s) {', '.join(missing)} not present "
            f"after {timeout_s:g} s; check that they run and their Zenoh endpoints connect"
        )

    def stats(self) -> dict[str, int]:
        rx = self._in.stats()
        return {"frames_sent": self.frames_sent, "batches_sent": self.batch_seq, **rx}

    def shutdown(self) -> None:
        if self._is_shutdown:
            return
        _OPEN.discard(self)
        super().shutdown()
        with self._cond:
            self._cond.notify_all()
        self._in.close()
        for entity in (self._live, self._token, self._pub):
            with contextlib.suppress(Exception):  # the session may be closed already
                entity.undeclare()
        if self._shared:
            rendezvous.release(self.session)


def _ns_s(ts: float) -> float:
    """A timestamp as it comes back from the wire (whole ns)."""
    return round(ts * 1e9) / 1e9


def _copy(msg: can.Message, ts_ns: int, channel: Any) -> can.Message:
    return can.Message(
        timestamp=ts_ns / 1e9,
        arbitration_id=msg.arbitration_id,
        is_extended_id=msg.is_extended_id,
        is_remote_frame=msg.is_remote_frame,
        is_error_frame=msg.is_error_frame,
        channel=channel,
        dlc=msg.dlc,
        data=bytes(msg.data),
        is_fd=msg.is_fd,
        is_rx=True,
        bitrate_switch=msg.bitrate_switch,
        error_state_indicator=msg.error_state_indicator,
    )
