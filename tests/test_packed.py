"""The world's arrays in two buffers (``workbench.collision._packed``): one copy, laid out as the compiled proximity call
reads it, and following every obstacle move."""

import os

import numpy as np
import pinocchio as pin
import pytest

from workbench.collision import proximity as prox
from workbench.collision._packed import HEADER, Packed
from workbench.scene.model import Obstacle, Pose, Shape
from workbench.collision.world import World
from workbench.geometry.shapes import se3


def test_views_hold_the_arrays_in_the_two_buffers():
    a = np.arange(12.0).reshape(3, 4)
    b = np.arange(5, dtype=np.int64)
    c = np.arange(24.0).reshape(2, 3, 4)
    e = np.zeros((0, 3))
    p = Packed((a, b, c, e))
    assert p.signature == ("f2", "i1", "f3", "f2")
    for orig, view in zip((a, b, c, e), p.views):
        assert view.dtype == orig.dtype and view.shape == orig.shape and view.flags.c_contiguous
        np.testing.assert_array_equal(view, orig)
    assert np.shares_memory(p.views[0], p.F) and np.shares_memory(p.views[2], p.F)
    assert np.shares_memory(p.views[1], p.I)
    assert not np.shares_memory(p.views[0], a)  # a copy: the originals are replaced by the views, not shared
    p.views[2][1, 2, 3] = -1.0  # a write through a view is in the buffer
    assert -1.0 in p.F
    assert HEADER == 5  # the kernel's unpack reads I[5 k: 5 k + 5]
    header = p.I[:20].reshape(4, 5)  # (offset, ndim, d0, d1, d2) per entry
    assert header[:, 1].tolist() == [2, 1, 3, 2]
    assert header[2, 2:].tolist() == [2, 3, 4] and header[1, 2:].tolist() == [5, 1, 1]


def test_rebind_and_swap_replace_the_originals_only():
    a, b = np.ones(3), np.arange(2, dtype=np.int64)
    other = np.ones(3)  # equal to a, but not a

    class Holder:
        pass

    h = Holder()
    h.a, h.b, h.other, h.n = a, b, other, 7
    p = Packed((a, b))
    p.rebind(h)
    assert h.a is p.views[0] and h.b is p.views[1] and h.other is other and h.n == 7
    swapped = p.swap((b, other, 3, a))
    assert swapped[0] is p.views[1] and swapped[1] is other and swapped[2] == 3 and swapped[3] is p.views[0]


def test_an_integer_array_of_another_width_is_held_as_int64():
    """(numpy's default int is 32 bits on some platforms: the kernels read int64.)"""
    a = np.array([3, -1, 7], dtype=np.int32)
    p = Packed((np.ones(2), a))
    assert p.signature == ("f1", "i1") and p.views[1].dtype == np.int64
    np.testing.assert_array_equal(p.views[1], a)


@pytest.mark.parametrize("bad, message", [
    (np.ones(3, dtype=np.float32), "float64 or integer"),
    (np.ones(3, dtype=bool), "float64 or integer"),
    (np.ones((2, 2, 2, 2)), "1-3 dimensions"),
    (np.ones((4, 4))[:, ::2], "C-contiguous"),
    (3.0, "float64 or integer"),
])
def test_what_cannot_be_packed_is_refused(bad, message):
    with pytest.raises(TypeError, match=message):
        Packed((np.ones(2), bad))


def _world(panda):
    obstacles = (Obstacle("b0", Shape("box", size=(0.2, 0.3, 0.1)), Pose((0.45, 0.1, 0.4))),
                 Obstacle("b1", Shape("box", size=(0.1, 0.1, 0.5)), Pose((0.3, -0.3, 0.3))),
                 Obstacle("cyl", Shape("cylinder", radius=0.05, length=0.4), Pose((0.5, 0.3, 0.3))))
    return World(panda, obstacles)


def _compiled():
    return not os.environ.get("WORKBENCH_NO_NUMBA") and prox._proximity_kernel is not None


def test_the_world_packs_what_the_kernel_unpacks(panda):
    """The packed layout is the kernel's (``SIGNATURE``), and the kernel's views of the buffers are the chain's,
    broad and narrow phases' arrays, entry by entry; the world's tuples and fields are those views (one copy)."""
    world = _world(panda)
    if world.chain is None:
        assert world.packed is None
        return
    assert world.narrow.placement is world.narrow.kernel_args[3]
    assert world.obs_rotation is world.broad.kernel_args[2] and world.broad.centres is world.broad.kernel_args[9]
    held = (world.broad.kernel_args[:-1] + world.narrow.kernel_args
            + (world.pair_joint1, world.pair_joint2, world.support_mask, world.obs_translation, world.obs_half))
    for a in held:  # (an empty array shares no memory with anything)
        assert a.size == 0 or np.shares_memory(a, world.packed.F) or np.shares_memory(a, world.packed.I)
    if not _compiled():
        return
    from workbench.collision import _proximity_kernel as K

    assert world.packed.signature == K.SIGNATURE
    chain, broad, narrow, j1, j2, mask = K.unpack(world.packed.F, world.packed.I)
    expected = (world.chain.kernel_args, world.broad.kernel_args, world.narrow.kernel_args)
    for got, want in zip((chain, broad, narrow), expected):
        assert len(got) == len(want)
        for g, w in zip(got, want):
            if isinstance(w, np.ndarray):
                assert g.dtype == w.dtype and g.shape == w.shape
            np.testing.assert_array_equal(g, w)
    for g, w in ((j1, world.pair_joint1), (j2, world.pair_joint2), (mask, world.support_mask)):
        np.testing.assert_array_equal(g, w)


def test_the_packed_arrays_follow_an_obstacle_move(panda, monkeypatch):
    """After ``set_obstacle_pose`` the compiled call sees the obstacle where it now is: its pairs equal the numpy
    form's (which reads the broad and narrow phases' fields) at configurations near the new pose."""
    world = _world(panda)
    rng = np.random.default_rng(21)
    before = world.packed
    turn = tuple(pin.Quaternion(pin.exp3(np.array([0.3, 0.2, 0.1]))).coeffs())
    world.set_obstacle_pose("b0", Pose((0.35, -0.1, 0.55), turn))
    if world.chain is None:
        return
    assert world.packed is not before
    g = next(info.geom_id for info in world.obstacle_info if info.name == "b0")
    moved = se3(Pose((0.35, -0.1, 0.55), turn)).homogeneous  # where the obstacle is now
    np.testing.assert_array_equal(world.narrow.placement[g], moved)
    np.testing.assert_array_equal(world.geom_placement[g].homogeneous, moved)
    assert np.shares_memory(world.narrow.placement, world.packed.F)
    compared = 0
    for _ in range(80):
        q = rng.uniform(panda.q_lower, panda.q_upper)
        fast = prox.active_pairs(world, q, 0.15)
        with monkeypatch.context() as m:
            m.setattr(prox, "_proximity_kernel", None)
            m.setattr(prox, "_broad_kernel", None)
            m.setattr(prox, "_gjk_kernel", None)
            ref = prox.active_pairs(world, q, 0.15)
        assert np.array_equal(fast.pair, ref.pair)
        np.testing.assert_allclose(fast.d, ref.d, atol=1e-6)
        compared += int(np.sum(world.pair_obstacle[fast.pair] == 0))
    assert compared > 10  # the moved obstacle's own pairs were among them
