"""Shared test settings: the hypothesis profiles of the generated-garbage tests.

``ci`` (the default, used by ``make test``) is deterministic (``derandomize``: the examples
follow from each test's source, so every run and every machine tries the same inputs), keeps
no example database, and bounds every test by an explicit example count; ``deadline=None``
because a loader's first call pays for imports. ``HYPOTHESIS_PROFILE=deep`` tries far more,
randomised, to look for new failures by hand.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile("ci", max_examples=60, deadline=None, derandomize=True, database=None,
                          print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                                 HealthCheck.function_scoped_fixture])
settings.register_profile("deep", max_examples=2000, deadline=None, derandomize=False,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                                 HealthCheck.function_scoped_fixture])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
