"""``fast_frozen``: the frozen dataclasses built every iteration keep every property of a frozen dataclass."""

import dataclasses
import pickle

import numpy as np
import pytest

from workbench._records import fast_frozen
from workbench.planner.snapshot import Event, Snapshot
from workbench.proximity import PairSet


@dataclasses.dataclass(frozen=True)
class Plain:
    a: int
    b: np.ndarray
    c: str = "c"
    d: dict = dataclasses.field(default_factory=dict)


@fast_frozen
@dataclasses.dataclass(frozen=True)
class Fast:
    a: int
    b: np.ndarray
    c: str = "c"
    d: dict = dataclasses.field(default_factory=dict)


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
    assert pickle.loads(pickle.dumps(fast)).__dict__.keys() == fast.__dict__.keys()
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

    for cls in (Mutable, WithPost, NotInit):
        with pytest.raises(TypeError, match="fast_frozen"):
            fast_frozen(cls)


def test_the_per_iteration_records_use_it():
    for cls in (PairSet, Snapshot, Event):
        names = cls.__init__.__code__.co_names  # the dataclass's own __init__ goes through object.__setattr__
        assert "update" in names and "__setattr__" not in names
        with pytest.raises(dataclasses.FrozenInstanceError):
            object.__new__(cls).__setattr__("iteration", 1)
