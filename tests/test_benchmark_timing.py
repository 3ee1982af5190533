"""The turns of vs_qp's blocks (benchmarks/timing.py): its ratios rest on them."""

import importlib.util
from pathlib import Path

import numpy as np

_SPEC = importlib.util.spec_from_file_location("timing", Path(__file__).parents[1] / "benchmarks" / "timing.py")
timing = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(timing)

METHODS = ["sns", "daqp", "quadprog", "qpsolvers[daqp]", "qpsolvers[quadprog]", "daqp (call)", "quadprog (call)"]
PAIRED = ["daqp", "quadprog", "daqp (call)", "quadprog (call)"]


def blocks(count=200):
    rng = np.random.default_rng(0)
    return [timing.schedule(METHODS, PAIRED, 100, rng) for _ in range(count)]


def test_every_paired_turn_has_its_own_sns_turn_next_to_it():
    for turns, partners in blocks():
        assert sorted(turns[index] for index in partners) == sorted(PAIRED)
        assert all(turns[sns] == "sns" and abs(index - sns) == 1 for index, sns in partners.items())
        assert len(set(partners.values())) == len(partners) == turns.count("sns")
        assert sorted(name for name in turns if name != "sns") == sorted(METHODS[1:])


def test_no_sns_turn_starts_warm():
    for turns, _ in blocks():
        assert turns[0] != "sns"
        assert all(not (first == second == "sns") for first, second in zip(turns, turns[1:], strict=False))


def test_sns_takes_either_side_of_its_partner():
    sides = {sns - index for _, partners in blocks(50) for index, sns in partners.items()}
    assert sides == {-1, 1}


def test_without_a_paired_method_sns_keeps_its_own_turn():
    turns, partners = timing.schedule(METHODS, [], 100, np.random.default_rng(0))
    assert sorted(turns) == sorted(METHODS) and partners == {}


def test_one_call_per_turn_keeps_one_turn_per_method():
    turns, partners = timing.schedule(METHODS, PAIRED, 1, np.random.default_rng(0))
    assert sorted(turns) == sorted(METHODS) and partners == {}
