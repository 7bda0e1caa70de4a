"""The bottom layer: the ego state layout, the planner interface and plane geometry.

Every other package may import from here; nothing here imports from another ``mind`` package
except :mod:`mind.types` (constants and enums). ``tests/test_layers.py`` checks the whole
package's imports point down: core → data → model → tree → planning → sim → metrics → report →
viz → tasks.
"""
