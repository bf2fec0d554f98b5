"""``hil_zenoh``: a python-can interface carrying CAN frames over Zenoh.

Registered through the ``can.interface`` entry point, so that
``can.Bus(interface="hil_zenoh", channel="left_leg", robot="rig", node="pc", connect=...)``
gives boards and PC in different processes, containers or hosts one shared bus where the
kernel has no SocketCAN.

Frames are batched: :meth:`ZenohCanBus.send` buffers, :meth:`ZenohCanBus.flush_batch`
publishes the buffer as ONE sample on ``hil/<robot>/can/<channel>`` (an empty batch too: it
tells the peers the sender finished that tick). Batch ``k`` of a node (``k`` = number of
flushes before it) is what :meth:`ZenohCanBus.wait_for_batches` waits for. Pass
``batch=False`` to publish every frame on its own (plain python-can semantics).

Start-up: a batch published before a peer's subscription has reached this session is lost,
so call :meth:`ZenohCanBus.wait_for_nodes` (liveliness tokens, one per node and bus) with
the peers' node names before the first flush.

Besides python-can's API, the raw path of :class:`bus.can.endpoint.CanEndpoint` (as on the
``memory`` bus): :meth:`ZenohCanBus.send_frames` adds ``(timestamp s, id, data, fd)``
records to the batch and :meth:`ZenohCanBus.drain_frames` returns received plain data
frames as such records, so the endpoint builds no :class:`can.Message` per frame. The paths
mix freely, on the same wire format.

Payloads use the compact binary format of :mod:`bus.can.wire` (never pickle).

Received messages carry the sender's timestamp (``msg.timestamp = ns / 1e9``; the sender
sends ``round(msg.timestamp * 1e9)``, so simulated times survive exactly). Receiving
(:mod:`bus.zenoh.can_rx`) runs in a Zenoh callback, or with ``polled=True`` in the thread
that reads the bus (no receive thread: faster; one reading thread at a time); frames go to
an unbounded-by-default queue; with ``max_queue`` set, the oldest frames are dropped and
counted in ``rx_overflow`` — nothing is dropped silently.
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
from bus.can.wire import encode_batch, encode_frame, encode_records, record_message
from bus.config import ZenohConfig
from bus.errors import PeerTimeoutError
from bus.zenoh.can_rx import BatchReceiver
from bus.zenoh.session import close_session, open_session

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


def _endpoints(value: str | Iterable[str] | None) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, str):
        return tuple(e.strip() for e in value.split(",") if e.strip())
    return tuple(value)


class ZenohCanBus(can.BusABC):
    """One CAN bus shared over Zenoh by every node that opens the same ``channel``.

    :param channel: bus name (the key is ``hil/<robot>/can/<channel>``)
    :param robot: robot name of the key space
    :param node: this sender's unique name on the bus (default: host-pid-counter)
    :param session: an open ``zenoh.Session`` to share (not closed by :meth:`shutdown`);
        otherwise a session of its own is opened from ``zenoh_config`` or
        ``mode``/``listen``/``connect`` (endpoint lists or comma-separated strings)
    :param fd: CAN FD bus (FD frames are refused on a classic bus)
    :param batch: buffer frames until :meth:`flush_batch` (default) or publish each at once
    :param receive_own_messages: also receive this node's own frames (looped back locally)
    :param preserve_timestamps: carry ``msg.timestamp`` (default) or stamp with wall time
    :param max_queue: receive queue bound (oldest dropped and counted); None: unbounded
    :param express: send each sample at once instead of letting Zenoh batch (lower latency)
    :param polled: decode received batches in the reading thread instead of a callback
    """

    def __init__(
        self,
        channel: Any,
        can_filters: can.typechecking.CanFilters | None = None,
        *,
        robot: str = "rig",
        node: str | None = None,
        session: zenoh.Session | None = None,
        zenoh_config: ZenohConfig | None = None,
        mode: str = "peer",
        listen: str | Iterable[str] | None = None,
        connect: str | Iterable[str] | None = None,
        fd: bool = True,
        batch: bool = True,
        receive_own_messages: bool = False,
        preserve_timestamps: bool = True,
        max_queue: int | None = None,
        express: bool = True,
        polled: bool = False,
        **kwargs: Any,
    ) -> None:
        self.channel = str(channel)
        self.robot = robot
        self.node = node or f"{socket.gethostname()}-{os.getpid()}-{next(_counter)}"
        self.key = keys.can(robot, self.channel)
        token_key = keys.can_node(robot, self.channel, self.node)  # validates the name
        self._fd = bool(fd)
        self._can_protocol = can.CanProtocol.CAN_FD if fd else can.CanProtocol.CAN_20
        self._batch = batch
        self.receive_own_messages = receive_own_messages
        self.preserve_timestamps = preserve_timestamps
        self.channel_info = f"hil_zenoh {self.key} as {self.node}"
        self._owns_session = session is None
        if session is None:
            zcfg = zenoh_config or ZenohConfig(
                mode=mode,  # type: ignore[arg-type]
                listen=_endpoints(listen),
                connect=_endpoints(connect),
            )
            session = open_session(zcfg)
        self.session = session
        self._cond = threading.Condition()  # guards peers
        self._tx: list[bytes] = []
        self._own: list[can.Message | RawFrame] = []
        self.peers: set[str] = set()  # other nodes on this bus, from liveliness tokens
        self.batch_seq = 0  # number of flushes so far = seq of the next batch
        self.frames_sent = 0
        try:
            self._pub = session.declare_publisher(
                self.key, congestion_control=zenoh.CongestionControl.BLOCK, express=express
            )
            self._in = BatchReceiver(
                session, self.key, self.node, self.channel, polled=polled, max_queue=max_queue
            )
            # declared after the data subscriber: a peer that sees this token has seen it
            self._token = session.liveliness().declare_token(token_key)
            self._live = session.liveliness().declare_subscriber(
                f"{self.key}/nodes/*", self._on_liveliness, history=True
            )
        except Exception:
            if self._owns_session:
                close_session(session)
            raise
        super().__init__(channel, can_filters=can_filters, **kwargs)
        _OPEN.add(self)

    # ------------------------------------------------------------------ sending

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self._is_shutdown:
            raise can.CanOperationError(f"{self.channel_info}: bus is shut down")
        if msg.is_fd and not self._fd:
            raise can.CanOperationError(f"{self.channel_info}: FD frame on a classic CAN bus")
        ts = round(msg.timestamp * 1e9) if self.preserve_timestamps else time.time_ns()
        self._tx.append(encode_frame(msg, ts))
        if self.receive_own_messages:
            self._own.append(_copy(msg, ts, self.channel))
        self.frames_sent += 1
        if not self._batch:
            self.flush_batch()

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
        self._pub.put(encode_batch(self.node, seq, self._tx))
        self._tx = []
        self.batch_seq = seq + 1
        if self._own:
            with self._in.cond:  # own records become messages only when read as messages
                self._in.push(self._own)
                self._in.cond.notify_all()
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
        with self._in.cond:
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
        if self._owns_session:
            close_session(self.session)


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
