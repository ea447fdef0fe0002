"""The real feeder-board firmware on an emulated ATmega328P (issue 13)."""
