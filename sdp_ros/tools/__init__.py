"""Developer and user tools around live nodes: bag replay, benchmark, soak, ``make demo`` and
the test harness (node processes, output collectors)."""
