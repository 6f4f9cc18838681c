"""The broadband run's measured FRF matrix as a Universal File Format dataset 58 file (pyuff), for a
user's own modal software.

One dataset per (output, input) pair, function type 4 (frequency response function), ordinate
numerator displacement [m] (y_act, y_cor, s1, s2), denominator the casing acceleration [m/s^2 or
rad/s^2]. Nodes: the casing accelerations at node :data:`REF_NODE` in directions +X +Y +Z +RX +RY +RZ
(a_x ... alpha_Rz); the outputs at nodes :data:`RSP_NODES` in direction +Z. The ID lines name the
channels; dataset 58's text (ASCII) form keeps about 13 significant digits.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyuff

from bench.runs.broadband import FRF_OUTPUTS
from estimator.periodic_frf import PeriodicFrf
from meter.modal import CASING_AXES

REF_NODE = 1
#: Response nodes of y_act, y_cor, s1, s2.
RSP_NODES = (101, 102, 103, 104)
#: UFF specific data types: displacement, acceleration, frequency.
_DISPLACEMENT, _ACCELERATION, _FREQUENCY = 8, 12, 18


def write_frf_uff(frf: PeriodicFrf, path: Path, run_name: str = "broadband") -> Path:
    """Write ``frf`` (n_out x n_in lines, :data:`FRF_OUTPUTS` x CASING_AXES) to ``path`` (``.uff``)."""
    path = Path(path)
    if path.exists():
        path.unlink()  # pyuff appends to an existing file
    sets = []
    for o, out in enumerate(FRF_OUTPUTS):
        for i, inp in enumerate(CASING_AXES):
            sets.append(pyuff.prepare_58(
                binary=0, id1=f"FRF {out}/{inp}", id2=f"cmfm-bench {run_name} run, periodic multi-sine",
                id3=f"{frf.n_realisations} realisations x {frf.n_periods} periods", id4="", id5="",
                func_type=4, rsp_ent_name=out, rsp_node=RSP_NODES[o], rsp_dir=3, ref_ent_name=inp,
                ref_node=REF_NODE, ref_dir=i + 1, abscissa_spec_data_type=_FREQUENCY,
                abscissa_axis_units_lab="Hz", ordinate_spec_data_type=_DISPLACEMENT,
                ordinate_axis_units_lab="m", orddenom_spec_data_type=_ACCELERATION,
                orddenom_axis_units_lab="rad/s^2" if inp.startswith("alpha") else "m/s^2",
                data=np.asarray(frf.H[o, i], dtype=complex), x=np.asarray(frf.f_hz, dtype=float)))
    uff = pyuff.UFF(str(path))
    uff.write_sets(sets, mode="overwrite")
    return path
