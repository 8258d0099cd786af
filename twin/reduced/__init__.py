"""The reduced model and its estimation. Pure numerics: no MuJoCo, no Rerun.

- ``model``: delta, the reduced plant of eqs. (3) + (5) and its exact zero-order-hold solution;
- ``firstorder``: the exact ZOH simulation of one channel and its sensitivities;
- ``record``: a velocity record (commands and measured velocities) and its checks;
- ``identify``: the paper's Levenberg-Marquardt identification from random starts;
- ``covariance``: confidence intervals under coloured residuals;
- ``adaptive``: on-line estimators (RLS, Martins) and fixed or scheduled delta;
- ``excitation``: identification signals.

May import: the core (``twin.errors``, ``twin.limits``, ``twin.schema``, ``twin.state``) only.

The model's main names are re-exported here (``from twin.reduced import Delta``).
"""

from twin.reduced.model import (
                                DELTA_KEYS,
                                PAPER_TABLE2_DELTA,
                                Delta,
                                ReducedPlant,
                                arc_step,
                                velocity_step,
                                zoh_response,
)

__all__ = ["DELTA_KEYS", "PAPER_TABLE2_DELTA", "Delta", "ReducedPlant", "arc_step", "velocity_step",
           "zoh_response"]
