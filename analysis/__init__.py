"""Runs and the studies on them, by responsibility, each subpackage importing
only from those before it: ``output`` (whole-or-absent files, plots,
documents, drawings), ``run`` (one run: simulate, metrics, the run folder),
``execution`` (where runs execute: the allocator, worker processes, Dask),
``sweep`` (sweep files, the engine, results), ``fit`` and ``design``
(fitting to measurements; linear analysis and tuning), ``paper`` (the
reproduction) and ``cli`` (the ``hpm`` command line). :mod:`.errors` holds
every error they raise."""
