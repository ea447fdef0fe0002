"""Flex sensor over its own serial port (pty) and over MAVLink share the FlexSample contract."""

from __future__ import annotations

from pathlib import Path

from controller.signals import FlexSample
from hardware.emulators.feeder_board import PtyPort
from hardware.emulators.flex_board import FlexBoardEmulator
from hardware.flex_serial import SerialFlexSensor
from hardware.interfaces import FlexSensorDriver, LinkState
from tests.hardware.conftest import wait_until


def test_flex_samples_over_a_pty_and_recovery(tmp_path: Path) -> None:
    port = PtyPort(link=tmp_path / "ttyFLEX")
    value = {"counts": 1234}
    board = FlexBoardEmulator(port, lambda: FlexSample(0.0, 0, value["counts"])).start()
    drv = SerialFlexSensor(port.path, reconnect_min_s=0.02, reconnect_max_s=0.2)
    assert isinstance(drv, FlexSensorDriver)
    try:
        drv.open()
        wait_until(lambda: drv.read() is not None, what="first flex sample")
        sample = drv.read()
        assert sample is not None and sample.counts == 1234 and sample.adc_max == 4095
        value["counts"] = 3000
        wait_until(lambda: drv.read().counts == 3000)  # type: ignore[union-attr]
        assert drv.firmware == "tc-emu-1.1"
        # wrong ADC range on the wire: dropped and counted, the last good sample stays
        board.adc_max = 1023
        value["counts"] = 500
        wait_until(lambda: drv.samples_rejected >= 3, what="rejections")
        assert drv.read().counts == 3000  # type: ignore[union-attr]
        board.adc_max = 4095
        before = drv.read()
        port.vanish()
        wait_until(lambda: drv.status().state == LinkState.LOST, what="LOST")
        port.reappear()
        wait_until(lambda: drv.read().seq > before.seq, what="fresh sample")  # type: ignore[union-attr]
        assert drv.read().counts == 500  # type: ignore[union-attr]
        assert drv.status().reconnects == 1
    finally:
        drv.close()
        board.stop()
        port.close()
