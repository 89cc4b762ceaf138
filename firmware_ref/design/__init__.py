"""The floating-point design controller (docs/controller.md): trajectory generator
(``trajectory``), flatness-based feedforward (``flatness``), z3 feedback and the
controller (``controller``: ``DesignController``, ``Measurements``), disturbance observer
(``observer``), gain schedule (``schedule``). The package imports none of them itself."""
