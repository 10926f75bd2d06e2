"""tuning: the paper's GA and m-PSO, Ziegler-Nichols, and DE / CMA-ES comparators, tuning the
coupling gains (k, c) on simulated rollouts, with the studies built on them.

- :mod:`tuning.optimizer`: the ask/tell core and the run loop; :mod:`tuning.result`: the one
  result type (x, fun, nfev, nit, success, message, history);
- :mod:`tuning.pso`, :mod:`tuning.ga`, :mod:`tuning.zn`, :mod:`tuning.comparators`: the methods;
- :mod:`tuning.objective`: the batch objective; :mod:`tuning.evaluators`: serial, processes, Dask;
- :mod:`tuning.study`, :mod:`tuning.sweep`, :mod:`tuning.reproduction`: what the scripts run.
"""
