"""The exact record of a run, of either kind: every robot of it at any time.

Single integrators under law (41) or (53) of [BK04] move as one affine map of the group
(Remark 6): :class:`controller.Ensemble`, O(T + N) numbers. Unicycles each move along
their own arcs at the (v, omega) held over a step: :class:`controller.UnicycleEnsemble`,
their poses at every step and the commands held, O(N T). Both are kinds of
``ensemble.npz`` (docs/outputs.md) and answer the same queries (``at(t).position``,
``.velocity``, ``alive``, ``velocity_jumps``); this module picks the kind.
"""

from __future__ import annotations

import os

from numpy.typing import ArrayLike

from controller.ensemble import Ensemble, _kind_of, _read_npz
from controller.simulator import Simulation
from controller.unicycle_ensemble import UnicycleEnsemble

__all__ = ["exact_ensemble", "load_ensemble"]


def load_ensemble(path: str | os.PathLike[str]) -> Ensemble | UnicycleEnsemble:
    """Read an ``ensemble.npz`` of either kind: an :class:`Ensemble` or a UnicycleEnsemble.

    Parameters
    ----------
    path : path-like
        An ``ensemble.npz`` written by ``swarmplan simulate`` or ``run``.

    Returns
    -------
    Ensemble or UnicycleEnsemble
        As the file's ``kind`` says ("affine" or "unicycle").

    Raises
    ------
    ValueError
        One line naming the file and what is wrong.
    """
    arrays = _read_npz(path)
    if _kind_of(arrays, str(path)) == "unicycle":
        return UnicycleEnsemble.from_arrays(arrays, source=str(path))
    return Ensemble.from_arrays(arrays, source=str(path))


def exact_ensemble(simulation: Simulation, start: ArrayLike) -> Ensemble | UnicycleEnsemble:
    """The exact record of a finished run: an :class:`Ensemble`, or a UnicycleEnsemble.

    Parameters
    ----------
    simulation : Simulation
        The finished run (unicycles: simulated with ``record_steps=True``).
    start : array_like, shape (N, 2)
        The initial positions (unicycles: not needed, the run's record holds the poses).

    Returns
    -------
    Ensemble or UnicycleEnsemble
        Checked against the simulated robots (``reconstruction_error``).

    Raises
    ------
    controller.ensemble.NoExactRecordError
        Saying why there is none (for single integrators its ``NotAffineError``).
    """
    if simulation.dynamics == "unicycle":
        return UnicycleEnsemble.from_simulation(simulation)
    return Ensemble.from_simulation(simulation, start)
