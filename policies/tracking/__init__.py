"""RL reference tracking: PPO training (rsl-rl), the trained policy folder and the controller
that runs it on a ``Robot``, evaluation on ``SimRobot``, and the figures."""
