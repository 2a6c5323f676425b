"""Free flow: every AGV at its top speed the whole way, with no coordination at all.

Every AGV's completion time is then the least it can have, so the free-flow AGV-Time (and
clearing time) is a lower bound of every schedule of the snapshot, whatever the conflict
model; and when the free-flow schedule keeps every two AGVs ``delta`` apart, which only
:func:`agvcoord.solve.verification.verify_result` can say, it is the optimum.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agvcoord.model.result import Result
from agvcoord.model.snapshot import Snapshot
from agvcoord.solve.objective import objective_value


def free_flow_times(snapshot: Snapshot) -> list[np.ndarray]:
    """Boundary times of every AGV driving alone at its top speed [s]: the earliest each
    boundary can be passed."""
    return [np.concatenate(([0.0], np.cumsum(v.d / v.v_max))) for v in snapshot.vehicles]


def free_flow_result(snapshot: Snapshot) -> Result:
    """The schedule with every segment at the AGV's effective upper bound ``v_max`` [m/s].

    The result says ``optimal``, which it is exactly when it is collision-free: check it
    with :func:`agvcoord.solve.verification.verify_result` before using it as an answer. It names
    no conflicts, since it knows no zones; the driver's free-flow answer
    (:func:`agvcoord.solve.schedule.free_flow_answer`) lists them with the orders top speed
    realizes.
    """
    vehicles: list[dict[str, Any]] = []
    for v, times in zip(snapshot.vehicles, free_flow_times(snapshot), strict=True):
        segments = [
            {
                "id": sid,
                "velocity": float(v.v_max[k]),
                "enter": float(times[k]),
                "exit": float(times[k + 1]),
                "wait": 0.0,
                "bound": "v_max",
            }
            for k, sid in enumerate(v.path)
        ]
        vehicles.append({"id": v.id, "completion_time": float(times[-1]), "segments": segments})
    completions = [veh["completion_time"] for veh in vehicles]
    return Result.model_validate(
        {
            "status": "optimal",
            "agv_time": objective_value(completions, "agv-time"),
            "clearing_time": objective_value(completions, "clearing-time"),
            "vehicles": vehicles,
            "conflicts": [],
            "solver": {"method": "free-flow", "schedule": "every AGV at its top speed"},
        }
    )
