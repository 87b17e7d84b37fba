"""The model revision: one integer that names the ensembles this code produces.

A run's identity (:func:`grainshear.sweep.identity.run_key`) is its statepoint, its seed, every parameter that
changes its outcome, and this number. The package version is provenance, not identity: most changes of the code
leave every run's outcome as it was (or change only the last bits of single runs, which the ensembles do not
see), and runs made by them pool. A change that alters ensembles (a different force law, a different
mechanical-stability test, a different preparation) bumps ``MODEL_REVISION`` in the same commit, with a line in
CHANGELOG.md; runs of different revisions are then different runs, and a results directory of the old
revision refuses the new one's sweeps (as it refuses a study with another ``kappa``).

History
-------
1 : the model of docs/model.md as of grainshear 0.x (2026-12): every committed study under docs/results.
"""

MODEL_REVISION = 1
