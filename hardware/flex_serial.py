"""Flex sensor read directly over its own serial port (bench setups), a FlexSensorDriver.

A small ADC board (for example an Arduino reading the Section 4.1 voltage divider) streams
``$TCFX,1,<seq>,<counts>,<adc_max>*CRC`` lines (docs/feeder-protocol.md, same framing, CRC
and version as the feeder board); this driver keeps the newest time-stamped
:class:`~controller.signals.FlexSample`. Samples whose counts exceed their ``adc_max``, or
whose ``adc_max`` differs from the configured one, are dropped and counted. Reader thread,
LOST reporting and reconnect with back-off are the feeder driver's (:class:`SerialFrameLink`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from controller.signals import FlexSample
from hardware import framing
from hardware.feeder_board import SerialFactory, SerialFrameLink
from hardware.framing import FlexFrame


class SerialFlexSensor(SerialFrameLink):
    """The flex sensor's ADC board on a serial port; implements FlexSensorDriver."""

    has_writer = False

    def __init__(
        self,
        port: str,
        *,
        baudrate: int = 115200,
        adc_max: int = 4095,
        clock: Callable[[], float] = time.monotonic,
        reconnect_min_s: float = 0.05,
        reconnect_max_s: float = 2.0,
        serial_factory: SerialFactory | None = None,
    ) -> None:
        if not 255 <= adc_max <= 2**24 - 1:
            raise ValueError(f"adc_max={adc_max} outside [255, 16777215]")
        super().__init__(
            port,
            baudrate=baudrate,
            clock=clock,
            reconnect_min_s=reconnect_min_s,
            reconnect_max_s=reconnect_max_s,
            serial_factory=serial_factory,
        )
        self.adc_max = adc_max
        self.samples_rejected = 0

    def read(self) -> FlexSample | None:
        with self._lock:
            latest: FlexSample | None = self._latest
            return latest

    def _on_frame(self, frame: framing.Frame, now: float) -> None:
        if isinstance(frame, FlexFrame):
            with self._lock:
                if frame.adc_max != self.adc_max or frame.counts > frame.adc_max:
                    self.samples_rejected += 1
                    self.decoder.stats.count_bad("flex_range")
                    return
                seq = self._unwrap_seq(frame.seq)
                if seq is not None:
                    self._latest = FlexSample(
                        t_s=now, seq=seq, counts=frame.counts, adc_max=frame.adc_max
                    )
        else:
            super()._on_frame(frame, now)
