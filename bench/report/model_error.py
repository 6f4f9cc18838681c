"""``bench model error``: the Eq. 29 RMS phase and mass-flow error for a PSD file or a VC curve."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from bench.config import build
from bench.runs.models import nominal_model
from bench.readers.psd_files import read_psd_csv
from estimator.rms_error import PhaseErrorParams, rms_phase_error
from estimator.vibration_criteria import VcSpectrumParams, vc_psd6
from meter.lowpass import LowPassParams
from meter.modal import CASING_AXES

#: Seconds per hour, to show mass flows in g/h at the command line (SI inside).
_G_PER_H_PER_KG_S = 1000.0 * 3600.0


def model_error_report(
    cfg: Mapping[str, Any], model_name: str | None, *, psd_path: Path | None = None, vc_name: str | None = None
) -> dict[str, Any]:
    """Eq. 29 for the disturbance given by ``psd_path`` (CSV) or ``vc_name`` (a VC curve).

    Returns a flat dict (JSON-ready): the model, the source, sigma_dphi [rad], S [rad s/kg], the mass-flow
    error [kg/s and g/h] and each direction's share of the variance.
    """
    model = nominal_model(cfg, model_name)
    if psd_path is not None:
        psd = read_psd_csv(psd_path)
        f_hz, phi, source = psd.f_hz, psd.phi, f"psd:{psd_path}"
    else:
        f_hz, phi = vc_psd6(vc_name, build(VcSpectrumParams, cfg["analysis"]["vc"], "analysis.vc"))
        source = f"vc:{vc_name}"
    params = build(PhaseErrorParams, cfg["analysis"]["phase_error"], "analysis.phase_error")
    lowpass = build(LowPassParams, cfg["meter"]["lowpass"], "meter.lowpass")
    result = rms_phase_error(model, f_hz, phi, params, lowpass)
    total = result.sigma_rad**2
    shares = {
        f"variance_share_{axis}": (float(result.per_direction_rad2[i] / total) if total > 0 else 0.0)
        for i, axis in enumerate(CASING_AXES)
    }
    return {
        "model": model.name,
        "disturbance": source,
        "drive_frequency_hz": result.f3_hz,
        "drive_amplitude_m": result.drive_amplitude_m,
        "lowpass": f"{lowpass.kind} order {lowpass.order}, cut-off {lowpass.cutoff_hz} Hz",
        "sidebands": result.sidebands,
        "rms_phase_error_rad": result.sigma_rad,
        "sensitivity_rad_s_per_kg": result.sensitivity_rad_s_per_kg,
        "rms_flow_error_kg_s": result.flow_error_kg_s,
        "rms_flow_error_g_per_h": result.flow_error_kg_s * _G_PER_H_PER_KG_S,
        **shares,
    }
