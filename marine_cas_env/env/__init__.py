"""The PettingZoo environment: config, actions, observations, rewards, the ParallelEnv."""
