"""The sound core of the proof over q, one idea per module, in pipeline order.

* :mod:`~rctcert.prove.intervals`: outward-rounded interval arithmetic on numpy arrays.
* :mod:`~rctcert.prove.interpreter`: a CasADi SX function evaluated on interval boxes.
* :mod:`~rctcert.prove.model`: M(q) as a body-frame CRBA, and g(q), written for tight
  intervals.
* :mod:`~rctcert.prove.eig`: certified eigenvalue bounds (Cholesky with an error bound).
* :mod:`~rctcert.prove.corners`: certified λ_min of an affine model at a box's corners.
* :mod:`~rctcert.prove.cell`: per-cell bounds of λ_min(M) and λ_max(M) (Taylor model).
* :mod:`~rctcert.prove.derivs`: enclosures of ∂M/∂q and ∂²M/∂q² over q-cells.
* :mod:`~rctcert.prove.coriolis`: C and Ṁ as linear maps of ∂M; certified matrix norms.
* :mod:`~rctcert.prove.velocity`: per-cell bounds of sup over q̇ of ‖C_c‖, ‖Ṁ_c‖, ‖ΔC‖.
* :mod:`~rctcert.prove.vcorners`: their second-order bound (linear part at the corners).
* :mod:`~rctcert.prove.bnb`: anytime best-first branch and bound over q-cells.
* :mod:`~rctcert.prove.recheck`: a proof re-checked from its leaves alone.
* :mod:`~rctcert.prove.family`: one search over the worst of several matrix functions.
* :mod:`~rctcert.prove.parallel`: chunks of cells on local processes or a Dask cluster.
* :mod:`~rctcert.prove.targets`: the matrices of a Problem (uncertainty, controller).
* :mod:`~rctcert.prove.ctargets`: its velocity constants as searches (Cc, Ṁc, ΔC).
* :mod:`~rctcert.prove.wbound`: per-cell bounds of ‖w‖ (norm inequality, energy form).
* :mod:`~rctcert.prove.wtargets`: the ‖w‖ search of a Problem (ΔM, Δg terms, friction).
* :mod:`~rctcert.prove.blocks`: a tree's independent branches searched one at a time.
* :mod:`~rctcert.prove.proofset`: the searches' leaves and the constants; ``proof.npz``.
* :mod:`~rctcert.prove.constants`: :func:`prove_constants`, the entry point.
* :mod:`~rctcert.prove.artefact`: a ``proof.npz`` re-checked against a Problem.

Bounds are for the model's SX graph, up to outward-rounded floating point. ``rctcert
check --prove`` (:mod:`rctcert.check`) and ``rctcert verify --proof``
(:mod:`rctcert.certificate.verify_proof`) use it.
"""
