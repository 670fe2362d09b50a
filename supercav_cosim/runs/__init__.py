"""A scenario's run: every law simulated, with its outcome (``scenario_run``), and the files it leaves
(``result_files``: the CSVs and metrics.json, written atomically)."""
