"""Table 1's identification: pLSCF (PolyMAX) with automatic pole selection on the broadband run's
periodic FRF, LSFD residues, classification by measured participation and matching to the nominal
modes by type and by order within the type (:mod:`estimator.polymax`, :mod:`estimator.mode_matching`).

No search band around the nominal frequencies: the poles come from the whole analysis band
(``[experiments.broadband] analysis_band_hz``); the nominal model only names them (type and order).
"""

from __future__ import annotations

from dataclasses import dataclass

from bench.runs.broadband import FRF_OUTPUTS
from estimator.mode_matching import MatchingParams, ModeReport, NominalMode, PoleClass, match_modes
from estimator.periodic_frf import PeriodicFrf
from estimator.polymax import PolymaxParams, PolymaxResult, polymax
from meter.modal import CASING_AXES, ModalModel


@dataclass(frozen=True)
class ModalIdentification:
    """The modal estimator's outcome: the poles and diagram, their classes, one report per nominal mode."""

    polymax: PolymaxResult
    classes: tuple[PoleClass, ...]
    modes: tuple[ModeReport, ...]


def nominal_modes(model: ModalModel) -> tuple[NominalMode, ...]:
    """The modes to find: label, type and frequency of each nominal mode [Hz]."""
    return tuple(NominalMode(f"mode {k + 1}", t, float(f))
                 for k, (t, f) in enumerate(zip(model.mode_types, model.frequencies_hz, strict=True)))


def identify_modes(frf: PeriodicFrf, nominal: ModalModel, band_hz: tuple[float, float],
                   params: PolymaxParams | None = None,
                   matching: MatchingParams | None = None) -> ModalIdentification:
    """Identify the modes in ``frf`` (casing accelerations -> :data:`FRF_OUTPUTS`) within ``band_hz`` [Hz]."""
    result = polymax(frf.f_hz, frf.H, tuple(band_hz), params or PolymaxParams(), sigma=frf.sigma_noise)
    reports, classes = match_modes(result.poles, frf.u_rms, FRF_OUTPUTS, CASING_AXES, nominal_modes(nominal),
                                   matching or MatchingParams())
    return ModalIdentification(result, classes, reports)
