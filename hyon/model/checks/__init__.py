"""The checks of a loaded model before a run: its content, its standing posture
and torques, and the gains its inertias can carry at the control tick."""
