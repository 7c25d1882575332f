"""Signals over a message bus: the messages' layout and checks, and the
LeafSystems that turn vectors into ``lcmt_drake_signal`` messages and back."""
