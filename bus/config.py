"""Configuration models of the wires: CAN buses, links, Zenoh. Plain pydantic objects;
files are read only by ``hil.config``."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class Frozen(BaseModel):
    """Base of every config model: immutable, unknown keys rejected."""

    model_config = ConfigDict(frozen=True, extra="forbid")


class LinkConfig(Frozen):
    """A one-way link in simulated time. A message sent at ``t`` is usable at the first
    receiver tick ``>= t + latency_ns + jitter`` (latency at least one receiver period)."""

    latency_ns: int = Field(1_000_000, ge=0, description="fixed one-way latency, ns")
    jitter_ns: int = Field(0, ge=0, description="uniform extra delay in [0, jitter_ns], seeded")
    loss_probability: float = Field(0.0, ge=0.0, lt=1.0, description="per-frame drop, counted")
    duplicate_probability: float = Field(
        0.0,
        ge=0.0,
        lt=1.0,
        description="per-frame duplication, counted: the copy arrives with the original "
        "(a retransmission after a lost acknowledgement)",
    )
    reorder_probability: float = Field(
        0.0,
        ge=0.0,
        lt=1.0,
        description="per-frame hold-back by reorder_delay_ns, counted: the frames sent after "
        "it overtake it",
    )
    reorder_delay_ns: int = Field(
        5_000_000, gt=0, description="extra delay of a reordered frame, ns"
    )

    @model_validator(mode="after")
    def _outcomes_fit(self) -> LinkConfig:
        total = self.loss_probability + self.duplicate_probability + self.reorder_probability
        if total >= 1.0:
            raise ValueError(
                f"loss_probability + duplicate_probability + reorder_probability = {total:g} "
                "must be below 1 (each frame gets at most one of the three)"
            )
        return self


class CanBusConfig(Frozen):
    """One CAN bus. ``fd``: CAN FD with bit-rate switch, else classic CAN 2.0A."""

    name: str = Field(pattern=r"^[a-z][a-z0-9_]*$")
    interface: Literal["virtual", "memory", "hil_zenoh", "socketcan"] | None = Field(
        None,
        description="python-can transport; None: the runtime's own (memory in-process, "
        "hil_zenoh across processes), or python-can's virtual bus for open_can_bus alone",
    )
    channel: str | None = Field(None, description="python-can channel; default: the bus name")
    fd: bool = True
    arbitration_bitrate: int = Field(1_000_000, gt=0)
    data_bitrate: int = Field(5_000_000, gt=0)
    cycle_hz: float = Field(1000.0, gt=0)
    pc_link: LinkConfig = Field(
        default_factory=LinkConfig,
        description="extra PC<->bus delay each way (the paper's PC link: 7.5 ms each way)",
    )


class ZenohConfig(Frozen):
    """Zenoh session settings. Multicast scouting is always off; peers are explicit. A
    ``router`` session (``hil router``) relays for the clients and peers connected to it."""

    mode: Literal["peer", "client", "router"] = "peer"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    robot: str = Field("rig", pattern=r"^[a-z][a-z0-9_]*$")
