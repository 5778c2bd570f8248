"""Where work runs: in this process, in worker processes it owns, or on Ray.

``executor``: the :class:`~dfgrasp.jobs.executor.Task` protocol, the in-process and
process-pool executors and :func:`~dfgrasp.jobs.executor.run_jobs` (``fn`` over items, on any
executor); ``pack``: instance folders as bytes; ``ray``: the Ray executor (Ray imported on
first use). Everything that runs in parallel (instance generation, reference forces,
datasets, training, a run's episodes) runs here, so Ctrl-C and a dead parent stop every worker.
"""
