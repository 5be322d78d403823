"""RL training, evaluation harness and the learned-versus-scripted benchmark."""
