"""The team of threads that the CPU loop keeps through a run of steps (wavegym.sph.team).

* Every task of every round runs exactly once, whoever takes it, with as many members as
  threads and with more members than threads (some then run one after another).
* The driver never waits for a member: alone it finishes every round.
* A member leaves a stopped team at once and an idle one after its naps.
* The solver's runs with a team are bitwise the runs without one (tests/test_sph_stepping.py).
"""
from __future__ import annotations

import time

import numba as nb
import numpy as np
import pytest
from numba import prange

from wavegym.sph import team

ROUNDS = 400


@nb.njit
def _tasks(Q, gen, hits, who, r, member, from_end):
    while True:
        k = team.claim(Q, gen, from_end)
        if k < 0:
            return
        hits[r, k] += 1
        who[r, k] = member
        team.finished(Q)


@nb.njit
def _drive(Q, counts, hits, who, wait_for_member):
    for r in range(counts.shape[0]):
        gen = team.open_round(Q, r % 3 + 1, counts[r])
        if r == 0 and wait_for_member:  # (the solver's driver never waits: this shows a member took part
            k = 0                       # even where the machine is busy and the members start late)
            while team.atomic_load(Q, team.DONE) == 0 and k < 2_000_000:
                team.yield_core()
                k += 1
        _tasks(Q, gen, hits, who, r, 0, False)
        team.wait_round(Q, counts[r])
        for k in range(counts[r]):  # every task done when the round returns
            if hits[r, k] != 1:
                return r
    team.stop(Q)
    return -1


@nb.njit
def _serve(Q, hits, who, member):
    seen = 0
    while True:
        gen = team.next_round(Q, seen)
        if gen < 0:
            return
        seen = gen
        # the round's number is its index + 1 (the driver opens them in order from a fresh array)
        _tasks(Q, gen, hits, who, gen - 1, member, True)


@nb.njit(parallel=True)
def _team(Q, counts, hits, who, members, failed, wait_for_member=False):
    for m in prange(members):
        if m == 0:
            failed[0] = _drive(Q, counts, hits, who, wait_for_member)
        else:
            _serve(Q, hits, who, m)


def _counts(seed=0):
    return np.random.default_rng(seed).integers(0, 70, ROUNDS)


@pytest.mark.parametrize("extra", [0, 2])
def test_every_task_of_every_round_runs_once(extra, two_threads):
    members = nb.get_num_threads() + extra
    counts = _counts()
    counts[0] = 69
    hits = np.zeros((ROUNDS, 70), np.int64)
    who = np.full((ROUNDS, 70), -1, np.int64)
    failed = np.zeros(1, np.int64)
    _team(team.control(), counts, hits, who, members, failed, nb.get_num_threads() >= 2)
    assert failed[0] == -1
    for r, c in enumerate(counts):
        assert (hits[r, :c] == 1).all() and (hits[r, c:] == 0).all(), f"round {r}"
    if nb.get_num_threads() >= 2:  # the other members took part, from the end of the round
        assert who[0, counts[0] - 1] > 0


def test_the_driver_alone_finishes_every_round():
    counts = _counts(1)
    hits = np.zeros((ROUNDS, 70), np.int64)
    who = np.full((ROUNDS, 70), -1, np.int64)
    assert _drive(team.control(), counts, hits, who, False) == -1
    assert (hits.sum(axis=1) == counts).all() and (who[hits > 0] == 0).all()


def test_a_member_leaves_a_stopped_team_at_once_and_an_idle_one_after_its_naps():
    hits = np.zeros((1, 1), np.int64)
    who = np.zeros((1, 1), np.int64)
    Q = team.control()
    team.stop(Q)
    _serve(Q, hits, who, 1)
    assert team.next_round(Q, 0) == -1  # a stopped team: the first look sends the member home
    # an idle member waits SPINS + YIELDS + IDLE_NAPS times, then leaves (a count, not a clock)
    last = team.SPINS + team.YIELDS + team.IDLE_NAPS
    assert team.backoff(last - 1) and not team.backoff(last)
    t0 = time.perf_counter()
    _serve(team.control(), hits, who, 1)  # no round ever opens
    assert time.perf_counter() - t0 >= team.IDLE_NAPS * team.NAP_US * 1e-6  # it napped before it left
    assert hits.sum() == 0
