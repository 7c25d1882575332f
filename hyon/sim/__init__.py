"""The simulation: the station, the controller, the one build and the run."""
