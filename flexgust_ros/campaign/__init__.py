"""Load and controller campaigns on Dask: many aircraft variants and gust cases, one table per analysis
(the controller battery flies the simulator node and a controller in ROS 2: :mod:`flexgust_ros.ros.battery`).

An adapter over the simulator interface and the analysis layer (the numerics never import it).

Modules
-------
:mod:`.spec`       the campaign file (typed, validated like the aircraft file), variants and cases
:mod:`.isa`        the ISA troposphere density of an altitude
:mod:`.analyses`   one function per analysis: a case's rows from its operating point
:mod:`.worker`     the task run on a worker: the per-process cache of operating points, errors kept
:mod:`.store`      one Parquet part per finished case, the tables, resuming
:mod:`.runner`     the Dask client (LocalCluster or a scheduler), submission, progress, Ctrl-C
:mod:`.summaries`  envelopes, critical gradients, the stability boundary, counts against Rice
:mod:`.report`     the figures and the markdown report

Start with :func:`~.runner.run_campaign` or ``flexgust campaign FILE.yaml`` (docs/campaigns.md).
"""
