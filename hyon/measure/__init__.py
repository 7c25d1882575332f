"""What a run measures: the monitor, the recorder, logs, report, metrics and plots."""
