"""Zenoh: sessions and endpoints (:mod:`bus.zenoh.session`), the ``hil_zenoh`` python-can
interface (:mod:`bus.zenoh.can_bus`, its receive side :mod:`bus.zenoh.can_rx`) and polled
subscriptions for the node ports (:mod:`bus.zenoh.poll`).

Submodules are imported by name: they need ``zenoh``, which is slow to import.
"""
