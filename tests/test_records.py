"""``fast_frozen``: the frozen dataclasses built every iteration keep every property of a frozen dataclass."""

import dataclasses
import pickle

import numpy as np
import pytest

from workbench._records import fast_frozen
from workbench.planner.snapshot import Event, Snapshot
from workbench.collision.proximity import PairSet


def _record(name: str) -> type:
    """A fresh frozen dataclass (fast_frozen changes the class it decorates: the two below are separate)."""

    @dataclasses.dataclass(frozen=True)
    class Record:
        a: int
        b: np.ndarray
        c: str = "c"
        d: dict = dataclasses.field(default_factory=dict)

    Record.__name__ = Record.__qualname__ = name  # pickle finds it under this module-level name
    return Record


Plain = _record("Plain")
Fast = fast_frozen(_record("Fast"))


def test_a_fast_frozen_dataclass_behaves_as_the_dataclass():
    b = np.arange(3.0)
    fast, plain = Fast(1, b), Plain(1, b)
    assert fast.__dict__ == {"a": 1, "b": b, "c": "c", "d": {}}
    assert Fast(1, b, "x", {"k": 1}).__dict__ == Plain(1, b, "x", {"k": 1}).__dict__
    assert Fast(a=2, b=b, d={"k": 2}).d == {"k": 2}
    assert Fast(1, b).d is not fast.d  # a fresh default each time, as the factory gives
    assert repr(fast) == repr(plain).replace("Plain", "Fast")
    assert Fast(1, "x") == Fast(1, "x") and Fast(1, "x") != Fast(2, "x")
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.a = 3
    assert dataclasses.replace(fast, c="z").c == "z"
    assert list(fast.__dict__) == ["a", "b", "c", "d"]  # the fields' order
    again = pickle.loads(pickle.dumps(Fast(1, "b", "c", {"k": [1]})))
    assert again == Fast(1, "b", "c", {"k": [1]}) and list(again.__dict__) == ["a", "b", "c", "d"]
    with pytest.raises(TypeError):
        Fast(1)  # a field without default is required
    with pytest.raises(TypeError):
        Fast(1, b, "c", {}, "extra")


def test_classes_the_fast_init_would_break_are_refused():
    @dataclasses.dataclass
    class Mutable:
        a: int

    @dataclasses.dataclass(frozen=True)
    class WithPost:
        a: int

        def __post_init__(self):
            pass

    @dataclasses.dataclass(frozen=True)
    class NotInit:
        a: int
        b: int = dataclasses.field(default=0, init=False)

    @dataclasses.dataclass(frozen=True)
    class WithInitVar:
        a: int
        scale: dataclasses.InitVar[float] = 1.0

    @dataclasses.dataclass(frozen=True)
    class KeywordOnly:
        a: int
        b: int = dataclasses.field(default=0, kw_only=True)

    @dataclasses.dataclass(frozen=True, slots=True)
    class Slotted:
        a: int

    for cls in (Mutable, WithPost, NotInit, WithInitVar, KeywordOnly, Slotted):
        with pytest.raises(TypeError, match="fast_frozen"):
            fast_frozen(cls)


def test_field_names_cannot_collide_with_the_generated_code():
    @fast_frozen
    @dataclasses.dataclass(frozen=True)
    class Odd:
        self: int
        MISSING: list = dataclasses.field(default_factory=list)
        _default_self: int = 3

    odd = Odd(1, [2])
    assert (odd.self, odd.MISSING, odd._default_self) == (1, [2], 3)
    assert Odd(self=5).MISSING == [] and Odd(5)._default_self == 3


def test_the_per_iteration_records_use_it():
    from workbench.planner.facet_switch import FacetVectors
    from workbench.planner.snapshot import CellView, DetectorView, GraphView

    for cls in (PairSet, FacetVectors, Snapshot, CellView, GraphView, DetectorView, Event):
        names = cls.__init__.__code__.co_names  # the dataclass's own __init__ goes through object.__setattr__
        assert "update" in names and "__setattr__" not in names
        with pytest.raises(dataclasses.FrozenInstanceError):
            object.__new__(cls).__setattr__("iteration", 1)
