"""What a run or a lock case says: a law's metrics (``metrics``: tracking errors, recovery, the commands'
quality, the locks), whether level flight can be held with a locked actuator (``feasibility``), and the search
for a law's gains and their robustness (``gain_search``)."""
