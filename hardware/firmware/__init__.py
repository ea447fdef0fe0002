"""The feeder board firmware and its hardware-in-the-loop harness."""
