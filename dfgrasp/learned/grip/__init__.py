"""``rl-grip``: a grip-force controller learned in the grasp environment with stable-baselines3.

- ``controller``: what the policy observes (pad forces, finger gap and velocity, slip speed,
  phase, the perceived box and its own last command: what a robot senses) and how its action
  becomes a force; the policy the benchmark runs;
- ``env``: the training environment, episodes over generated training instances of all 26
  types (seeds from ``TRAINING_SEED_BASE`` on, never a suite's), with the training reward;
- ``train``: ``bench train grip``, seeded PPO, its learning curve and the checkpoint;
- ``checkpoint``: save, load and refuse; ``method``: the ``rl-grip`` method.

``controller`` and ``env`` need neither torch nor stable-baselines3 (the ``rl`` extra); the
rest import them when first used.
"""
