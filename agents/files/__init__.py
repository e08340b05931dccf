"""Agent files: agent folders, their safe formats (no unpickling), saving and loading, hyper-parameter files,
the rl-zoo3 layout, the tuned law's parameters, and the loader registry optional back ends plug into.
Imports no training code."""
