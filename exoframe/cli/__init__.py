"""The ``exoframe`` command line."""
