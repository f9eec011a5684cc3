"""Settings for every test under this directory (``tests/``, ``sitl_tests/``, the doctests).

Every property test draws the same examples on every run and machine (a seed derived from
the test), and no example database replays what an earlier run found: a CI failure is
reproducible with the same command, and a test never fails "sometimes".
"""

from hypothesis import settings

settings.register_profile("mavplan", derandomize=True, database=None)
settings.load_profile("mavplan")
