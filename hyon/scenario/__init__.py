"""The scenario: its typed schema, YAML layering, the one error type and name checks."""
