"""The paper's experiments as plain functions (typed arguments in, dicts out): full-length runs by default,
short versions in the tests. ``exoframe experiment ...`` parses their flags in :mod:`exoframe.cli.experiment_cmd`.
"""
