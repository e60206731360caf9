"""Fleet scale: many drives through the monitor on Dask, the results a Parquet dataset.

- :mod:`~skid_monitor.fleet.manifest`: drives from paths, globs and manifests.
- :mod:`~skid_monitor.fleet.sources`: ``open_source``, how a drive is read (topic bag, CAN-frame bag, CAN log).
- :mod:`~skid_monitor.fleet.drive`: one drive on a worker (``io.drive.run_drive`` of ``open_source``).
- :mod:`~skid_monitor.fleet.dataset`: the dataset's layout and tables.
- :mod:`~skid_monitor.fleet.build`: plan, schedule, sum up (``skid-monitor fleet``).
- :mod:`~skid_monitor.fleet.report`: the Markdown report with its PNGs.

The drives run on :mod:`skid_monitor.parallel` (``run_parallel``), the package's one way to run in
parallel, on the ground floor beside ``errors`` (``canlog --jobs`` and ``scenarios --jobs`` use it too).
Nothing here is imported by ``import skid_monitor.fleet``: Dask and pyarrow load where used.
"""
