"""``fast_frozen``: a frozen dataclass built at the cost of a plain one.

A frozen dataclass's generated ``__init__`` stores each field through ``object.__setattr__``, since its own
``__setattr__`` refuses writes: about 0.4 µs a field on the machines we measure on, 5.6 µs for the 13 fields of
a ``PairSet``, built every iteration (a ``Snapshot`` has 30). ``fast_frozen`` replaces that ``__init__`` by one
that writes the instance dictionary in one call (2 µs for 13 fields). Everything else stays the dataclass's own:
the instance is still frozen (assignment raises ``FrozenInstanceError``), and ``fields``, ``replace``,
equality, ``repr`` and pickling are unchanged. Defaults and default factories are honoured. A class whose
``__init__`` does more than store its fields is refused: ``__post_init__``, slots, ``init=False``, keyword-only
or ``InitVar`` fields (the generated ``__init__`` must take exactly the dataclass's parameters, in order).
"""

from __future__ import annotations

import dataclasses
import inspect

# The generated code's own names: no field name can start with this prefix and a double underscore together.
_P = "__fast_frozen_"


def fast_frozen(cls: type) -> type:
    """Decorate a ``@dataclass(frozen=True)`` class (apply it above the dataclass decorator)."""
    name = cls.__qualname__
    params = getattr(cls, "__dataclass_params__", None)
    if params is None or not params.frozen:
        raise TypeError(f"fast_frozen: {name} is not a frozen dataclass")
    if hasattr(cls, "__post_init__") or hasattr(cls, "__slots__"):
        raise TypeError(f"fast_frozen: {name} has __post_init__ or slots, which the fast __init__ would skip")
    fields = dataclasses.fields(cls)
    expected = [p.name for p in list(inspect.signature(cls.__init__).parameters.values())[1:]]
    if expected != [f.name for f in fields] or any(f.kw_only is True for f in fields):
        raise TypeError(f"fast_frozen: {name}.__init__ takes {expected}, not its fields in order "
                        "(init=False, keyword-only or InitVar fields)")
    namespace: dict = {f"{_P}MISSING": dataclasses.MISSING}
    args, body = [], []
    for f in fields:
        if f.default is not dataclasses.MISSING:
            namespace[f"{_P}default_{f.name}"] = f.default
            args.append(f"{f.name}={_P}default_{f.name}")
        elif f.default_factory is not dataclasses.MISSING:
            namespace[f"{_P}factory_{f.name}"] = f.default_factory
            args.append(f"{f.name}={_P}MISSING")
            body.append(f"    if {f.name} is {_P}MISSING:\n        {f.name} = {_P}factory_{f.name}()")
        else:
            args.append(f.name)
    body.append(f"    {_P}self.__dict__.update(" + ", ".join(f"{f.name}={f.name}" for f in fields) + ")")
    source = f"def __init__({_P}self, {', '.join(args)}):\n" + "\n".join(body) + "\n"
    exec(source, namespace)  # noqa: S102 (generated from the field names, as dataclasses itself does)
    init = namespace["__init__"]
    init.__qualname__ = f"{name}.__init__"
    init.__module__ = cls.__module__
    init.__doc__ = cls.__init__.__doc__
    cls.__init__ = init
    return cls
