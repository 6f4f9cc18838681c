"""Compiled signal-path kernels (numba), shared by the libraries ``stewart`` and ``meter``.

Pure numerics: no I/O and no knowledge of either library's models. Each kernel is the one
implementation of its loop, tested against the scipy/numpy reference it replaces (``tests/dsp_kernels/``),
cached on disk, and timed on its first call (:mod:`dsp_kernels.compiled`).

- :mod:`dsp_kernels.modal`: the modal recursions (meter and platform simulators);
- :mod:`dsp_kernels.demodulation`: the demodulator's mixing and low-pass, and its phasor's argument;
- :mod:`dsp_kernels.instrument`: the meter's whole signal path (drive reference, modal recursion, sensor
  noise, phase-detector sums, mixing and low-pass) per control-period segment, and a whole block in one
  call with the drive's period steps;
- :mod:`dsp_kernels.drive_loop`: the meter drive's end-of-period steps (phase detector, PLL, amplitude
  loop, start-up sweep);
- :mod:`dsp_kernels.normal`: the signal path's white-noise generator (xoshiro256++ and the ziggurat), whose
  draws the other kernels inline;
- :mod:`dsp_kernels.noise`: additive white noise (the casing accelerometers);
- :mod:`dsp_kernels.daq`: accelerometer noise (drawn in the kernel), sensitivity and quantisation;
- :mod:`dsp_kernels.work`: work arrays kept from block to block (plain numpy, not compiled).
"""
