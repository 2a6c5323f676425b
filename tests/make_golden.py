"""Regenerate tests/golden/samples.json from the bundled samples: `python tests/make_golden.py`.

Run it when a change of the model or the samples changes a sample's answer on purpose, and
say why in the commit; test_samples.py compares against this file.
"""

from __future__ import annotations

import json
from pathlib import Path

from agvcoord.io.files import read_job
from agvcoord.solve.coordination import solve_snapshot

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden" / "samples.json"


def summarise(path: Path) -> dict[str, object]:
    job = read_job(path)
    result = solve_snapshot(job.snapshot, job.pre.css)
    out: dict[str, object] = {"status": result.status}
    if result.status == "infeasible":
        out["at_fault"] = result.at_fault.model_dump() if result.at_fault else None
    else:
        # Orders and clearing time are left out: symmetric samples such as four-cyclic have
        # several optimal orders of equal AGV-Time, and which one is found is not part of
        # the contract.
        out["agv_time"] = round(result.agv_time or 0.0, 9)
        out["zones"] = len(result.conflicts)
    return out


def golden() -> dict[str, object]:
    return {
        f"{p.parent.name}/{p.stem}": summarise(p)
        for p in sorted((ROOT / "samples").glob("*/*.json"))
    }


if __name__ == "__main__":
    GOLDEN.write_text(json.dumps(golden(), indent=2) + "\n")
    print(f"wrote {GOLDEN}")
