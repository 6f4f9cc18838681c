"""Build the meter models named in the config (``[model] name``): the paper's reduced model or the FEM."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from bench.config import MODEL_NAMES, ConfigError, build
from meter.modal import ModalModel
from meter.paper_model import PaperModelParams, paper_model

__all__ = ["MODEL_NAMES", "nominal_model"]


def nominal_model(cfg: Mapping[str, Any], name: str | None = None) -> ModalModel:
    """The nominal meter model ``name`` (default ``cfg["model"]["name"]``) built from the config."""
    name = cfg["model"]["name"] if name is None else name
    if name == "paper":
        return paper_model(build(PaperModelParams, cfg["model"]["paper"], "model.paper"))
    if name == "fem":
        from meter.fem import FemParams, fem_model

        return fem_model(build(FemParams, cfg["fem"], "fem"))
    raise ConfigError(f"unknown model name {name!r} (known: {', '.join(MODEL_NAMES)})")
