"""The FIRE finish's public names (its kernels live in :mod:`.kernels.fire` and :mod:`.kernels.fire_finish`):
the bookkeeping's slots S_*, FIRE_STATE_LEN, FIRE_REJECTED, and the rule shared with the batched backend's
hand-over (:func:`residual_kernel`, :func:`fire_record`, :func:`fire_begin`)."""

from .kernels.fire import (  # noqa: F401  (re-exported)
    FIRE_ALPHA0,
    FIRE_REJECTED,
    FIRE_STATE_LEN,
    S_ALPHA,
    S_ATTEMPTS,
    S_DT,
    S_FIRE_STEPS,
    S_ITER,
    S_LAMBDA,
    S_LAST_ERR,
    S_LIMIT,
    S_MODE,
    S_NEXT_HIST,
    S_NHIST,
    S_NPOS,
    S_R0,
    S_R1,
    S_REJECTED,
    STEADY_TOL,
    fire_kernel,
    residual_kernel,
)
from .kernels.fire_finish import finish_kernel, fire_begin, fire_record  # noqa: F401
