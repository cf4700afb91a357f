"""Exports of a run's robots for real robots and other tools: csv, crazyswarm, npz.

Every format is reconstructed from the run's ``ensemble.npz``, of either kind
(:func:`controller.load_ensemble`): a :class:`controller.Ensemble`, q_i(t) = d(t) +
A(t) q_i(0) ([BK04] Remark 6), or for unicycles a :class:`controller.UnicycleEnsemble`
(each pose at each step and the (v, omega) held, moved along the same arcs as the
simulator's). Both answer ``at(t).position(robots)`` and ``.velocity(robots)``, so any
robot of any run can be exported at any times with the velocity the simulator applied,
whatever N was; unicycles add ``.heading`` and ``.commands`` (x, y are then the body
centres, not the control points):

- ``csv``: one long table ``t,robot,x,y,vx,vy`` (unicycles: ``...,heading,v,omega``),
  time-major (every robot at the first time, then the next); refused when it would
  exceed :data:`MAX_CSV_ROWS` rows.
- ``npz``: ``times`` (S,), ``robots`` (K,), ``positions`` and ``velocities`` (S, K, 2),
  ``alive`` (S, K) (unicycles: ``headings``, ``forward_speeds``, ``turn_rates`` (S, K));
  refused above :data:`MAX_NPZ_SAMPLES` (time, robot) pairs.
- ``crazyswarm``: a folder with one ``robot_<id>.csv`` per robot in Crazyswarm's
  ``uav_trajectory`` layout (``duration,x^0..x^7,y^0..y^7,z^0..z^7,yaw^0..yaw^7`` per
  piece) at a fixed altitude, fitted (:mod:`planner.piecewise_fit`) until the largest
  distance between the pieces and the trajectory, checked at every simulator step and
  15 instants inside each, is within the tolerance; plus ``fit.json`` with each
  robot's pieces and error. Nothing is written when a robot cannot meet it.

docs/outputs.md describes every column and array. Errors are one line
(:class:`planner.ScenarioError`, exit 2 from the CLI).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.output import OutputSet, read_manifest, sha256_of

if TYPE_CHECKING:  # numpy loads with the first export (the CLI's parser stays light)
    import numpy as np
    from numpy.typing import NDArray

    from controller.ensemble import Ensemble
    from controller.unicycle_ensemble import UnicycleEnsemble

__all__ = [
    "DEFAULT_ALTITUDE",
    "DEFAULT_TOLERANCE",
    "FORMATS",
    "MAX_CRAZYSWARM_ROBOTS",
    "MAX_CSV_ROWS",
    "MAX_NPZ_SAMPLES",
    "ExportResult",
    "default_out",
    "export_run",
    "export_times",
    "load_run_ensemble",
    "parse_robots",
]

#: The formats of :func:`export_run`.
FORMATS = ("csv", "crazyswarm", "npz")
#: Most rows of a csv export (about 0.5 GB of text at ~90 bytes a row): above it, choose
#: fewer robots (``--robots``) or a coarser ``--dt``; ``npz`` holds the same for less.
MAX_CSV_ROWS = 5_000_000
#: Most (time, robot) pairs of an npz export: 32 bytes each (position and velocity), so
#: at most 1.6 GB in memory and on disk (56 bytes, 2.8 GB, with unicycles' heading, v, omega).
MAX_NPZ_SAMPLES = 50_000_000
#: Most robots of a crazyswarm export (one file each); real fleets are far smaller.
MAX_CRAZYSWARM_ROBOTS = 1000
#: Default largest distance between the Crazyswarm pieces and the trajectory, in the
#: file's units (length units x ``scale``; metres for Crazyswarm).
DEFAULT_TOLERANCE = 1e-3
#: Default flight altitude of a crazyswarm export, in the file's units.
DEFAULT_ALTITUDE = 1.0
#: Robots fitted together (their samples in memory at once).
_FIT_CHUNK = 128

_CSV_COLUMNS = ("t", "robot", "x", "y", "vx", "vy")
#: The columns unicycles add: heading phi (rad, unwrapped), forward speed, turn rate.
_CSV_UNICYCLE_COLUMNS = ("heading", "v", "omega")
#: 12 significant digits: positions to ~1e-11 relative (the robot id as an integer).
_CSV_FORMAT = "%.12g"
_CRAZYSWARM_HEADER = ",".join(
    ["duration"] + [f"{axis}^{m}" for axis in ("x", "y", "z", "yaw") for m in range(8)]
)


def _error(message: str) -> Exception:
    from planner.scenario import ScenarioError

    return ScenarioError(message)


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_run` wrote.

    Attributes
    ----------
    format : str
        One of :data:`FORMATS`.
    path : Path
        The file (csv, npz) or folder (crazyswarm) written.
    robots : ndarray of int, shape (K,)
        The robots exported.
    times : int
        Instants per robot (csv, npz); for crazyswarm, the checked instants.
    pieces : ndarray of int, shape (K,) or None
        Crazyswarm pieces per robot.
    fit_error : ndarray, shape (K,) or None
        Crazyswarm: largest distance between each robot's pieces (as written) and its
        trajectory at the checked instants, in the file's units.
    tolerance : float or None
        Crazyswarm: the tolerance every ``fit_error`` is within.
    """

    format: str
    path: Path
    robots: NDArray[np.int64]
    times: int
    pieces: NDArray[np.int64] | None = None
    fit_error: NDArray[np.float64] | None = None
    tolerance: float | None = None

    def summary_line(self) -> str:
        """One line for the CLI."""
        k = self.robots.size
        if self.format == "crazyswarm":
            return (
                f"crazyswarm: {k} robots, {int(self.pieces.min())}-{int(self.pieces.max())} "
                f"pieces each, largest fitting error {float(self.fit_error.max()):.3g} "
                f"(tolerance {self.tolerance:.3g}, checked at {self.times} instants) "
                f"-> {self.path}"
            )
        return f"{self.format}: {k} robots x {self.times} instants -> {self.path}"


def load_run_ensemble(run_dir: str | os.PathLike[str]) -> Ensemble | UnicycleEnsemble:
    """The exact record of a run folder, checked against its manifest.

    A :class:`controller.Ensemble`, or for unicycles a :class:`controller.UnicycleEnsemble`.

    Raises
    ------
    ScenarioError
        One line naming ``RUN_DIR``: not a folder, no ``ensemble.npz`` (with the reason
        the run recorded, e.g. a saturated run that is not one affine map), a file that
        differs from the manifest's sha256, or an unreadable file.
    """
    from controller.exact_record import load_ensemble

    folder = Path(run_dir)
    if not folder.is_dir():
        raise _error(
            "RUN_DIR: expected the folder of a 'swarmplan run' or 'simulate', got "
            f"{str(folder)!r} (not a folder)"
        )
    path = folder / "ensemble.npz"
    manifest = read_manifest(folder) or {}
    if not path.is_file():
        why = manifest.get("ensemble_missing")
        if isinstance(why, str):
            raise _error(f"RUN_DIR: {folder} has {why}; nothing to export exactly")
        raise _error(
            f"RUN_DIR: expected the folder of a 'swarmplan run' or 'simulate' with "
            f"ensemble.npz, got {folder} (no ensemble.npz)"
        )
    listed = {f.get("name"): f for f in manifest.get("files", []) if isinstance(f, dict)}
    entry = listed.get("ensemble.npz")
    if entry is not None and entry.get("sha256") != sha256_of(path):
        raise _error(
            f"RUN_DIR: {path} differs from the sha256 in its manifest.json (changed after "
            "the run); rerun the simulation"
        )
    try:
        return load_ensemble(path)
    except ValueError as err:
        raise _error(f"RUN_DIR: {err}") from None


_ROBOT_PART = re.compile(r"^(\d+)(?:-(\d+))?$")


def parse_robots(spec: str | int | None, n_robots: int) -> NDArray[np.int64]:
    """The robots a ``--robots`` value names: a count K (robots 0 .. K-1) or ids and ranges.

    ``None`` is every robot; ``"100"`` the first 100; ``"3,7,40-49"`` (any with a comma
    or a dash) those ids, sorted, without repeats; one robot alone is ``"7-7"``.

    Raises
    ------
    ScenarioError
        On a malformed value or a robot outside 0 .. N - 1.
    """
    import numpy as np

    if spec is None:
        return np.arange(n_robots, dtype=np.int64)
    text = str(spec).strip()
    if text.isdigit():
        count = int(text)
        if not 1 <= count <= n_robots:
            raise _error(
                f"--robots: expected a count from 1 to {n_robots} (the run's robots), got {count}"
            )
        return np.arange(count, dtype=np.int64)
    ids = []
    for part in text.split(","):
        match = _ROBOT_PART.match(part.strip())
        if match is None:
            raise _error(
                f"--robots: expected a count K or robot ids such as 0,5,10-19, got {text!r}"
            )
        low = int(match.group(1))
        high = int(match.group(2)) if match.group(2) is not None else low
        if high < low or high >= n_robots:
            raise _error(
                f"--robots: expected ids from 0 to {n_robots - 1} (low-high ranges "
                f"increasing), got {part.strip()!r}"
            )
        ids.append(np.arange(low, high + 1, dtype=np.int64))
    return np.unique(np.concatenate(ids))


def export_times(ensemble: Ensemble | UnicycleEnsemble, dt: float | None) -> NDArray[np.float64]:
    """The instants of an export: every simulator step (``dt`` None), or a grid of ``dt``.

    A grid runs 0, dt, 2 dt, ... and ends exactly at t_final.
    """
    import numpy as np

    if dt is None:
        return ensemble.times.copy()
    if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0.0):
        raise _error(f"--dt: expected a time step > 0 s, got {dt!r}")
    count = math.floor(ensemble.duration / dt + 1e-9)
    if count > MAX_CSV_ROWS:
        raise _error(
            f"--dt: expected at most {MAX_CSV_ROWS} instants over the run's "
            f"{ensemble.duration:.6g} s, got dt = {dt:g} s ({count} instants)"
        )
    grid = np.arange(count + 1) * float(dt)
    grid = grid[grid < ensemble.duration * (1.0 - 1e-12)]
    return np.append(grid, ensemble.duration)


def default_out(run_dir: str | os.PathLike[str], format: str) -> Path:
    """Where an export goes without ``--out``: next to RUN_DIR, named after it."""
    folder = Path(os.path.abspath(run_dir))
    suffix = {"csv": "-robots.csv", "npz": "-robots.npz", "crazyswarm": "-crazyswarm"}[format]
    return folder.with_name(folder.name + suffix)


def _size(count: int) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if count >= scale:
            return f"{count / scale:.1f} {unit}"
    return f"{count} B"


def _check_size(
    format: str, n_times: int, n_robots: int, total_robots: int, unicycle: bool = False
) -> None:
    pairs = n_times * n_robots
    # Bytes per (instant, robot): a csv row (~90, ~110 with heading, v, omega measured),
    # the npz's floats (position and velocity; and heading, v, omega).
    row, sample = (110, 56) if unicycle else (90, 32)
    if format == "csv" and pairs > MAX_CSV_ROWS:
        fit = max(1, MAX_CSV_ROWS // n_times)
        raise _error(
            f"--robots: the csv would have {n_times} instants x {n_robots} robots = "
            f"{pairs:.3g} rows (about {_size(row * pairs)}), above {MAX_CSV_ROWS}; choose at "
            f"most {fit} robots with --robots, a coarser --dt, or --format npz"
        )
    if format == "npz" and pairs > MAX_NPZ_SAMPLES:
        fit = max(1, MAX_NPZ_SAMPLES // n_times)
        raise _error(
            f"--robots: the npz would hold {n_times} instants x {n_robots} robots = "
            f"{pairs:.3g} samples ({_size(sample * pairs)}), above {MAX_NPZ_SAMPLES}; choose at "
            f"most {fit} robots with --robots or a coarser --dt"
        )
    if format == "crazyswarm" and n_robots > MAX_CRAZYSWARM_ROBOTS:
        raise _error(
            f"--robots: a crazyswarm export writes one file per robot, at most "
            f"{MAX_CRAZYSWARM_ROBOTS}; the selection has {n_robots} of the run's "
            f"{total_robots}; choose fewer with --robots"
        )


def _atomic_file(path: Path, write: Callable[[Any], None]) -> None:
    """Write a file through a temporary sibling swapped in at once (no half files)."""
    if path.is_dir():
        raise _error(f"--out: expected a file name, got the folder {path}")
    parent = path.parent
    if not parent.is_dir():
        raise _error(f"--out: expected a file in an existing folder, got {path} ({parent} missing)")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.tmp-", dir=parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _unicycle(ensemble: Ensemble | UnicycleEnsemble) -> bool:
    return ensemble.dynamics == "unicycle"


def _write_csv(
    ensemble: Ensemble | UnicycleEnsemble, robots: NDArray, times: NDArray, path: Path
) -> None:
    """The long table t,robot,x,y,vx,vy[,heading,v,omega], time-major, a block at a time."""
    import numpy as np

    per_block = max(1, 200_000 // max(1, robots.size))
    columns = _CSV_COLUMNS + (_CSV_UNICYCLE_COLUMNS if _unicycle(ensemble) else ())
    fmt = ["%d" if c == "robot" else _CSV_FORMAT for c in columns]

    def write(fh: Any) -> None:
        fh.write((",".join(columns) + "\n").encode())
        for start in range(0, times.size, per_block):
            block = times[start : start + per_block]
            at = ensemble.at(block)
            rows = np.empty((block.size, robots.size, len(columns)))
            rows[..., 0] = block[:, None]
            rows[..., 1] = robots[None, :]
            rows[..., 2:4] = at.position(robots)
            rows[..., 4:6] = at.velocity(robots)
            if _unicycle(ensemble):
                rows[..., 6] = at.heading(robots)
                rows[..., 7], rows[..., 8] = at.commands(robots)
            np.savetxt(fh, rows.reshape(-1, len(columns)), delimiter=",", fmt=fmt)

    _atomic_file(path, write)


def _write_npz(
    ensemble: Ensemble | UnicycleEnsemble, robots: NDArray, times: NDArray, path: Path
) -> None:
    import numpy as np

    at = ensemble.at(times)
    arrays = {
        "times": times,
        "robots": robots,
        "positions": at.position(robots),
        "velocities": at.velocity(robots),
        "alive": ensemble.alive(robots, times),
    }
    if _unicycle(ensemble):
        forward, turning = at.commands(robots)
        arrays.update(headings=at.heading(robots), forward_speeds=forward, turn_rates=turning)
    _atomic_file(path, lambda fh: np.savez(fh, **arrays))


def _grids(ensemble: Ensemble | UnicycleEnsemble) -> tuple[NDArray, NDArray]:
    """(fit instants: 8 a step, from each step's start; check instants: those and between)."""
    import numpy as np

    t = ensemble.times
    h = np.diff(t)
    inside = t[:-1, None] + h[:, None] * (np.arange(16) / 16.0)[None, :]
    fit = np.append(inside[:, ::2].ravel(), t[-1])
    return fit, np.append(inside.ravel(), t[-1])


#: A velocity jump above this many times tolerance / step is kept as a jump (a joint
#: with only the value continuous): smoothing a jump dv within pieces of one step costs
#: about 0.024 dv step (measured), so jumps below it fit within half the tolerance.
_KINK_FACTOR = 20.0
#: Longest piece at the start of the refinement, seconds.
_FIRST_PIECE = 4.0


def _first_breaks(ensemble: Ensemble | UnicycleEnsemble, kinks: NDArray) -> NDArray:
    """Step indices of the first piece boundaries: the kinks, and every ~4 s between them."""
    import numpy as np

    ends = np.concatenate(([0], kinks, [ensemble.times.size - 1]))
    steps = max(1, round(_FIRST_PIECE / float(np.max(np.diff(ensemble.times)))))
    index = [0]
    for a, b in itertools.pairwise(ends.tolist()):
        count = max(1, math.ceil((b - a) / steps))
        index.extend(np.unique(np.round(np.linspace(a, b, count + 1)).astype(int))[1:].tolist())
    return np.array(index, dtype=np.int64)


def _fit_robots(
    ensemble: Ensemble | UnicycleEnsemble, robots: NDArray, tolerance: float, scale: float
) -> tuple[list[Any], NDArray, NDArray, int]:
    """Each robot's pieces (as written), its error and piece count, refined until within.

    Pieces start at about 4 s between the velocity jumps kept as jumps (see
    :data:`_KINK_FACTOR`); every piece holding an instant where a robot still misses
    the tolerance is split in two at a simulator step, down to one step a piece. A
    robot is done (its pieces kept) at the first fit that meets the tolerance.
    """
    import numpy as np

    from planner.piecewise_fit import fit_pieces

    fit_t, check_t = _grids(ensemble)
    fit_at, check_at = ensemble.at(fit_t), ensemble.at(check_t)
    step = float(np.max(np.diff(ensemble.times)))
    pieces: list[Any] = [None] * robots.size
    errors = np.full(robots.size, np.inf)
    counts = np.zeros(robots.size, dtype=np.int64)
    for first in range(0, robots.size, _FIT_CHUNK):
        chunk = np.arange(first, min(robots.size, first + _FIT_CHUNK))
        samples = scale * fit_at.position(robots[chunk]).reshape(fit_t.size, -1)
        truth = scale * check_at.position(robots[chunk])  # (S, K, 2)
        jumps = scale * ensemble.velocity_jumps(robots[chunk]).max(axis=1)
        kinks = 1 + np.flatnonzero(jumps > _KINK_FACTOR * tolerance / step)
        index = _first_breaks(ensemble, kinks)
        todo = np.arange(chunk.size)  # robots of the chunk still above the tolerance
        while todo.size:
            breaks = ensemble.times[index]
            smooth = ~np.isin(index[1:-1], kinks)
            columns = np.stack((2 * todo, 2 * todo + 1), axis=1).ravel()
            fitted = fit_pieces(fit_t, samples[:, columns], breaks, smooth)
            written = _as_written(fitted.coefficients)
            value = _evaluate(written, breaks, check_t).reshape(check_t.size, -1, 2)
            miss = np.linalg.norm(value - truth[:, todo], axis=-1)  # (S, K_todo)
            err = miss.max(axis=0)
            # Pieces (of more than one step) holding an instant some robot misses.
            piece = np.clip(np.searchsorted(breaks, check_t, side="right") - 1, 0, breaks.size - 2)
            bad = np.unique(piece[(miss > tolerance).any(axis=1)])
            bad = bad[index[bad + 1] - index[bad] > 1]
            for j, local in enumerate(todo):
                if err[j] <= tolerance or bad.size == 0:
                    robot = chunk[local]
                    pieces[robot] = (breaks, written[:, 2 * j : 2 * j + 2])
                    errors[robot], counts[robot] = err[j], breaks.size - 1
            todo = todo[err > tolerance] if bad.size else todo[:0]
            index = np.unique(np.concatenate((index, (index[bad] + index[bad + 1]) // 2)))
    return pieces, errors, counts, check_t.size


def _as_written(coefficients: NDArray) -> NDArray:
    """The coefficients as the csv stores them (``%.12g``), so the check sees the file."""
    import numpy as np

    return np.array([float(f"{c:.12g}") for c in coefficients.ravel()]).reshape(coefficients.shape)


def _evaluate(coefficients: NDArray, breaks: NDArray, t: NDArray) -> NDArray:
    from planner.piecewise_fit import PiecewisePolynomial

    return PiecewisePolynomial(breaks, coefficients).evaluate(t)


def _write_crazyswarm(
    ensemble: Ensemble | UnicycleEnsemble,
    robots: NDArray,
    out: Path,
    altitude: float,
    tolerance: float,
    scale: float,
    source: dict[str, Any],
) -> ExportResult:
    import numpy as np

    pieces, errors, counts, checked = _fit_robots(ensemble, robots, tolerance, scale)
    worst = int(np.argmax(errors))
    if not errors[worst] <= tolerance:
        raise _error(
            f"--tolerance: robot {int(robots[worst])}'s pieces stay {errors[worst]:.3g} from its "
            f"trajectory with {int(counts[worst])} pieces (one simulator step each, the "
            f"finest), above {tolerance:g}; raise --tolerance"
        )
    width = len(str(ensemble.n_robots - 1))
    records = []
    with OutputSet(out, "export") as target:
        for robot, (breaks, coef), e, p in zip(robots, pieces, errors, counts, strict=True):
            name = f"robot_{int(robot):0{width}d}.csv"
            table = np.zeros((int(p), 33))
            table[:, 0] = np.diff(breaks)
            table[:, 1:9] = coef[:, 0]
            table[:, 9:17] = coef[:, 1]
            table[:, 17] = altitude
            np.savetxt(
                target.path / name,
                table,
                delimiter=",",
                fmt="%.12g",
                header=_CRAZYSWARM_HEADER,
                comments="",
            )
            records.append(
                {"robot": int(robot), "file": name, "pieces": int(p), "max_error": float(e)}
            )
        fit = {
            "tolerance": tolerance,
            "altitude": altitude,
            "scale": scale,
            "degree": 7,
            "dynamics": ensemble.dynamics,
            "fitted": "each robot's position"
            + (" (the body centre, not the control point)" if _unicycle(ensemble) else ""),
            "continuity": "value, velocity, acceleration and jerk continuous at the joints, "
            f"except where the trajectory's velocity jumps by more than {_KINK_FACTOR:g} "
            "tolerance / step (value only)",
            "checked": "every simulator step and 15 instants inside each, evenly spaced "
            f"({checked} instants): distance in the plane, in the file's units",
            **source,
            "robots": records,
        }
        (target.path / "fit.json").write_text(json.dumps(fit, indent=1) + "\n")
        target.note(**source)
        target.commit()
    return ExportResult("crazyswarm", Path(out), robots, checked, counts, errors, tolerance)


def export_run(
    run_dir: str | os.PathLike[str],
    format: str,
    *,
    robots: str | int | None = None,
    out: str | os.PathLike[str] | None = None,
    dt: float | None = None,
    altitude: float = DEFAULT_ALTITUDE,
    tolerance: float = DEFAULT_TOLERANCE,
    scale: float = 1.0,
) -> ExportResult:
    """Export robots of a run folder (``swarmplan run`` / ``simulate``) as csv, npz or crazyswarm.

    Parameters
    ----------
    run_dir : path
        The folder with ``ensemble.npz`` (and its ``manifest.json``).
    format : {"csv", "crazyswarm", "npz"}
    robots : str, int or None
        :func:`parse_robots`: None every robot, K the first K, or ids like ``"0,5,10-19"``.
    out : path, optional
        The file (csv, npz) or folder (crazyswarm); default :func:`default_out`.
    dt : float, optional
        csv / npz instants every ``dt`` seconds; default every simulator step.
    altitude : float
        crazyswarm: the fixed z of every piece, in the file's units.
    tolerance : float
        crazyswarm: largest distance allowed between the pieces and the trajectory, in
        the file's units.
    scale : float
        crazyswarm: file units per scenario length unit (e.g. 0.05 for a scenario in
        units of 5 cm flown in metres).

    Returns
    -------
    ExportResult
    """
    if format not in FORMATS:  # checked here, not by argparse, for a one-line error
        raise _error(f"--format: expected one of {', '.join(FORMATS)}, got {format!r}")
    for name, value, positive in (
        ("--altitude", altitude, False),
        ("--tolerance", tolerance, True),
        ("--scale", scale, True),
    ):
        ok = isinstance(value, int | float) and math.isfinite(value)
        if not ok or (positive and value <= 0.0):
            raise _error(
                f"{name}: expected a {'positive ' if positive else ''}number, got {value!r}"
            )
    ensemble = load_run_ensemble(run_dir)
    chosen = parse_robots(robots, ensemble.n_robots)
    times = export_times(ensemble, dt) if format != "crazyswarm" else ensemble.times
    _check_size(format, times.size, chosen.size, ensemble.n_robots, _unicycle(ensemble))
    target = Path(out) if out is not None else default_out(run_dir, format)
    manifest = read_manifest(run_dir) or {}
    source = {"source_run_dir": str(run_dir), "source_run_id": manifest.get("run_id")}
    if format == "crazyswarm":
        return _write_crazyswarm(ensemble, chosen, target, altitude, tolerance, scale, source)
    if format == "csv":
        _write_csv(ensemble, chosen, times, target)
    else:
        _write_npz(ensemble, chosen, times, target)
    return ExportResult(format, target, chosen, int(times.size))
