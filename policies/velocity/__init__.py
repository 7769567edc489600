"""The reference-free velocity policy: PPO training on :class:`envs.velocity_env.VelocityEnv`."""
