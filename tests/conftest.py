"""Test-suite settings. Hypothesis runs derandomized by default, so a run is reproducible (CI sees the
same examples every time); HYPOTHESIS_PROFILE=explore draws fresh examples to hunt for new failures."""
import os

import matplotlib
from hypothesis import settings

matplotlib.use("Agg")

settings.register_profile("repro", derandomize=True, deadline=None)
settings.register_profile("explore", derandomize=False, deadline=None, max_examples=1000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repro"))
