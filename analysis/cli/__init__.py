"""The ``hpm`` command line (:mod:`.main`) and its entry point (:mod:`.launch`,
which starts the process on the faster heap allocator first)."""
