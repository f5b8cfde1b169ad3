"""Benchmark sweeps on MovingAI instances: one run per (map, scen, agents, planner, time limit).

One module per job (import the one you need; this front door imports nothing, so that
``robomove.benchmark.records`` stays light for the command line):

- `records`: what a run is asked to do (`RunSpec`) and what it measured (`Measurement`), and
  their CSV and solution files;
- `planning`: the plan functions (the continuous pipeline, discrete solvers on the grid, a
  user's ``module:function``);
- `figures`: arrival times, lower bounds and Kei18's solution text read off a Trajectory, and
  the reference instances (`SPEED_CARD`);
- `isolated`: one run, judged by robomove.run, in this process or a fresh one;
- `sweep`: the cross product of specs, submitted to any `concurrent.futures.Executor`
  (a process pool, or a Dask cluster's: `dask_executor`);
- `plot`: success rate and median seconds against agent count;
- `movingai`, `mapimport`: the MovingAI file formats and maps as scenarios.
"""
