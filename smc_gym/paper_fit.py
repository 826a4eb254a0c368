"""``python -m smc_gym.paper_fit``: the Table 1 search of :mod:`smc_gym.paper.fit` (the documented command)."""
import sys

from .paper.fit import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())
