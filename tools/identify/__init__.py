"""``ladder identify`` and its estimation core (issue 16): the ladder's parameters from a
recording of the valve command, the angle encoder, the strain gauge and the tip gyro.

- :mod:`tools.identify.signals`: a :class:`Recording` (uniform 10 ms samples) from a CAN
  trace (the DBC signals only, decoded by tools.trace) or from the emulator;
- :mod:`tools.identify.experiment`: the valve-step experiment and its open-loop run on the
  emulator (with the plant's true parameters, for the round-trip tests);
- :mod:`tools.identify.bias`: the gyro bias at rest;
- :mod:`tools.identify.actuator`: k_A(phi) and tau_A from valve command vs angle encoder;
- :mod:`tools.identify.modal`: f_i, D_i and the modal gains in strain and gyro, an
  output-error least-squares fit with confidence intervals from the Jacobian;
- :mod:`tools.identify.core`: :func:`identify`, the three on one recording (values as
  :class:`tools.identify.estimate.Estimate`: value and standard error);
- :mod:`tools.identify.params_fit`: the parameter file's values from identifications at
  several lengths and loads, written as a copy of the prior marked ``identified``, the
  recordings named in ``[sources]``;
- :mod:`tools.identify.plots`: measured vs model response and the spectra, per recording;
- :mod:`tools.identify.cli`: the ``ladder identify`` verb.

Method and why: docs/identify.md.
"""
