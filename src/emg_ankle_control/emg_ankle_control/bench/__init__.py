"""Benchmarks of emg-ankle (issue #7): ``scripts/bench.sh`` / ``python -m emg_ankle_control.bench``.

``model`` (offline cost of the pipeline), ``fit`` (the global search vs plain differential
evolution), ``live`` (the node graph at 1 kHz against a bare rclpy relay chain, ``relay``),
``figures`` (the figure type, table and ``bench/results.json``), ``oversleep`` (how long the
machine keeps a sleeping process off the CPU beside a load). Method and results:
docs/benchmarks.md.
"""
