"""The paper's reduced 8-mode model (Table 1, Eq. 11, 18, 19, 26) as a :class:`~meter.modal.ModalModel`.

Readings of the paper chosen here (each is a parameter in ``[model.paper]``):

* The unit of the mass flow in Eq. 11 is not stated. A bare-tube estimate of a loop of this size gives
  C_red(1,3) of order 0.01-0.03 per g/h, so Eq. 11 is read as *per g/h*: ``flow_unit_kg_s = 1 g/h =
  2.778e-7 kg/s``; inside, C_red is per kg/s.
* The actuation input vector is not published. The two Lorentz actuators are taken as colocated with
  the sensors, so Gamma_act_i V = Gamma_si V and Eq. 6 gives b_act = (Gamma_s1 - Gamma_s2) V / r_M =
  2 y_act_row / r_M, which drives exactly the actuation modes 3 and 7 (Eq. 18).
* Modal damping is not published; it is one ratio for all modes (``damping_ratio``).
* F_dis (Eq. 26) is about the origin at the bottom of the casing (Fig. 11a); the window height h that
  turns an origin shift into z/h is ``window_height_m``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meter import paper_data
from meter.modal import ModalModel
from paramdoc import documented, param


@documented
@dataclass(frozen=True)
class PaperModelParams:
    """Parameters of the paper's reduced 8-mode model (Table 1, Eq. 11, 18, 19, 26)."""

    damping_ratio: float = param(
        0.002, "-",
        "Modal damping ratio zeta of every mode (not published; 0.002 gives a 0.16 Hz half-power band at 40 Hz).",
    )
    flow_unit_kg_s: float = param(
        2.7777777777777776e-07, "kg/s",
        "The mass flow that Eq. 11's matrix is per; the paper does not say which. Reading: per g/h = "
        "1e-3 kg / 3600 s.",
    )
    actuator_distance_m: float = param(
        0.02, "m", "r_M of Eq. 6: distance between the two actuator elements, colocated with the sensors."
    )
    window_height_m: float = param(
        0.025, "m",
        "Height h of the tube window above the casing origin (Fig. 11a), to express origin shifts as z/h.",
    )
    def __post_init__(self) -> None:
        if not 0.0 <= self.damping_ratio < 1.0:
            raise ValueError(f"damping_ratio must lie in [0, 1), got {self.damping_ratio}")
        for name in ("flow_unit_kg_s", "actuator_distance_m", "window_height_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value}")


def paper_model(params: PaperModelParams, frequencies_hz=None) -> ModalModel:
    """The paper's reduced model.

    Parameters
    ----------
    params : PaperModelParams
    frequencies_hz : (8,) array, optional
        Natural frequencies [Hz]; default Table 1's model column.
    """
    f = paper_data.TABLE1_MODEL_HZ if frequencies_hz is None else np.asarray(frequencies_hz, float)
    y_act = paper_data.Y_ACT_ROW
    y_cor = paper_data.Y_COR_ROW
    return ModalModel(
        name="paper",
        frequencies_hz=f.copy(),
        damping_ratios=np.full(f.size, params.damping_ratio),
        mode_types=paper_data.MODE_TYPES,
        c_red_per_kg_s=paper_data.C_RED_PER_UNIT_FLOW / params.flow_unit_kg_s,
        f_dis=paper_data.F_DIS.copy(),
        b_act=2.0 * y_act / params.actuator_distance_m,
        gamma_s1=y_cor + y_act,
        gamma_s2=y_cor - y_act,
        window_height_m=params.window_height_m,
    )
