"""The station and the controller in two processes over LCM (docs/hardware.md)."""
