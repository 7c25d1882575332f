"""The one exception the command line turns into a one-line message."""


class ScenarioError(ValueError):
    """Bad input: the message names the file, the key and the valid choices."""


def choices(names) -> str:
    """A readable list of valid choices for an error message."""
    names = sorted(str(n) for n in names)
    return ", ".join(names) if names else "(none)"
