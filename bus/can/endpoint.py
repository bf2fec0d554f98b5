"""Connect a component to a python-can bus in simulated time — the same code in every runtime.

This is where the in-process and the multi-process runtimes become bit-identical: what a
component receives depends only on the frames *sent* (their simulated send times, ids and
data), never on when or in which order a socket delivered them.

Per tick ``t`` a runtime calls, for each endpoint, ``receive(t)`` → step the component →
``send(frames, t)`` (exactly one ``send`` per tick, with no frames too: on ``hil_zenoh``
it flushes batch number ``tick index``). Before ``receive(t)`` every frame sent by any node
at a time ``< t`` must have reached this bus object: true in-process (python-can's
``virtual`` bus delivers at once, and all nodes finish tick ``k`` before any starts
``k + 1``); in multi-process call :meth:`CanEndpoint.wait_for` (``ZenohCanBus.
wait_for_batches``) for the previous tick's batch of every peer first. Frames sent at ``t``
or later that have already arrived are kept for later, so a fast peer changes nothing.

``receive(t)``:

1. drains the bus (``recv(timeout=0)`` until empty, or in one call where the bus has
   ``drain_received()``; ``memory`` and ``hil_zenoh`` hand raw records through
   ``drain_frames()``); a message that is not a valid 11-bit data frame (extended id,
   remote or error frame, too long, a timestamp beyond ±2⁶² ns) is dropped and counted as
   ``malformed``;
2. queues every frame — own and received — with send time ``< t`` into the wire model in
   the canonical order ``(t_ns, id, k, data, role)`` (``k``: the frame's rank among the
   same sender's frames with that time and id, which keeps a sender's FIFO order), so both
   ends of the bus model the same wire: same arbitration, load, late frames (the order only
   matters where two frames share a send time and an id, so the sort is skipped otherwise);
3. advances the wire model (:class:`~bus.can.bus_model.CanBusModel`'s semantics) to ``t``;
   each frame of the other role, in wire order, then passes the PC link (``cfg.pc_link``,
   seeded by run seed and direction; a loss is counted) and becomes usable at the first
   receiver tick ``≥ max(send + receiver period, wire delivery + link delay)``;
4. returns the frames usable at ``t`` in canonical order, as ``CanFrame`` with ``t_ns``
   the sender's simulated send time.

Steps 1's checks to 4 run natively, in one call of ``hw_native.EndpointCore`` per
``receive`` and one per ``send`` (``native/src/endpoint.rs``); draining the bus stays here,
on python-can's API. :class:`bus.can.endpoint_reference.ReferenceCanEndpoint` is the same
endpoint in Python, the test oracle. The link's random numbers are numpy's, drawn in blocks
by :meth:`bus.link.LinkModel.draw_block` and handed to the core, so both draw the same
stream.

Assumes one endpoint per role on a bus (one PC, one board host): every frame that is not
this endpoint's own is treated as the other role's.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar, Final, Literal

import can

from bus.can.message import RawFrame, data_message
from bus.can.timing import CLASSIC_MAX, FD_MAX
from bus.config import CanBusConfig
from bus.errors import ConfigError
from bus.link import LinkModel
from bus.messages import CanFrame
from bus.native import missing_native

try:
    from hw_native import EndpointCore
except ImportError as e:  # not built, or built from older sources
    raise missing_native("EndpointCore", e) from e

Role = Literal["pc", "boards"]
ROLES: tuple[Role, ...] = ("boards", "pc")  # index = rank in the canonical order
_list: Final = list


class _MessageSink:
    """``sink(id, data, fd, timestamp_s)`` → ``bus.send(data_message(...))``: the native
    core's per-frame sink on a bus without a raw path."""

    __slots__ = ("send",)

    def __init__(self, send: Any) -> None:
        self.send = send

    def __call__(self, arbitration_id: int, data: bytes, fd: bool, timestamp: float) -> None:
        self.send(data_message(arbitration_id, data, fd, timestamp))


class CanEndpoint:
    """One component's view of one CAN bus, in simulated time (see the module doc).

    ``model`` is the wire model's read-only view (``late_frames``, ``deadline_misses``,
    ``bus_load``, ``bus_load_max``, ``late_arrivals``, ``backlog``, ``reports`` with
    ``keep_reports``, ``last_report``, ``counters``); ``link`` is the PC link's draw source
    (its own ``lost``/``delivered`` stay 0: the endpoint counts ``frames_lost``).
    """

    def __init__(
        self,
        bus: can.BusABC,
        cfg: CanBusConfig,
        role: Role,
        run_seed: int,
        rx_period_ns: int,
        *,
        sim_timestamps: bool | None = None,
        keep_reports: bool = False,
    ) -> None:
        if role not in ROLES:
            raise ConfigError(f"CAN endpoint role must be one of {ROLES}, got {role!r}")
        if rx_period_ns <= 0:
            raise ConfigError(f"receiver tick period must be positive, got {rx_period_ns} ns")
        if getattr(bus, "preserve_timestamps", True) is False:
            raise ConfigError(
                f"bus {cfg.name}: open python-can's virtual bus with preserve_timestamps=True "
                "(the simulated send time travels in msg.timestamp)"
            )
        self.bus = bus
        self.cfg = cfg
        self.role: Role = role
        self.other: Role = "boards" if role == "pc" else "pc"
        self.rx_period_ns = int(rx_period_ns)
        self._max_len = FD_MAX if cfg.fd else CLASSIC_MAX
        if sim_timestamps is None:  # SocketCAN stamps frames with the kernel's receive time
            sim_timestamps = type(bus).__name__ != "SocketcanBus"
        self.sim_timestamps = sim_timestamps
        self.link = LinkModel.for_link(
            cfg.pc_link, run_seed, f"can/{cfg.name}/{self.other}->{role}"
        )
        self._flush = getattr(bus, "flush_batch", None)
        self._drain_all = getattr(bus, "drain_received", None)  # all pending at once
        # the raw path of memory and hil_zenoh: frames as plain records, no can.Message built
        self._drain_frames = getattr(bus, "drain_frames", None)
        send_frames = getattr(bus, "send_frames", None)  # one call per tick
        send_frame = getattr(bus, "send_frame", None)
        sink: Any
        if send_frames is not None:
            sink, batch = send_frames, True
        elif send_frame is not None:
            sink, batch = send_frame, False
        else:
            sink, batch = _MessageSink(bus.send), False
        link = cfg.pc_link
        self._core = EndpointCore(
            bus_name=cfg.name,
            fd=cfg.fd,
            nominal_bps=cfg.arbitration_bitrate,
            data_bps=cfg.data_bitrate,
            cycle_hz=cfg.cycle_hz,
            role_rank=ROLES.index(role),
            rx_period_ns=self.rx_period_ns,
            sim_timestamps=bool(sim_timestamps),
            latency_ns=link.latency_ns,
            loss_probability=link.loss_probability,
            duplicate_probability=link.duplicate_probability,
            reorder_probability=link.reorder_probability,
            reorder_delay_ns=link.reorder_delay_ns,
            draw_block=self.link.draw_block,
            frame_cls=CanFrame,
            sink=sink,
            sink_batch=batch,
            keep_reports=keep_reports,
        )

    @property
    def model(self) -> EndpointCore:
        """The wire model's counters and reports (read-only: the endpoint feeds it)."""
        return self._core

    # ------------------------------------------------------------------ send

    def send(self, frames: Sequence[CanFrame], t_ns: int, flush: bool = True) -> None:
        """Put ``frames`` on the bus at simulated time ``t_ns`` (then flush the batch).

        Raises FrameLengthError for a frame longer than the bus carries (the frames before
        it are sent)."""
        self._core.send(frames, t_ns)
        if flush and self._flush is not None:
            self._flush()

    def wait_for(self, senders: Sequence[str], seq: int, timeout_s: float) -> None:
        """Multi-process lockstep: wait until ``senders`` flushed batch ``seq`` (no-op on
        transports without batches)."""
        wait = getattr(self.bus, "wait_for_batches", None)
        if wait is not None:
            wait(senders, seq, timeout_s)

    # ------------------------------------------------------------------ receive

    def receive(self, t_ns: int) -> tuple[CanFrame, ...]:
        """The frames of the other role usable at tick ``t_ns`` (see the module doc)."""
        drain_frames = self._drain_frames
        msgs: list[can.Message | RawFrame]
        if drain_frames is not None:
            msgs = drain_frames()
        elif self._drain_all is not None:
            msgs = self._drain_all()
            if type(msgs) is not list:
                msgs = _list(msgs)
        else:
            msgs = self._messages()
        return self._core.receive(t_ns, msgs)

    def _messages(self) -> list[can.Message | RawFrame]:
        """Every message pending on the bus, one ``recv`` at a time."""
        recv = self.bus.recv
        out: list[can.Message | RawFrame] = []
        while (msg := recv(timeout=0)) is not None:
            out.append(msg)
        return out

    # ------------------------------------------------------------------ metrics

    @property
    def pending(self) -> int:
        """Frames of the other role received or on the wire and not yet usable."""
        return self._core.pending

    @property
    def frames_sent(self) -> int:
        return self._core.frames_sent

    @property
    def frames_received(self) -> int:
        """Frames of the other role moved into the wire model (due and well-formed)."""
        return self._core.frames_received

    @property
    def frames_delivered(self) -> int:
        """Frames returned by :meth:`receive`."""
        return self._core.frames_delivered

    @property
    def frames_lost(self) -> int:
        """Frames the PC link lost."""
        return self._core.frames_lost

    @property
    def frames_duplicated(self) -> int:
        """Frames the PC link delivered twice (each counted once)."""
        return self._core.frames_duplicated

    @property
    def frames_reordered(self) -> int:
        """Frames the PC link held back by ``reorder_delay_ns``."""
        return self._core.frames_reordered

    @property
    def malformed(self) -> int:
        """Messages that were not valid data frames of this bus, counted once due."""
        return self._core.malformed

    COUNTERS: ClassVar[tuple[str, ...]] = (
        "frames_sent",
        "frames_received",
        "frames_delivered",
        "frames_lost",
        "frames_duplicated",
        "frames_reordered",
        "late_frames",
        "deadline_misses",
        "bus_load",
        "bus_load_max",
        "malformed",
        "late_arrivals",
        "backlog_frames",
    )
    """The names of :meth:`counter_values`, in order."""

    def counter_values(self) -> tuple[float, ...]:
        """The counters of :attr:`COUNTERS` (cheap: for a per-tick trace)."""
        return self._core.counter_values()

    @property
    def counters(self) -> dict[str, float]:
        return dict(zip(self.COUNTERS, self.counter_values(), strict=True))
