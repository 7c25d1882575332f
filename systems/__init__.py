"""The controller's stages: each module holds one stage's law as a pure numpy
function and a thin pydrake LeafSystem around it."""
