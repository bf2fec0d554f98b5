"""The project's exception hierarchy: one root, specific subclasses whose messages say what to do.

Lives in ``bus`` because every package may import ``bus`` and nothing below it.
"""

from __future__ import annotations


class HilError(Exception):
    """Root of every error humanoid-hil raises on purpose."""


class ConfigError(HilError):
    """A configuration file or object is invalid; the message names the file and the field."""


class ProtocolError(HilError):
    """A CAN frame does not follow the protocol of ``bus/can/protocol/humanoid_hil.dbc``."""


class UnknownIdError(ProtocolError):
    """A frame's arbitration id is not in the protocol, or names a node that is not on this bus."""


class FrameLengthError(ProtocolError):
    """A frame's data length does not match the protocol's length for its id."""


class CodecOutOfDateError(ProtocolError):
    """The generated codecs (bus/can/codec_generated.py) were made from another DBC."""


class BusCapacityError(ConfigError):
    """The frames of one CAN cycle cannot fit on the bus at its bit rates."""


class TransportError(HilError):
    """A transport (Zenoh session, python-can bus) failed or a peer is missing."""


class PeerTimeoutError(TransportError):
    """A lockstep peer did not deliver its tick in time.

    Check that every node process is running and connected.
    """


class SolverError(HilError):
    """A numerical solver failed; callers in a control loop must catch this and degrade safely."""


class NativeModuleError(HilError, ImportError):
    """The native hardware module ``hw_native`` (``native/``, Rust) is missing or was built
    from other sources than this tree's (:mod:`bus.native`): the message says to run
    ``make setup``."""


class MeasurementError(HilError, ValueError):
    """An experiment asked for a measurement its signals cannot give (lengths differ, too few
    samples for the window, uneven sampling): the message says which and what to pass."""
