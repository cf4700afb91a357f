"""The simulation experiments of [BK04] Section VII, reproduced with :func:`controller.simulate`.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5):865-875, 2004.

One name for the experiments of the paper, from the modules that run them:

- :mod:`controller.tunnel_experiment`: Figs. 2 and 3, a group passing a tunnel
  through the concentration ellipse (22) or the spanning rectangle (21);
- :mod:`controller.expansion_experiment`: Fig. 4, the expansion under law (53).

The figures are drawn by the planner (``planner.paper_figures``): this package does not
import matplotlib.
"""

from controller.expansion_experiment import ExpansionExperiment, fig4_experiment
from controller.tunnel_experiment import (
    PAPER_TUNNEL,
    PHASES,
    Tunnel,
    TunnelExperiment,
    fig2_experiment,
    fig3_experiment,
    run_tunnel_experiment,
)

__all__ = [
    "PAPER_TUNNEL",
    "PHASES",
    "ExpansionExperiment",
    "Tunnel",
    "TunnelExperiment",
    "fig2_experiment",
    "fig3_experiment",
    "fig4_experiment",
    "run_tunnel_experiment",
]
