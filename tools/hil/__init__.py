"""The bus verbs: `ladder hil` (plant and ECU, tools/hil/closed_loop.py), `ladder ecu` and
`ladder plant` (one node each, facing the other elsewhere); docs/hil.md.

Each verb module imports only :mod:`tools.hil.options` at the top, so that ``--help``
stays light; its ``main`` imports the buses, nodes and reports it runs
(:mod:`tools.hil.setup`, :mod:`tools.hil.output`, ``tools.core.nodes``).
"""
