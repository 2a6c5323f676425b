"""Real layouts in, real orders out: openTCS -> roadmap -> solve -> verify -> VDA 5050."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import DEMO01, SHARED_DATA, vda5050_validator

from agvcoord.geometry.precompute import precompute
from agvcoord.io.vda5050.orders import check_order
from agvcoord.io.vda5050.release import orders_from_result
from agvcoord.model.document import Document
from agvcoord.model.roadmap import load_roadmap
from agvcoord.sim.scenarios import random_snapshot
from agvcoord.solve.coordination import solve_snapshot
from agvcoord.solve.verification import verify_result

OPENTCS = SHARED_DATA / "opentcs"


def order_validator(version: str):
    return vda5050_validator("2.1.0" if version.startswith("2") else "3.0.0")


@pytest.mark.parametrize("model", ["Demo-01.xml", "PlantModelV7.sample.xml"])
def test_opentcs_to_vda5050_round_trip(model: str, tmp_path: Path):
    source = DEMO01 if model == DEMO01.name else OPENTCS / model
    if not source.is_file():
        pytest.skip("the shared data folder is not here")
    from agvcoord.io.importers.opentcs import import_opentcs

    imported = import_opentcs(source)
    roadmap = load_roadmap(Document(imported.roadmap, model))
    pre = precompute(roadmap)
    solved = 0
    # Two AGVs where the layout has room for them, else one (the sample plant has 6 segments).
    for seed, n_agvs in [(s, 2) for s in range(6)] + [(s, 1) for s in range(2)]:
        if solved and n_agvs == 1:
            break
        rng = np.random.default_rng(seed)
        try:
            snapshot = random_snapshot(roadmap, pre, n_agvs, rng)
        except Exception:  # a sector too small for two AGVs: try another draw
            continue
        result = solve_snapshot(snapshot, pre.css)
        if result.status == "infeasible":
            continue
        assert verify_result(snapshot, result).passed
        for version in ("2.1.0", "3.0.0"):
            validator = order_validator(version)
            orders = orders_from_result(
                snapshot, result, version=version, timestamp="2026-12-14T00:00:00.000Z"
            )
            assert len(orders) == len(snapshot.vehicles)
            for order in orders:
                validator.validate(order)
                assert check_order(order, version) == []
        solved += 1
    assert solved >= 1
