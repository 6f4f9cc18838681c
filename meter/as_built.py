"""The virtual hardware: how the built instrument differs from the nominal model.

A real meter is not its model (Section 4.2.2): its natural frequencies are those identified on the
instrument (Table 1, "Experiment" column), and its optical sensors are not perfect. Fig. 9 shows the
actuation displacement y_act with resonances at 42, 61, 88 and 183 Hz, which the model does not
predict "because we assumed perfect sensors: a pure y-displacement and an equal sensor gain". Two sensor
imperfections reproduce this:

* a gain mismatch: s1 is read with gain 1 + eps/2 and s2 with 1 - eps/2, so y_act = (s1 - s2)/2 picks up
  eps/2 of y_cor (the Coriolis modes 1 and 4: 42 and 183 Hz);
* in-plane crosstalk: each sensor sees a little of the in-plane modes (2, 5, 6), with opposite signs on
  the two sensors so that it enters y_act (61 Hz in Fig. 9); a smaller common part enters y_cor (the
  61 Hz pole-zero pair of Fig. 9's y_cor).

Both change the sensor rows Gamma_si V of the model (Eq. 7) and so live in the as-built
:class:`~meter.modal.ModalModel`. The sensors' electronic noise is a separate block processor,
:class:`SensorNoise`. All randomness comes from the seed in the configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from dsp_kernels.normal import NormalStream

from meter.modal import ModalModel
from paramdoc import documented, param


@documented
@dataclass(frozen=True)
class AsBuiltParams:
    """The virtual hardware: how the built instrument differs from the nominal model (``[meter.as_built]``)."""

    natural_frequencies_hz: np.ndarray = param(
        [42.2, 61.1, 88.3, 183.0, 193.0, 238.0, 335.0, 500.0], "Hz",
        'Natural frequencies f_i of the built instrument, modes 1-8: Table 1, "Experiment" column.',
    )
    damping_ratios: np.ndarray = param(
        [0.002, 0.002, 0.002, 0.002, 0.002, 0.002, 0.002, 0.002], "-",
        "Modal damping ratios zeta_i of the built instrument: not published; the nominal reading (0.002, "
        "[model.paper]) for every mode.",
    )
    sensor_gain_mismatch: float = param(
        0.015, "-",
        "Sensor gain mismatch eps: s1 is read with gain 1 + eps/2, s2 with gain 1 - eps/2. Not published; "
        "1.5 % makes y_act show the Coriolis modes (42 and 183 Hz), as Fig. 9 does.",
    )
    crosstalk_act_m: np.ndarray = param(
        [0.0, 1.0, 0.0, 0.0, 0.3, 0.3, 0.0, 0.0], "m per unit modal amplitude",
        "In-plane crosstalk into y_act, per mode 1-8: added to Gamma_s1 V and subtracted from Gamma_s2 V, "
        "i.e. to the y_act row (Eq. 18). Reading of Fig. 9 (y_act shows the in-plane mode at 61 Hz): mode 2 "
        "about as visible as the Coriolis mode is through the gain mismatch (eps/2 * 154.47 = 1.16); modes "
        "5, 6 weaker.",
    )
    crosstalk_cor_m: np.ndarray = param(
        [0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], "m per unit modal amplitude",
        "Common in-plane crosstalk into y_cor, per mode 1-8: added to both Gamma_s1 V and Gamma_s2 V, i.e. "
        "to the y_cor row (Eq. 19). Reading of Fig. 9's 61 Hz pole-zero pair in y_cor: a small mode-2 term.",
    )
    def __post_init__(self) -> None:
        f = np.asarray(self.natural_frequencies_hz, dtype=float)
        if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
            raise ValueError(f"natural_frequencies_hz must be a 1-D array of positive values, got {f}")
        object.__setattr__(self, "natural_frequencies_hz", f)
        for name in ("damping_ratios", "crosstalk_act_m", "crosstalk_cor_m"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != f.shape or not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be {f.size} finite values, got {arr}")
            object.__setattr__(self, name, arr)
        if np.any(self.damping_ratios <= 0) or np.any(self.damping_ratios >= 1):
            raise ValueError(f"damping_ratios must lie in (0, 1), got {self.damping_ratios}")
        eps = self.sensor_gain_mismatch
        if not (np.isfinite(eps) and abs(eps) < 1.0):
            raise ValueError(f"sensor_gain_mismatch must lie in (-1, 1), got {eps}")


def as_built_model(nominal: ModalModel, params: AsBuiltParams) -> ModalModel:
    """The virtual instrument's modal model: ``nominal`` with the as-built frequencies, damping and sensors.

    C_red, N_red, F_dis and the actuator vector are the nominal ones; the sensor rows become

        Gamma_s1 V -> (1 + eps/2) (Gamma_s1 V + x_act + x_cor)
        Gamma_s2 V -> (1 - eps/2) (Gamma_s2 V - x_act + x_cor)

    Parameters
    ----------
    nominal : ModalModel
        The nominal model (e.g. the paper's, Table 1 model column).
    params : AsBuiltParams

    Returns
    -------
    ModalModel
        Named ``"<nominal>-as-built"``.
    """
    n = nominal.n_modes
    if params.natural_frequencies_hz.size != n:
        raise ValueError(
            f"natural_frequencies_hz has {params.natural_frequencies_hz.size} values, model has {n} modes"
        )
    eps = params.sensor_gain_mismatch
    g1 = (1.0 + 0.5 * eps) * (nominal.gamma_s1 + params.crosstalk_act_m + params.crosstalk_cor_m)
    g2 = (1.0 - 0.5 * eps) * (nominal.gamma_s2 - params.crosstalk_act_m + params.crosstalk_cor_m)
    return replace(
        nominal,
        name=f"{nominal.name}-as-built",
        frequencies_hz=params.natural_frequencies_hz.copy(),
        damping_ratios=params.damping_ratios.copy(),
        gamma_s1=g1,
        gamma_s2=g2,
    )


@documented
@dataclass(frozen=True)
class SensorNoiseParams:
    """Electronic noise of the two optical displacement sensors, white and independent (``[meter.sensors]``).

    The demodulator's phase noise is sigma^2 = 4 N B / A^2 (N the ASD squared, B the low-pass's noise
    bandwidth, A = |y_act|).
    """

    noise_asd_m_per_rthz: float = param(
        6.32e-10, "m/sqrt(Hz)",
        "One-sided amplitude spectral density of each sensor's white noise; RMS = this * sqrt(fs/2) "
        "(0.07 um at 24 kHz); zero switches the noise off. Not published. The paper's Table 2 experiment 1 is "
        "noise-limited (its Eq. 29 is 0.2045 of the measured RMS); the phase floor this makes is "
        "sigma^2 = 4 N B / A^2 (N = ASD^2, B the low-pass noise bandwidth): 5.6e-4 rad, measured by Table 2's "
        "noise-floor run. Table 2's a_y levels ([experiments.table2]) are scaled against this floor so that "
        "experiment 1's model is about 0.2 of measured. A higher ASD instead (8.6e-10 gives the same ratio) "
        "buries the broadband run's weak in-plane modes 5-7 in y_act noise: their identified damping ratios "
        "were then 50-500 % off (Table 1).",
    )
    seed: int = param(
        7301, "-",
        "Seed of the noise generator (s1 and s2 are independent); every run mixes its own seed in, so "
        "runs have independent noise realisations.",
    )
    def __post_init__(self) -> None:
        if not (np.isfinite(self.noise_asd_m_per_rthz) and self.noise_asd_m_per_rthz >= 0):
            raise ValueError(f"noise_asd_m_per_rthz must be >= 0, got {self.noise_asd_m_per_rthz}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")


class SensorNoise:
    """Adds the sensors' white noise to [s1, s2] blocks.

    The noise stream (:class:`~dsp_kernels.normal.NormalStream`) draws sample after sample (both sensors
    per sample), so any block split gives the same noise as one whole record.

    Parameters
    ----------
    params : SensorNoiseParams
    fs_hz : float
        Sample rate [Hz].
    run_seed : int, optional
        The run's seed, mixed with ``params.seed`` (each run its own realisation); None: the config
        seed alone.
    """

    def __init__(self, params: SensorNoiseParams, fs_hz: float, run_seed: int | None = None):
        if not (np.isfinite(fs_hz) and fs_hz > 0):
            raise ValueError(f"fs_hz must be positive, got {fs_hz}")
        self.params = params
        self.rms_m = params.noise_asd_m_per_rthz * np.sqrt(fs_hz / 2.0)
        if run_seed is not None and (isinstance(run_seed, bool) or not isinstance(run_seed, int | np.integer)
                                     or run_seed < 0):
            raise ValueError(f"run_seed must be a non-negative integer, got {run_seed!r}")
        self._rng = NormalStream(params.seed if run_seed is None else [params.seed, int(run_seed)])

    @property
    def stream_state(self) -> np.ndarray:
        """The noise stream's state (:attr:`~dsp_kernels.normal.NormalStream.state`, 4 uint64), for compiled
        kernels that draw as they go and advance it in place (the instrument's): the same stream as
        :meth:`draws`."""
        return self._rng.state

    def draws(self, n: int) -> np.ndarray:
        """The standard normal draws of the next ``n`` samples, a new (n, 2) array [s1, s2]: the stream's
        ``standard_normal((n, 2))`` however the samples are asked for. The noise is ``rms_m`` times them
        (callers that add it themselves: the instrument's compiled kernel). One compiled fill per call:
        no draw-ahead buffer is needed (numpy's generator had a per-call cost that one amortised)."""
        out = np.empty((n, 2))
        self._rng.fill(out)
        return out

    def process(self, y) -> np.ndarray:
        """[s1, s2] (2, n) [m] plus noise; returns a new array."""
        y = np.asarray(y, dtype=float)
        if y.ndim != 2 or y.shape[0] != 2:
            raise ValueError(f"sensor block must have shape (2, n), got {y.shape}")
        if not np.all(np.isfinite(y)):
            raise ValueError("sensor block contains NaN or inf")
        return self._process(y)

    def _process(self, y: np.ndarray) -> np.ndarray:
        """:meth:`process` without the input checks."""
        if self.rms_m == 0.0:
            return y.copy()
        return y + self.rms_m * self.draws(y.shape[1]).T
