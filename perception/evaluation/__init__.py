"""Public data sets and the metrics their papers report (DICE, PQ_dlo, PQ)."""
