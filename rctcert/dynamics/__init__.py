"""The robot's and the controller's dynamics, as the bounds and checks evaluate them.

* :mod:`~rctcert.dynamics.symbolic`: a CasADi mirror of the pinocchio model, per body.
* :mod:`~rctcert.dynamics.batch`: a CasADi function evaluated over numpy batches (C).
* :mod:`~rctcert.dynamics.controller`: the controller's model (M_c, C_c, g_c), the one rule.
"""
