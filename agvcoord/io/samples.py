"""The bundled samples: roadmaps with snapshots, installed with the package."""

from __future__ import annotations

from pathlib import Path

from agvcoord.errors import AgvcoordError


def samples_dir() -> Path:
    """The samples folder: inside the installed package, or ``samples/`` of a source checkout."""
    installed = Path(__file__).parents[1] / "_samples"
    if installed.is_dir():
        return installed
    checkout = Path(__file__).parents[2] / "samples"
    if checkout.is_dir():
        return checkout
    raise AgvcoordError(
        "the bundled samples are missing from this installation; reinstall agvcoord"
    )


def sample_catalog() -> dict[str, list[str]]:
    """Sample name -> its snapshot names."""
    root = samples_dir()
    return {
        d.name: sorted(p.stem for p in d.glob("*.json"))
        for d in sorted(root.iterdir())
        if (d / "roadmap.yaml").is_file()
    }


#: The snapshot ``demo`` solves when none is named, where the sample has it.
DEMO_SNAPSHOT = "four-cyclic-close"


def sample_path(sample: str, snapshot: str | None = None) -> tuple[Path, Path]:
    """Paths of a sample's roadmap and one of its snapshots.

    Without ``snapshot``: :data:`DEMO_SNAPSHOT` where the sample has it, else its first.
    """
    catalog = sample_catalog()
    if sample not in catalog:
        raise AgvcoordError(f"unknown sample {sample!r}; choose one of {', '.join(catalog)}")
    if not catalog[sample]:
        with_snapshots = ", ".join(name for name, snaps in catalog.items() if snaps)
        raise AgvcoordError(
            f"sample {sample!r} has no snapshot to solve (it is a roadmap for studies); "
            f"these have: {with_snapshots}"
        )
    if snapshot is None:
        snapshot = DEMO_SNAPSHOT if DEMO_SNAPSHOT in catalog[sample] else catalog[sample][0]
    if snapshot not in catalog[sample]:
        raise AgvcoordError(
            f"sample {sample!r} has no snapshot {snapshot!r}; choose one of "
            f"{', '.join(catalog[sample])}"
        )
    root = samples_dir() / sample
    return root / "roadmap.yaml", root / f"{snapshot}.json"
