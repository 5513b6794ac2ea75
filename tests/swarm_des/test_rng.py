"""The RNG tree: streams addressed by key, reproducible, independent of creation order."""

import numpy as np

from swarm_des.rng import BufferedUniform, RngTree


def test_same_seed_same_streams():
    a, b = RngTree(42), RngTree(42)
    assert a.robot(5).random(3).tolist() == b.robot(5).random(3).tolist()
    assert a.subsystem("radio").random() == b.subsystem("radio").random()


def test_streams_do_not_depend_on_creation_order():
    first = RngTree(1)
    first.robot(0)
    first.robot(1)
    x = first.robot(7).random()
    assert RngTree(1).robot(7).random() == x  # no other robot created first


def test_streams_differ():
    t = RngTree(3)
    draws = {t.robot(i).random() for i in range(20)}
    draws |= {t.subsystem("radio").random(), t.sensing(0).random(), t.subsystem("x").random()}
    assert len(draws) == 23
    assert RngTree(4).robot(0).random() != t.robot(0).random()


def test_buffered_uniform_matches_direct_draws():
    direct = np.random.Generator(np.random.PCG64(5)).random(10).tolist()
    buf = BufferedUniform(np.random.Generator(np.random.PCG64(5)), block=4)
    assert [buf.next() for _ in range(4)] == direct[:4]


def test_child_seeds_distinct():
    t = RngTree(9)
    assert len({t.child_seed(i) for i in range(100)}) == 100
