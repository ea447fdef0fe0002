"""The rig of a console started without a hardware description ("no hardware configured").

The BlueOS image runs the hardware plant from a rig file in its data directory; until the
operator writes that file the console still starts (so its page can say what is missing)
over this rig: no port is opened, nothing is ever read or commanded, and every link reports
why (``LinkState.FAULT`` with :data:`NO_HARDWARE` and the expected path). The core then holds
the feeder (its inputs are stale) and the runtime refuses every command but STOP.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from controller.signals import (
    FeederCommand,
    FeederFeedback,
    FlexSample,
    TetherStatus,
    VehicleTelemetry,
)
from hardware.interfaces import LinkState, LinkStatus

NO_HARDWARE = "no hardware configured"


def setup_hint(rig_config: Path | None) -> str:
    """One line for the console, the log and every refused command."""
    where = f"write the rig file {rig_config}" if rig_config else "set TETHER_RIG_CONFIG"
    return (
        f"{NO_HARDWARE}: {where} (example: docker/rig.toml; docs/operator-guide.md, "
        "section 5.2) and restart, or choose the simulated plant with TETHER_PLANT=sim"
    )


class _Absent:
    def __init__(self, detail: str) -> None:
        self._status = LinkStatus(LinkState.FAULT, detail)

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def status(self) -> LinkStatus:
        return self._status


class _NoFeeder(_Absent):
    def read(self) -> FeederFeedback | None:
        return None

    def write(self, command: FeederCommand) -> None:
        pass  # there is no board to command


class _NoFlex(_Absent):
    def read(self) -> FlexSample | None:
        return None


class _NoVehicle(_Absent):
    def read(self) -> VehicleTelemetry | None:
        return None

    def publish(self, status: TetherStatus) -> None:
        pass


class UnconfiguredRig:
    """A hardware rig with no hardware: :class:`hardware.interfaces.Rig`, links in FAULT."""

    def __init__(self, rig_config: Path | None) -> None:
        self.rig_config = rig_config
        self.hint = setup_hint(rig_config)
        self._feeder = _NoFeeder(self.hint)
        self._flex = _NoFlex(self.hint)
        self._vehicle = _NoVehicle(self.hint)

    @property
    def kind(self) -> Literal["sim", "hardware"]:
        return "hardware"

    @property
    def feeder(self) -> _NoFeeder:
        return self._feeder

    @property
    def flex(self) -> _NoFlex:
        return self._flex

    @property
    def vehicle(self) -> _NoVehicle:
        return self._vehicle

    @property
    def usv(self) -> None:
        return None

    def advance(self, t_s: float) -> None:
        pass

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass
