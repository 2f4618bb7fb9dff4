"""Shared test hooks: lines tests report into the run's closing summary (e.g. the Slurm tests'
array sizes, resubmissions and wall times), so that a CI log shows them."""

from __future__ import annotations

import pytest

REPORTED: list[str] = []


@pytest.fixture
def report():
    """``report(line)``: a line for the test run's summary ("reported by the tests")."""
    return REPORTED.append


def pytest_terminal_summary(terminalreporter):
    if REPORTED:
        terminalreporter.section("reported by the tests")
        for line in REPORTED:
            terminalreporter.write_line(line)
