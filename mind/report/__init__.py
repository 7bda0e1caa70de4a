"""Run records, aggregation into the paper's tables, Hydra callbacks."""
