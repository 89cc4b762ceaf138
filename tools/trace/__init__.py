"""CAN trace reading, decoding and bus-level analysis (`ladder trace`).

- :func:`tools.trace.analyse.analyse_trace` -> :class:`~tools.trace.analyse.TraceReport`
  (bounded memory; ``also=`` gets the decoded blocks in the same pass),
  :func:`tools.trace.analyse.decode_trace` (plus per-signal columns) and
  :func:`tools.trace.analyse.control_columns` (only those the control metrics read);
- :class:`tools.trace.formats.TraceReader`: format detection and blocks of frames
  (:class:`tools.trace.frames.FrameBlock`); the fast candump reader is
  :mod:`tools.trace.candump`;
- :mod:`tools.trace.bitstuff`: CRC-15, exact and worst-case frame lengths;
- :mod:`tools.trace.report`: text table and JSON;
- :mod:`tools.trace.signals` (the physical signals and the sway of a decoded trace),
  :mod:`tools.trace.control` (the control metrics), :mod:`tools.trace.stream` (the
  :class:`~tools.trace.stream.ControlStream` of ``trace report``'s single pass, bounded
  memory) with :mod:`tools.trace.bounded` (its whole-trace figures), :mod:`tools.trace.plots` (figures),
  :mod:`tools.trace.compare`, :mod:`tools.trace.replay`, :mod:`tools.trace.monitor`;
  the verb is :mod:`tools.trace.cli`. See ``docs/trace.md``.
"""
