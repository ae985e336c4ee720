"""The MCAP log of a run (``DIR/run.mcap``): its channels, the trace's writer process, and the reader.

:mod:`~exoframe.recording.channels` fixes the channels and their schemas (docs/recording.md lists them),
:mod:`~exoframe.recording.writer` is the :class:`~exoframe.runtime.trace.TraceWriter`'s writer process (one per run:
``trace.csv`` and the MCAP log) that serialises the trace's blocks off the tick, and
:mod:`~exoframe.recording.reader` reads a recording back (``exoframe record``).
"""
