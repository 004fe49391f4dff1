"""Fault-injection tests use the integration harness (real processes from install/)."""

from tests.integration.conftest import system  # noqa: F401  (fixture)
