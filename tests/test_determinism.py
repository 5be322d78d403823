"""Bit-exact reproducibility from a seed, over many steps and across processes.

PettingZoo's own ``parallel_seed_test`` only compares the first step (ECOSYSTEM.md), hence these.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from marine_cas_env import get_scenario
from marine_cas_env.core.comms import CommsParams
from tests.helpers import assert_same, digest_rollout

CONFIGS = {
    "kf": {"collision_ends": "none"},
    "truth": {"collision_ends": "none", "tracker": "truth"},
    "otter-agent": {"collision_ends": "agent", "dynamics": "otter"},
}


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_same_seed_same_300_steps(name: str) -> None:
    a, ha = digest_rollout("paper_fig1", 7, 300, **CONFIGS[name])
    b, hb = digest_rollout("paper_fig1", 7, 300, **CONFIGS[name])
    assert ha == hb
    assert_same(a, b)


def test_different_seed_differs() -> None:
    _, ha = digest_rollout("paper_fig1", 7, 50, collision_ends="none")
    _, hb = digest_rollout("paper_fig1", 8, 50, collision_ends="none")
    assert ha != hb


def test_lossy_delayed_comms_and_missed_detections_are_seeded() -> None:
    scenario = dataclasses.replace(
        get_scenario("paper_fig1"), comms=CommsParams(loss_probability=0.3, delay_steps=2)
    )
    a, ha = digest_rollout(scenario, 3, 150, detection_probability=0.7, collision_ends="none")
    b, hb = digest_rollout(scenario, 3, 150, detection_probability=0.7, collision_ends="none")
    assert ha == hb
    assert_same(a, b)
    _, hc = digest_rollout(scenario, 4, 150, detection_probability=0.7, collision_ends="none")
    assert hc != ha


def test_same_seed_across_processes() -> None:
    root = Path(__file__).resolve().parents[1]
    code = (
        "from tests.helpers import digest_rollout;"
        "print(digest_rollout('paper_fig1', 11, 300, collision_ends='none')[1])"
    )
    outs = [
        subprocess.run(
            [sys.executable, "-c", code],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
            env={"PYTHONHASHSEED": str(k), "PATH": ""},
        ).stdout.strip()
        for k in (1, 2)
    ]
    _, here = digest_rollout("paper_fig1", 11, 300, collision_ends="none")
    assert outs[0] == outs[1] == here
