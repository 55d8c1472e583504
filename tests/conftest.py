"""Test-suite configuration shared by every module.

Hypothesis profiles. The default, "reproducible", derandomizes every property test (the same examples on
every run, no example database), so that a CI run at a given commit passes or fails the same way each
time. `pytest --hypothesis-profile=explore` draws fresh random examples instead: that is how new edge
cases are found, and a failure found so gets pinned as an explicit example or a plain test.
"""
from hypothesis import settings

settings.register_profile("reproducible", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile("reproducible")
