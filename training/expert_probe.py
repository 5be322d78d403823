"""How well can a student predict an expert's action from the observation? (docs/training.md §3.3)

``python -m training.expert_probe --expert velocity_obstacle --pairs 40000``

Collects ``pairs`` decisions of the expert alone (round 0 of a config's imitation stage: its
sampler, env and seed, with the expert replaced), splits them by episode order (the first 85 %
to train on, the last 15 % held out), fits the config's actor for ``epochs`` passes with the
stage's loss (``training/imitation.py``) and prints the held-out mean squared error of each
action component beside its variance: a ratio near 1 means the action is not a function of
what the student sees.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

DEFAULT_CONFIG = Path(__file__).resolve().parent / "configs" / "ppo_dagger.yaml"


def probe(config: Path, expert: str, pairs: int, epochs: int, held_out: float = 0.15) -> dict[str, object]:
    """Collect, fit and score as the module docstring says; returns the figures."""
    import torch

    from training.imitation import collect_round, fit_normalizer, fit_student, make_model
    from training.train import TrainConfig
    from training.vec_env import MultiAgentVecEnv

    cfg = TrainConfig.from_yaml(config)
    if cfg.imitation is None:
        raise ValueError(f"{config} has no imitation section")
    if not 0.0 < held_out < 1.0:
        raise ValueError(f"held_out must lie in (0, 1), got {held_out}")
    torch.set_num_threads(cfg.torch_threads)
    imitation = dataclasses.replace(cfg.imitation, expert=expert, agent_steps_per_iteration=pairs, epochs=epochs)
    obs, act, stats = collect_round(cfg, imitation, 0, None, None)
    cut = int(len(obs) * (1.0 - held_out))
    normalizer = fit_normalizer(obs[:cut], clip=float(cfg.normalize.get("clip_obs", 10.0)))
    venv = MultiAgentVecEnv(cfg.sampler, n_envs=1, max_agents=cfg.max_agents, seed=cfg.seed)
    try:
        model = make_model(cfg, venv)
        fit_student(model, normalizer, obs[:cut], act[:cut], imitation, np.random.default_rng(cfg.seed))
        with torch.no_grad():
            x = torch.as_tensor(normalizer(obs[cut:]))
            pred = model.policy.action_net(model.policy.mlp_extractor.forward_actor(x)).numpy()
    finally:
        venv.close()
    test = act[cut:]
    return {
        "expert": expert,
        "pairs": int(len(obs)),
        "episodes": stats["episodes"],
        "held_out_mse": [round(float(x), 4) for x in np.mean((pred - test) ** 2, axis=0)],
        "held_out_variance": [round(float(x), 4) for x in test.var(axis=0)],
        "yaw_at_bound": float(np.mean(np.abs(act[:, 1]) > 0.99)),
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.expert_probe", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="training config with an imitation section")
    parser.add_argument("--expert", required=True, help="scripted policy name (baselines/registry.py)")
    parser.add_argument("--pairs", type=int, default=40_000, help="expert decisions to collect")
    parser.add_argument("--epochs", type=int, default=12, help="passes of the fit")
    args = parser.parse_args(argv)
    print(json.dumps(probe(args.config, args.expert, args.pairs, args.epochs), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
