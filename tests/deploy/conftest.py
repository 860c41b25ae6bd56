"""pytest hooks of the deploy tests (test_replicas.py): the figures the cases measure,
printed in a section of their own at the end of the run, and the stack's last log
lines added to the report of a case that fails."""

import pytest

FIGURES = pytest.StashKey[list]()


@pytest.fixture(scope="session")
def figures(request):
    """(case, text) of every figure measured in the run, in order."""
    return request.config.stash.setdefault(FIGURES, [])


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    stack = getattr(item, "funcargs", {}).get("stack")
    if report.when == "call" and report.failed and stack is not None:
        try:
            tail = stack.logs_tail()
        except Exception as e:  # the report goes on without them
            tail = f"    (no logs: {e})"
        report.sections.append(("last log lines of the stack", tail))


def pytest_terminal_summary(terminalreporter, config):
    figures = config.stash.get(FIGURES, [])
    if figures:
        terminalreporter.section("figures")
        for case, text in figures:
            terminalreporter.write_line(f"{case}: {text}")
