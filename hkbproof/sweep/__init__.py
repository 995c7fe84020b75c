"""Parameter sweeps: many networks of eq. (8) [networkeq] integrated at once.

* `spec`: the JSON spec, validated into a `SweepPlan`; the cells and one chunk's computation;
* `kernels`: the batched fixed-step RK4 integrator, its numba core one lane block at a time
  in `lanes`, and `kernels_large` the same scheme node by node for one large network;
* `metrics_batch`: the paper's metrics for a whole batch in one pass;
* `executors`: serial, process and Dask executors over a resumable chunk store, and
  `SweepResult`.
"""

from hkbproof.sweep.executors import SweepResult as SweepResult
from hkbproof.sweep.executors import load_result as load_result
from hkbproof.sweep.executors import run_sweep as run_sweep
from hkbproof.sweep.spec import SweepPlan as SweepPlan
from hkbproof.sweep.spec import load_spec as load_spec
from hkbproof.sweep.spec import plan_sweep as plan_sweep
