"""python-can's ``slcan`` bus, reading the serial port in chunks instead of a byte per call.

python-can 4.6's ``slcanBus._read`` calls ``serial.read(1)`` once per byte (a ``select`` and a
``read`` system call each). A telemetry frame is 22 bytes of ASCII, so at 1 kHz the host spent
most of a core on this 2-core machine just reading the adapter, and lost 42 % of the loop's
periods to catch-up (``helitwin bench --only loops``, 2026-12-16). :class:`BufferedSlcanBus`
is the same bus with one change: ``_read`` takes everything the port has waiting in one call
and cuts lines out of its buffer. Parsing, sending, filters and the adapter commands are
python-can's own. ``tests/drivers/test_slcan_bus.py`` holds the two buses to the same frames
on the same byte streams.
"""

from __future__ import annotations

from typing import Any

import can
import serial
from can.exceptions import error_check
from can.interfaces.slcan import slcanBus

__all__ = ["BufferedSlcanBus", "open_slcan"]

_TERMINATORS = (b"\r", b"\a")  # slcanBus._OK, slcanBus._ERROR


class BufferedSlcanBus(slcanBus):
    """``can.interfaces.slcan.slcanBus`` with a chunked ``_read`` (see the module docstring)."""

    def _read(self, timeout: float | None) -> str | None:
        """The next line the adapter sent, terminator included, or None after ``timeout`` s."""
        deadline = serial.Timeout(timeout)
        buffer: bytearray = self._buffer
        port = self.serialPortOrig
        with error_check("Could not read from serial device"):
            while True:
                ends = [i for i in (buffer.find(t) for t in _TERMINATORS) if i >= 0]
                if ends:
                    end = min(ends) + 1
                    line = bytes(buffer[:end])
                    del buffer[:end]  # first: a garbled line is dropped, not read again
                    return line.decode()
                waiting = port.in_waiting
                if waiting:  # all of it in one call
                    buffer.extend(port.read(waiting))
                    continue
                if deadline.expired():  # a partial line stays in the buffer
                    return None
                buffer.extend(port.read(1))  # waits up to the port's timeout (1 ms)


def open_slcan(**kwargs: Any) -> can.BusABC:
    """A :class:`BufferedSlcanBus` made as ``can.Bus(interface="slcan", **kwargs)`` would be.

    ``kwargs`` are ``can.Bus``'s: ``channel`` (the serial port), ``bitrate``,
    ``can_filters``, ``sleep_after_open``, ...; python-can's configuration files and
    environment fill in what is missing, as for ``can.Bus``.
    """
    config = can.util.load_config(config={"interface": "slcan", **kwargs})
    config.pop("interface", None)
    channel = config.pop("channel", None)
    return BufferedSlcanBus(channel, **config)
