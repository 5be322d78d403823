"""Rollout fingerprints for the thread-count test (run as ``python -m tests.thread_probe``).

Prints one JSON object: for each case ``"<scenario>|<policy>"`` the SHA-256 of every step's
craft states, observations and rewards, plus ``"_panel_solves"``: how many panel systems the
CAS solved (so the test knows that the code that used to depend on the thread count ran).
The parent process runs this with different ``OMP_NUM_THREADS`` / ``OPENBLAS_NUM_THREADS``.

Cases: the ``paper`` suite, a sample of ``imazu``, and random scenarios, each for ``--steps``
steps with the policy's and the env's seed 777; plus the reproduction of the thread-count
divergence that was found (``cas`` on ``random_scenario(4242)``, seed 777: apart at step 395
before the panel method used thread-count independent kernels), run for ``LONG_STEPS`` steps.
"""

from __future__ import annotations

import argparse
import hashlib
import json

import numpy as np

import marine_cas_env
from baselines import make_policy
from marine_cas_env.cas import dense
from marine_cas_env.scenarios.random_gen import random_scenario

PAPER = ("paper_fig1", "paper_fig6", "paper_fig7")
IMAZU = ("imazu_01", "imazu_08", "imazu_15", "imazu_22")
RANDOM_SEEDS = (4242, *range(31000, 31019))
LONG_CASE = ("random_4242", "cas")
LONG_STEPS = 420


def cases(policies: tuple[str, ...]) -> list[tuple[str, str]]:
    """(scenario name or ``random_<seed>``, policy) pairs."""
    names = [*PAPER, *IMAZU, *(f"random_{s}" for s in RANDOM_SEEDS)]
    return [(n, p) for p in policies for n in names]


def fingerprint(name: str, policy: str, steps: int) -> str:
    """SHA-256 of a ``steps``-step rollout."""
    scenario = random_scenario(int(name.split("_")[1])) if name.startswith("random_") else name
    env = marine_cas_env.parallel_env(scenario)
    obs, infos = env.reset(seed=777)
    pol = make_policy(policy, env)
    pol.reset(seed=777)
    h = hashlib.sha256()
    for _ in range(steps):
        if not env.agents:
            break
        obs, rewards, _, _, infos = env.step(pol.act(obs, infos))
        h.update(env.world.eta.tobytes())
        for a in sorted(obs):
            h.update(np.asarray(obs[a]).tobytes())
            h.update(np.float64(rewards[a]).tobytes())
    env.close()
    return h.hexdigest()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policies", nargs="+", default=["cas", "velocity_obstacle"])
    parser.add_argument("--steps", type=int, default=60)
    args = parser.parse_args()
    solves = {"n": 0}
    real_solve = dense.solve

    def counting_solve(a, b):  # type: ignore[no-untyped-def]
        solves["n"] += 1
        return real_solve(a, b)

    dense.solve = counting_solve
    out: dict[str, object] = {
        f"{n}|{p}": fingerprint(n, p, args.steps) for n, p in cases(tuple(args.policies))
    }
    out[f"{LONG_CASE[0]}|{LONG_CASE[1]}|{LONG_STEPS}"] = fingerprint(*LONG_CASE, LONG_STEPS)
    out["_panel_solves"] = solves["n"]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
