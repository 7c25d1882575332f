"""Meshcat: the live viewer, its controls and session, the inspector, the markers."""
