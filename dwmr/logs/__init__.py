"""A run's log (`runlog`) and what is measured on it: the evaluation, the path deviation, the metrics."""
