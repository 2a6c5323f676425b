"""Simulations and studies: a whole warehouse, the paper's experiments."""

#: How a simulation coordinates its AGVs: the paper's Algorithm 1 or the negotiated strategy
#: it is compared with (plain strings, so that the command line lists them without numpy).
STRATEGIES = ("optimized", "negotiated")

#: The zone model of the sector plans unless told otherwise: ``segment``, not the default
#: ``geometry`` of ``solve``. With ``geometry`` plans the whole-warehouse study deadlocked in
#: 40 of 390 runs (thousands of guard stops: the guard stops AGVs that follow their plans at
#: close range, 2026-12-16, `agvcoord bench warehouse`), against none with ``segment``; until
#: the simulation keeps geometry plans without its guard fighting them, ``--zones
#: geometry`` is opt-in here.
SIMULATION_ZONE_MODEL = "segment"
