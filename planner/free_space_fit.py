"""One-line findings, with numbers, for a start or goal region that is not in free space.

The geometry is :func:`controller.region_geometry.fit_in_free_space` (the crossings,
the largest shrink that fits about the same centre, the nearest centre that fits); this
module turns it into the sentence that the precheck (hand-made cells) and the automatic
corridor both report, and adds what a user can change: the probability p of the
concentration ellipse (22) of [BK04], or the move of the centre.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import shapely

from controller import Region, region_of
from controller.region_geometry import FreeSpaceFit, concentration_constant, fit_in_free_space

__all__ = [
    "describe_outside_free_space",
    "fit_of",
    "region_words",
    "uniform_start_hint",
    "with_uniform_start_hint",
]


def _fmt(x: float) -> str:
    """A length for a sentence: 3 significant digits (no '-0')."""
    text = f"{x:.3g}" if abs(x) >= 1e-3 or x == 0.0 else f"{x:.2e}"
    return "0" if text in ("-0", "0.0") else text


def region_words(region: Region) -> str:
    """'concentration ellipse, semi-axes 12.9 x 8, robot radius 0.2' (radius when r > 0)."""
    h1, h2 = region.half_axes
    if region.kind == "ellipse":
        words = f"concentration ellipse, semi-axes {_fmt(h1)} x {_fmt(h2)}"
    else:
        words = f"spanning rectangle, half sides {_fmt(h1)} x {_fmt(h2)}"
    if region.radius > 0.0:
        words += f", grown by the robot radius {_fmt(region.radius)}"
    return words


def fit_of(
    region: Region, bounds: Sequence[float], obstacles: Sequence[shapely.Polygon]
) -> FreeSpaceFit:
    """:func:`controller.region_geometry.fit_in_free_space` for a :class:`controller.Region`."""
    return fit_in_free_space(
        region.kind,
        region.center,
        region.theta,
        region.half_axes,
        radius=region.radius,
        bounds=tuple(float(b) for b in bounds),  # type: ignore[arg-type]
        obstacles=list(obstacles),
    )


def _shrunk(region: Region, fit: FreeSpaceFit, probability: float | None) -> str:
    """What fits about the same centre: the largest p (ellipse) or the shrink factor."""
    k = fit.largest_scale
    if k <= 0.0:
        where = "outside free space" if region.radius == 0.0 else "too close to a wall"
        return f"its centre is {where}, so no smaller region fits there"
    h1, h2 = (k * h for h in region.half_axes)
    if region.kind == "ellipse" and probability is not None:
        c = concentration_constant(probability)
        p_fit = -math.expm1(-0.5 * c * k * k)  # [BK04] (22): semi-axes sqrt(c s)
        return (
            f"about the same centre it fits with abstraction.probability <= {p_fit:.3g} "
            f"(semi-axes {_fmt(h1)} x {_fmt(h2)})"
        )
    return (
        f"about the same centre it fits shrunk to {k:.3g} of its size "
        f"(half sides {_fmt(h1)} x {_fmt(h2)}, variances x {k * k:.3g})"
    )


def describe_outside_free_space(
    what: str,
    region: Region,
    *,
    bounds: Sequence[float],
    obstacles: Sequence[shapely.Polygon],
    probability: float | None = None,
    fit: FreeSpaceFit | None = None,
    words: str | None = None,
) -> str | None:
    """The one-line finding for a region (grown by r) not in free space, or None if it fits.

    Parameters
    ----------
    what : str
        How the sentence names the region: "the start region", "the goal region".
    region : controller.Region
        The region, grown by the robot radius.
    bounds, obstacles
        The world: (xmin, ymin, xmax, ymax) and the obstacles, indexed as in
        ``world.obstacles``.
    probability : float, optional
        p of the concentration ellipse (the largest p that fits is given for it).
    fit : FreeSpaceFit, optional
        The measurement, if the caller already has it.
    words : str, optional
        What the parenthesis says of the region; default :func:`region_words`.

    Returns
    -------
    str or None
        E.g. "the start region (concentration ellipse, semi-axes 3 x 3) is not inside
        free space: it crosses obstacle 0 by 4 (the shortest move clearing it); about
        the same centre it fits with abstraction.probability <= 0.5 (...), or it fits
        moved by (-4, 0) to (15, 10)".
    """
    fit = fit_of(region, bounds, obstacles) if fit is None else fit
    if fit.fits:
        return None
    # A region named by the caller (the goal disc of the thinnest width) cannot shrink.
    shrunk = f"{_shrunk(region, fit, probability)}; " if words is None else ""
    words = region_words(region) if words is None else words
    depth_note = (
        " (for an obstacle: the shortest move of the centre off it)" if fit.obstacles else ""
    )
    return (
        f"{what} ({words}) is not inside free space: it {fit.crossings(_fmt)}{depth_note}; "
        f"{shrunk}{fit.remedy(_fmt)}"
    )


def uniform_start_hint(
    low: Sequence[float],
    high: Sequence[float],
    *,
    n_robots: int,
    probability: float,
    region_kind: str,
) -> str:
    """Why a uniform start box that fills its room cannot fit its own group region.

    A uniform box of half side a has variance a^2 / 3, so the concentration ellipse (22)
    has semi-axes sqrt(c / 3) a (1.75 a at p = 0.99) and the spanning rectangle (21)
    half sides sqrt((N - 1) / 3) a: both exceed the box when c > 3 (p > 0.777) or
    N > 4. The sentence names both factors and which region is the smaller.
    """
    c = concentration_constant(probability)
    ellipse = math.sqrt(c / 3.0)
    rectangle = math.sqrt((n_robots - 1) / 3.0)
    half = ((high[0] - low[0]) / 2.0, (high[1] - low[1]) / 2.0)
    if rectangle < ellipse:  # N - 1 < c: the rectangle is the smaller bound
        advice = (
            f"the spanning rectangle (abstraction.region: rectangle) is the smaller bound "
            f"for N = {n_robots}"
            if region_kind == "ellipse"
            else "the ellipse is larger still"
        )
    else:
        advice = (
            "the spanning rectangle is larger still"
            if region_kind == "ellipse"
            else "the concentration ellipse (abstraction.region: ellipse) is the smaller bound"
        )
    p_box = -math.expm1(-1.5)  # c = 3: semi-axes equal to the box's half sides
    return (
        f"a uniform start box (half sides {_fmt(half[0])} x {_fmt(half[1])}) has variances "
        f"a^2/3, so its concentration ellipse has semi-axes sqrt(c/3) = {ellipse:.3g} x its "
        f"half sides (p = {probability:g}) and its spanning rectangle half sides "
        f"sqrt((N - 1)/3) = {rectangle:.3g} x (N = {n_robots}): a start that fills its room "
        f"fits only at p <= about {p_box:.2f}; {advice}; or make the start box smaller than "
        "its room"
    )


def with_uniform_start_hint(scenario, plan):
    """``plan`` with :func:`uniform_start_hint` appended to its diagnosis when the
    scenario's start is a uniform box and its region does not fit free space.

    Parameters
    ----------
    scenario : planner.scenario.Scenario
    plan : planner.plan_result.Plan

    Returns
    -------
    planner.plan_result.Plan
        The same plan, or a copy whose diagnosis ends with the hint.
    """
    uniform = scenario.robots.initial.uniform
    if plan.status != "infeasible" or uniform is None or not plan.diagnosis:
        return plan
    problem = plan.problem
    region = region_of(
        problem.start, problem.region, n=problem.n_robots, p=problem.probability,
        radius=problem.radius,
    )  # fmt: skip
    if fit_of(region, problem.bounds, problem.obstacles).fits:
        return plan
    hint = uniform_start_hint(
        uniform.low,
        uniform.high,
        n_robots=problem.n_robots,
        probability=problem.probability,
        region_kind=problem.region,
    )
    return dataclasses.replace(plan, diagnosis=f"{plan.diagnosis}; {hint}")
