"""The mypyc builds of the hot modules, kept out of the layers they compile.

``groups``: the declarations (which modules, one shared library a group); ``select``:
which build runs (``import tools`` selects, before any layer is imported); ``build``:
``python -m tools.native.build`` compiles into ``build/native/`` (``make`` runs it);
``imports``: the project modules a source imports (what a manifest hashes).
Design and reasons: docs/fixed_point.md ("Compiled builds").
"""
