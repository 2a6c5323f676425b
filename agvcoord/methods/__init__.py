"""The solve methods, one module each, and the registry that names them.

The names are plain strings, so that the command line lists them without importing numpy.
"""

#: Every method :func:`agvcoord.solve_snapshot` knows; ``auto``, the default, first.
NAMES = ("auto", "exact", "milp", "heuristic", "paper", "negotiated")
