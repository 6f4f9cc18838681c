"""Parameter fields that carry their default, unit and documentation (stdlib only).

The numerical libraries (``meter``, ``stewart``, ``estimator``) and the bench describe every tunable
number once, where it is used: as a field of a frozen parameter dataclass, declared with :func:`param`
(a leaf value) or :func:`table` (a nested parameter dataclass). The field's metadata holds the default
as written (plain Python: lists, not arrays), its unit and its documentation, so that

* a library works without any config file: ``LowPassParams()`` is the documented default;
* :func:`documented` writes the numpydoc ``Parameters`` section of the class from the same metadata;
* the bench generates its commented TOML defaults and ``bench config show`` from it.

This module depends on nothing but the standard library, so every library can import it without
depending on another library or on ``bench``.
"""

from __future__ import annotations

import copy
import dataclasses
import inspect
import textwrap
from typing import Any

#: Metadata keys of a documented field.
DEFAULT, UNIT, DOC, TABLE = "paramdoc_default", "paramdoc_unit", "paramdoc_doc", "paramdoc_table"

#: Attribute of a :func:`documented` class holding its hand-written docstring (before the generated section).
CLASS_DOC = "__paramdoc__"


def param(default: Any, unit: str, doc: str) -> Any:
    """A dataclass field with a default, its unit and its documentation.

    Parameters
    ----------
    default
        The default as plain Python (bool, int, float, str, or a list/tuple of them); a mutable default
        is deep-copied for every instance.
    unit : str
        SI unit of the value, e.g. ``"Hz"``, ``"m/s^2"``; ``"-"`` for dimensionless numbers, ``""`` for
        names, flags and other values without a unit.
    doc : str
        What the value means and why the default was chosen (which reading of the paper, and why).
    """
    meta = {DEFAULT: default, UNIT: unit, DOC: " ".join(doc.split())}
    if isinstance(default, list | dict):
        return dataclasses.field(default_factory=lambda: copy.deepcopy(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def table(cls: type, doc: str = "") -> Any:
    """A dataclass field holding the nested parameter dataclass ``cls`` (default: ``cls()``)."""
    return dataclasses.field(default_factory=cls, metadata={TABLE: cls, DOC: " ".join(doc.split())})


def is_table(f: dataclasses.Field) -> bool:
    """Whether ``f`` was declared with :func:`table`."""
    return TABLE in f.metadata


def is_param(f: dataclasses.Field) -> bool:
    """Whether ``f`` was declared with :func:`param`."""
    return DEFAULT in f.metadata


def config_fields(cls: type) -> list[dataclasses.Field]:
    """The fields of ``cls`` declared with :func:`param` or :func:`table`, in declaration order."""
    return [f for f in dataclasses.fields(cls) if f.init and (is_param(f) or is_table(f))]


def default_tree(cls: type) -> dict[str, Any]:
    """The defaults of ``cls`` as a plain nested dict (lists for sequences), as a TOML file holds them."""
    out: dict[str, Any] = {}
    for f in config_fields(cls):
        out[f.name] = default_tree(f.metadata[TABLE]) if is_table(f) else _plain(f.metadata[DEFAULT])
    return out


def _plain(value: Any) -> Any:
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return copy.deepcopy(value)


def class_doc(cls: type) -> str:
    """The hand-written docstring of ``cls`` (without the generated ``Parameters`` section)."""
    return getattr(cls, CLASS_DOC, None) or inspect.cleandoc(cls.__doc__ or "")


def documented(cls: type) -> type:
    """Class decorator: append the numpydoc ``Parameters`` section generated from the field metadata.

    Apply it above ``@dataclass``. Fields declared without :func:`param`/:func:`table` are left out.
    """
    own = inspect.cleandoc(cls.__doc__ or "")
    setattr(cls, CLASS_DOC, own)
    lines = ["Parameters", "----------"]
    for f in config_fields(cls):
        kind = f.metadata[TABLE].__name__ if is_table(f) else str(f.type)
        lines.append(f"{f.name} : {kind}")
        text = f.metadata[DOC]
        unit = f.metadata.get(UNIT, "")
        if unit:
            text = f"{text} [{unit}]" if text else f"[{unit}]"
        if is_param(f):
            text = f"{text} Default: ``{f.metadata[DEFAULT]!r}``."
        lines += textwrap.wrap(text, 100, initial_indent="    ", subsequent_indent="    ",
                               break_on_hyphens=False, break_long_words=False) or ["    (see its class)"]
    cls.__doc__ = own + "\n\n" + "\n".join(lines) + "\n"
    return cls
