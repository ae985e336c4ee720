"""The paper's experiments as commands: full-length runs by default, short versions in the tests."""
