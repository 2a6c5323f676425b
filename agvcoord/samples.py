"""The bundled samples: roadmaps with snapshots, installed with the package."""

from __future__ import annotations

from pathlib import Path

from agvcoord.errors import AgvcoordError


def samples_dir() -> Path:
    """The samples folder: inside the installed package, or ``samples/`` of a source checkout."""
    installed = Path(__file__).parent / "_samples"
    if installed.is_dir():
        return installed
    checkout = Path(__file__).parent.parent / "samples"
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


def sample_path(sample: str, snapshot: str) -> tuple[Path, Path]:
    """Paths of a sample's roadmap and one of its snapshots."""
    catalog = sample_catalog()
    if sample not in catalog:
        raise AgvcoordError(f"unknown sample {sample!r}; choose one of {', '.join(catalog)}")
    if snapshot not in catalog[sample]:
        raise AgvcoordError(
            f"sample {sample!r} has no snapshot {snapshot!r}; choose one of "
            f"{', '.join(catalog[sample])}"
        )
    root = samples_dir() / sample
    return root / "roadmap.yaml", root / f"{snapshot}.json"
