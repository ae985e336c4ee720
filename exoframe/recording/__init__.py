"""The MCAP log of a run (``DIR/run.mcap``): its channels, the writer sink fed by the trace, and the reader.

:mod:`~exoframe.recording.channels` fixes the channels and their schemas (docs/recording.md lists them),
:mod:`~exoframe.recording.writer` is the :class:`~exoframe.runtime.trace.TraceWriter` sink that serialises the
trace's blocks off the tick, :mod:`~exoframe.recording.reader` reads a recording back (``exoframe record``).
"""
