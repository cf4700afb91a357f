"""The scenarios bundled with swarmplan, found by name in the wheel or in the checkout."""

from __future__ import annotations

from pathlib import Path

__all__ = ["bundled_scenarios"]

_REPO_SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def bundled_scenarios() -> dict[str, Path]:
    """The bundled scenarios by name (file stem), from the wheel or from the checkout.

    Returns
    -------
    dict of str to Path
        Sorted by name.
    """
    folders = []
    try:
        import planner.scenarios as package  # in a wheel: ./scenarios ships as planner.scenarios

        folders.extend(Path(p) for p in package.__path__)
    except ImportError:
        pass
    folders.append(_REPO_SCENARIOS)
    found: dict[str, Path] = {}
    for folder in folders:
        if folder.is_dir():
            for path in sorted(folder.glob("*.yaml")):
                found.setdefault(path.stem, path)
    return dict(sorted(found.items()))
