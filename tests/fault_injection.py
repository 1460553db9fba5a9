"""Faults injected in process for the signal tests: the linear tier with a settle and a hook
after each advance, and a signal sent to this process."""
from __future__ import annotations

import os
import time


def linear_model_that(monkeypatch, *, settle=None, advance_hook=None):
    """Make the planner build the linear tier with ``settle()`` as its settle (none: settled) and
    ``advance_hook(model)`` after each advance."""
    from wavegym.models.linear import LinearTank

    settle_action = settle

    class Tank(LinearTank):
        settled = settle_action is None

        def settle(self):
            settle_action()

        def advance(self, t_end):
            super().advance(t_end)
            if advance_hook is not None:
                advance_hook(self)

    def build(plan_, scene, backend=None):
        return Tank(scene.probes, scene.depth, output_dt=scene.output.dt, motion=scene.motion())

    monkeypatch.setattr("wavegym.plan.build_model", build)


def kill_self(sig):
    os.kill(os.getpid(), sig)
    time.sleep(0.5)  # the handler runs at the next bytecode
