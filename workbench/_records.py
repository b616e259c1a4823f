"""``fast_frozen``: a frozen dataclass built at the cost of a plain one.

A frozen dataclass's generated ``__init__`` stores each field through ``object.__setattr__``, since its own
``__setattr__`` refuses writes: about 0.4 µs a field on the machines we measure on, 5.6 µs for the 13 fields of
a ``PairSet``, built every iteration (a ``Snapshot`` has 31). ``fast_frozen`` replaces that ``__init__`` by one
that writes the instance dictionary in one call (2 µs for 13 fields). Everything else stays the dataclass's own:
the instance is still frozen (assignment raises ``FrozenInstanceError``), and ``fields``, ``replace``,
equality, ``repr`` and pickling are unchanged. Defaults and default factories are honoured; a class with
``__post_init__``, slots, ``init=False`` or keyword-only fields is refused (the replacement would skip what they do).
"""

from __future__ import annotations

import dataclasses


def fast_frozen(cls: type) -> type:
    """Decorate a ``@dataclass(frozen=True)`` class (apply it above the dataclass decorator)."""
    params = getattr(cls, "__dataclass_params__", None)
    if params is None or not params.frozen:
        raise TypeError(f"fast_frozen: {cls.__qualname__} is not a frozen dataclass")
    if hasattr(cls, "__post_init__") or hasattr(cls, "__slots__"):
        raise TypeError(f"fast_frozen: {cls.__qualname__} has __post_init__ or slots, which the fast __init__ skips")
    namespace: dict = {"MISSING": dataclasses.MISSING}
    args, body = [], []
    fields = dataclasses.fields(cls)
    for f in fields:
        if not f.init or f.kw_only is True:
            raise TypeError(f"fast_frozen: {cls.__qualname__}.{f.name} is an init=False or keyword-only field")
        if f.default is not dataclasses.MISSING:
            namespace[f"_default_{f.name}"] = f.default
            args.append(f"{f.name}=_default_{f.name}")
        elif f.default_factory is not dataclasses.MISSING:
            namespace[f"_factory_{f.name}"] = f.default_factory
            args.append(f"{f.name}=MISSING")
            body.append(f"    if {f.name} is MISSING:\n        {f.name} = _factory_{f.name}()")
        elif any(a.count("=") for a in args):
            raise TypeError(f"fast_frozen: {cls.__qualname__}.{f.name} has no default after fields that have one")
        else:
            args.append(f.name)
    body.append("    self.__dict__.update(" + ", ".join(f"{f.name}={f.name}" for f in fields) + ")")
    source = f"def __init__(self, {', '.join(args)}):\n" + "\n".join(body) + "\n"
    exec(source, namespace)  # noqa: S102 (generated from the field names, as dataclasses itself does)
    init = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__module__ = cls.__module__
    init.__doc__ = cls.__init__.__doc__
    cls.__init__ = init
    return cls
