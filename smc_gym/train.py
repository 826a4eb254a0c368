"""``python -m smc_gym.train``: train an RL agent; see :mod:`smc_gym.rl.train` for the options."""
import sys

from .rl.train import main

if __name__ == "__main__":
    sys.exit(main())
