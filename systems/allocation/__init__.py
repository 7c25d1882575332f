"""P5 (eqs 22-24): the allocator stage and the solvers it uses."""
