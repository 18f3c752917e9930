"""Parameter dataclasses that extend a kernel's: one builder, so a kernel's defaults are written
once.

:class:`ssao_ref.DualResolutionParams` and :class:`ssao_ref.pipeline.stages.MultilayerParams` take every
field of :class:`ssao_ref.HBAOParams` (with its default and its checks) except the ones they
set themselves, after fields of their own (:func:`with_hbao_fields`); the limit and spread
effects of GTAO and the N.V estimator extend :class:`ssao_ref.GTAOParams` and
:class:`ssao_ref.HBAOPlusParams` the same way (:func:`with_fields`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import field

from .hbao import HBAOParams

__all__ = ["hbao_fields", "with_fields", "with_hbao_fields"]


def hbao_fields(exclude: Sequence[str]) -> list[dataclasses.Field]:
    """The fields of :class:`~ssao_ref.HBAOParams` but ``exclude``.

    Parameters
    ----------
    exclude : sequence of str
        Field names left out.

    Returns
    -------
    list of dataclasses.Field
        The other fields, in HBAOParams' order.
    """
    return [f for f in dataclasses.fields(HBAOParams) if f.name not in exclude]


def with_fields(
    name: str,
    base: type,
    own: Sequence[tuple[str, type, object]],
    *,
    exclude: Sequence[str],
    check: Callable[[dict, dict], None],
    module: str,
    doc: str,
    methods: dict | None = None,
) -> type:
    """A frozen dataclass ``name`` with the fields ``own`` (``(name, type, default)``) followed
    by the fields of the dataclass ``base`` (less ``exclude``), checked by
    ``check(own_values, base_values)`` in ``__post_init__``; ``kernel_kwargs()`` returns the
    ``base`` part as keyword arguments (of the kernel ``base`` parametrizes).

    Parameters
    ----------
    name : str
        The class's name.
    base : type
        The dataclass whose fields (with their defaults) follow the own ones.
    own : sequence of (str, type, object)
        The class's own fields, ``(name, type, default)``, first.
    exclude : sequence of str
        Fields of ``base`` left out.
    check : callable
        ``check(own_values, base_values)``, raising ValueError on bad values; run by
        ``__post_init__`` with two dicts of field values.
    module : str
        The class's ``__module__`` (where its documentation is found).
    doc : str
        The class's docstring (it documents every field, the base's too).
    methods : dict, optional
        More methods or properties of the class, by name.

    Returns
    -------
    type
        The frozen dataclass.
    """
    own_names = [n for n, _, _ in own]

    def __post_init__(self):
        values = dataclasses.asdict(self)
        mine = {k: values.pop(k) for k in own_names}
        check(mine, values)

    def kernel_kwargs(self) -> dict:
        """The kernel's parameters, as keyword arguments of the kernel."""
        values = dataclasses.asdict(self)
        return {k: v for k, v in values.items() if k not in own_names}

    fields = [(n, t, field(default=d)) for n, t, d in own]
    fields += [(f.name, f.type, field(default=f.default))
               for f in dataclasses.fields(base) if f.name not in exclude]
    namespace = {"__post_init__": __post_init__, "kernel_kwargs": kernel_kwargs,
                 "hbao_kwargs": kernel_kwargs}
    namespace.update(methods or {})
    cls = dataclasses.make_dataclass(name, fields, frozen=True, namespace=namespace)
    cls.__module__ = module
    cls.__doc__ = doc
    return cls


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
    ``__post_init__``; ``hbao_kwargs()`` returns the HBAO part as keyword arguments
    (:func:`with_fields` of :class:`~ssao_ref.HBAOParams`).

    Parameters
    ----------
    name, own, exclude, check, module, doc, methods
        As in :func:`with_fields` (``check`` receives the HBAO values second).

    Returns
    -------
    type
        The frozen dataclass.
    """
    return with_fields(name, HBAOParams, own, exclude=exclude, check=check, module=module,
                       doc=doc, methods=methods)
