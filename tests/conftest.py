"""One hypothesis set-up for the whole suite.

Two profiles, chosen by HYPOTHESIS_PROFILE, else `ci` when the environment variable CI is set
and `dev` otherwise:

- `dev`: random examples, so that every local run may find something new;
- `ci`: derandomized, so that a run is repeatable from the commit alone, and no example
  database is written.

Neither has a deadline or the too-slow health check: on a loaded machine a slow example is not
a wrong one, and the speed of the code is measured by the scripts of bench/, not by tests.
"""

import os

from hypothesis import HealthCheck, settings

_NOT_TIMED = [HealthCheck.too_slow]

settings.register_profile("dev", deadline=None, suppress_health_check=_NOT_TIMED)
settings.register_profile(
    "ci",
    deadline=None,
    suppress_health_check=_NOT_TIMED,
    derandomize=True,
    database=None,
    print_blob=True,
)
_DEFAULT = "ci" if os.environ.get("CI") else "dev"
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE") or _DEFAULT)
