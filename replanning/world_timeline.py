"""The map as it changes during a run: which obstacles are present at each time.

``world.events`` of a scenario (issue 14) make obstacles appear (a polygon) or go (an
index: ``world.obstacles`` first, then the ``appears`` events in their order). This
module answers "which obstacles are there at t" and "when does the map change"; the
replanning loop plans against it and the run's monitor checks the robots against it.
"""

from __future__ import annotations

from dataclasses import dataclass

import shapely

__all__ = ["MapTimeline"]


@dataclass(frozen=True)
class MapTimeline:
    """Obstacles of the world over time.

    Attributes
    ----------
    bounds : tuple of float
        (xmin, ymin, xmax, ymax) of the world.
    obstacles : tuple of shapely.Polygon
        Every obstacle that is ever present, numbered as the scenario numbers them.
    appear : tuple of float
        When each is there from, seconds (0 for ``world.obstacles``).
    vanish : tuple of float
        When each goes, seconds (inf when it stays).
    """

    bounds: tuple[float, float, float, float]
    obstacles: tuple[shapely.Polygon, ...]
    appear: tuple[float, ...]
    vanish: tuple[float, ...]

    @classmethod
    def of(cls, world) -> MapTimeline:
        """The timeline of a scenario's ``world`` (bounds, obstacles, events)."""
        polygons = [shapely.Polygon(v) for v in world.obstacles]
        appear = [0.0] * len(polygons)
        vanish = [float("inf")] * len(polygons)
        for event in world.events:
            if event.appears is not None:
                polygons.append(shapely.Polygon(event.appears))
                appear.append(float(event.at))
                vanish.append(float("inf"))
            else:
                vanish[event.goes] = float(event.at)
        return cls(tuple(world.bounds), tuple(polygons), tuple(appear), tuple(vanish))

    @property
    def change_times(self) -> tuple[float, ...]:
        """The times > 0 at which the map changes, sorted, each once."""
        times = {t for t in (*self.appear, *self.vanish) if 0.0 < t < float("inf")}
        return tuple(sorted(times))

    def present(self, t: float) -> tuple[int, ...]:
        """Indices of the obstacles present at time t (an event at t has happened)."""
        return tuple(
            i for i, (a, v) in enumerate(zip(self.appear, self.vanish, strict=True)) if a <= t < v
        )

    def obstacles_at(self, t: float) -> tuple[shapely.Polygon, ...]:
        """The obstacle polygons present at time t."""
        return tuple(self.obstacles[i] for i in self.present(t))

    def free_space(self, t: float) -> shapely.Geometry:
        """The bounds box minus the obstacles present at t."""
        box = shapely.box(*self.bounds)
        present = self.obstacles_at(t)
        return box.difference(shapely.union_all(present)) if present else box
