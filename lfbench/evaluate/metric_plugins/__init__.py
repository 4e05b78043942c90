"""The built-in metrics (:mod:`lfbench.evaluate.metric_registry`): whole-image scores and scores per region."""
