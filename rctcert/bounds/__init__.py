"""The bound constants over the region: the stage between the samples and the theorems.

* :mod:`~rctcert.bounds.constants`: what the twelve constants are; :class:`Bound`, one result.
* :mod:`~rctcert.bounds.vertices`: the exact vertex and sound norm arguments per configuration.
* :mod:`~rctcert.bounds.products`: pointwise products of constants (one per-configuration
  quantity where a proof takes every factor at one instant).
* :mod:`~rctcert.bounds.budget`: how many velocity vertices a configuration may cost.
* :mod:`~rctcert.bounds.engine`: every constant at batches of configurations, in parallel.
* :mod:`~rctcert.bounds.blocks`: the same per independent joint block of a tree robot.
* :mod:`~rctcert.bounds.scenario_bound`: the scenario bound's ε over N iid samples (one
  constant or several at once, fixed or sequential counts).
* :mod:`~rctcert.bounds.iid_samples`: Sobol points with an independent iid stream beside them.
* :mod:`~rctcert.bounds.assessment`: one sampled bound's scenario statement and convergence.
"""
