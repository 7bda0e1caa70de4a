"""Scenario data: typed scenario model, AV2 I/O, synthetic traffic, scene tensors."""
