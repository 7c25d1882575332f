"""The commands besides ``run``: robot, diagram, results, recovery-map."""
