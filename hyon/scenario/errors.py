"""The one exception the command line turns into a one-line message, and
the name of the input a message blames."""

from __future__ import annotations

from collections.abc import Mapping


class ScenarioError(ValueError):
    """Bad input: the message names the file, the key and the valid choices."""


def choices(names) -> str:
    """A readable list of valid choices for an error message."""
    names = sorted(str(n) for n in names)
    return ", ".join(names) if names else "(none)"


class Where(str):
    """A scenario's name in messages (its file), knowing which layer (a file
    of its ``base_scenario`` chain, or ``--scenario-text``) set each key, so
    that a message about a key names the layer that gave it (``of``).

    ``origins``: dotted key -> layer, for every value a layer gave (a list
    counts as one value: a layer replaces it whole)."""

    origins: dict[str, str]

    def __new__(cls, name: str, origins: Mapping[str, str] | None = None) -> Where:
        self = super().__new__(cls, name)
        self.origins = dict(origins or {})
        return self

    def __reduce__(self):  # pickled to sweep workers with its origins
        return (Where, (str(self), self.origins))

    def of(self, key: str) -> str:
        """The layer that gave ``key`` (``robot.contacts[0].body``: the layer
        that gave the list); for a mapping, the one layer that gave all of
        what it holds; else (a default, or several layers) the scenario."""
        key = key.partition("[")[0]
        prefix = key
        while prefix:
            if prefix in self.origins:
                return self.origins[prefix]
            prefix = prefix.rpartition(".")[0]
        below = {w for k, w in self.origins.items() if k.startswith(f"{key}.")}
        return below.pop() if len(below) == 1 else str(self)


def located(where: str, key: str) -> str:
    """The name of the input that gave ``key``: ``where`` itself unless it
    is a ``Where`` that knows better."""
    return where.of(key) if isinstance(where, Where) else where


def key_error(where: str, key: str, message: str) -> ScenarioError:
    """The one line for a bad value: the layer that gave ``key`` (``located``),
    the key, then ``message``."""
    return ScenarioError(f"{located(where, key)}: key '{key}': {message}")


def model_error(model_path, where: str, message: str) -> ScenarioError:
    """An error in the robot model's content: it names the model file first
    (the offending thing is there), then the layer whose ``robot.model``
    named it."""
    return ScenarioError(f"{model_path} (key 'robot.model' of "
                         f"{located(where, 'robot.model')}): {message}")
