"""Training sweeps: ``hfv-train sweep --algos ppo,sac --seeds 0-4`` trains every (algo, seed, grid
point) job, in local worker processes (``--workers N``) or on a Ray cluster (``--ray ADDRESS``).

A sweep is data (:class:`SweepSpec`, from the command line or a YAML file) turned into a list of
:class:`Job`; each job is one :func:`agents.train.train` run in the usual ``runs/<name>/`` folder,
so the benchmark and ``hfv-train ship`` find it as they find any run. The YAML file::

    algos: [ppo, sac]          # or "ppo,sac"
    seeds: 0-4                 # or [0, 1, 2] or "0-2,7"
    timesteps: 300000          # optional: default n_timesteps of each algo's zoo file
    scenario: train
    config: {n_envs: 8, eval_freq: 50000}    # any other TrainConfig field, for every job
    overrides: {ppo: {n_epochs: 5}}          # fixed zoo hyperparameters (all algos, or per algo)
    grid:                                    # zoo hyperparameters swept: the cartesian product
      learning_rate: [3.0e-4, 1.0e-4]        # every algo
      ppo: {clip_range: [0.1, 0.2]}          # ppo only

A run is named as :attr:`agents.config.TrainConfig.name` names it (``ppo_train_s0``); a grid
point adds the swept values (``ppo-learning_rate=0.0001_train_s0``), so the runs of one
algorithm and grid point share the stem before ``_s<seed>``. Fixed overrides do not change the
name; the run directory records them (``sweep_hyperparams.yml``) and a later sweep with other
values for the same name is refused.

Faults. A job whose process dies or raises is run again (locally: resubmitted, up to
``--max-attempts``; on Ray: as many runs of the task, Ray's ``retry_exceptions``), and ``train``
continues from the run's last checkpoint. A finished job (``sweep_done.json`` written, atomically,
after ``train`` returned, or a ``metadata.json`` of the same configuration and at least the
requested steps) is never run again, in this sweep or a later one. Each attempt appends a line to
``sweep_attempts.jsonl`` (host, pid, the checkpoint it resumed from); the job's output goes to
``sweep.log``. The sweep's own record is ``<runs_dir>/sweeps/<name>.json``.

One concern per module: :mod:`~agents.sweep.spec` (the sweep as data), :mod:`~agents.sweep.jobs`
(the job list, and whether a job is done), :mod:`~agents.sweep.naming` (run names),
:mod:`~agents.sweep.records` (the files a job leaves), :mod:`~agents.sweep.run_job` (one job, in
a worker), :mod:`~agents.sweep.archive` (runs sent back from nodes without shared storage),
:mod:`~agents.sweep.driver` (the sweep on an executor of :mod:`hfv_gym.util.executors`) and
:mod:`~agents.sweep.cli` (``hfv-train sweep``).
"""
