"""PPO training, evaluation, scripted baseline and success-rate reports."""
