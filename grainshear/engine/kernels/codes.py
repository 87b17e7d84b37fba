"""Status codes every driver returns, and the dtypes of the Verlet list."""

import numpy as np

#: dtypes of the Verlet list: unsigned, so that numba emits no negative-index wraparound code in the
#: force loop (measured: 25 % faster contacts than with signed indices)
NB_START_DTYPE = np.uint64
NB_INDEX_DTYPE = np.uint32

# status codes returned by the drivers (run_kernel, friction_run_kernel, fire_kernel, finish_kernel)
RAN_OUT = 0
MS_REACHED = 1
STRAIN_CAP = 2
ERR_NONFINITE = -1
ERR_OVERLAP = -2
ERR_ABOVE_PLATE = -3
ERR_BELOW_FLOOR = -4
#: the MS test's answer when the run goes on (not a status a driver returns)
GO_ON = 100
