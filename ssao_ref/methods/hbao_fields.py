"""Parameter dataclasses that extend HBAO's: one builder, so HBAO's defaults are written once.

:class:`ssao_ref.DualResolutionParams` and :class:`ssao_ref.pipeline.stages.MultilayerParams` take every
field of :class:`ssao_ref.HBAOParams` (with its default and its checks) except the ones they
set themselves, after fields of their own.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import field

from .hbao import HBAOParams

__all__ = ["hbao_fields", "with_hbao_fields"]


def hbao_fields(exclude: Sequence[str]) -> list[dataclasses.Field]:
    """The fields of :class:`~ssao_ref.HBAOParams` but ``exclude``."""
    return [f for f in dataclasses.fields(HBAOParams) if f.name not in exclude]


def with_hbao_fields(
    name: str,
    own: Sequence[tuple[str, type, object]],
    *,
    exclude: Sequence[str],
    check: Callable[[dict, dict], None],
    module: str,
    doc: str,
    methods: dict | None = None,
) -> type:
    """A frozen dataclass ``name`` with the fields ``own`` (``(name, type, default)``) followed
    by HBAOParams' fields (less ``exclude``), checked by ``check(own_values, hbao_values)`` in
    ``__post_init__``; ``hbao_kwargs()`` returns the HBAO part as keyword arguments."""
    own_names = [n for n, _, _ in own]

    def __post_init__(self):
        values = dataclasses.asdict(self)
        mine = {k: values.pop(k) for k in own_names}
        check(mine, values)

    def hbao_kwargs(self) -> dict:
        """The HBAO parameters, as keyword arguments of :func:`ssao_ref.hbao`."""
        values = dataclasses.asdict(self)
        return {k: v for k, v in values.items() if k not in own_names}

    fields = [(n, t, field(default=d)) for n, t, d in own]
    fields += [(f.name, f.type, field(default=f.default)) for f in hbao_fields(exclude)]
    namespace = {"__post_init__": __post_init__, "hbao_kwargs": hbao_kwargs}
    namespace.update(methods or {})
    cls = dataclasses.make_dataclass(name, fields, frozen=True, namespace=namespace)
    cls.__module__ = module
    cls.__doc__ = doc
    return cls
