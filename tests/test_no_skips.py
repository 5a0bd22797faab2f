"""A skipped test fails the run (``NoSkips`` in ``tests/conftest.py``)."""

from __future__ import annotations

import pytest


@pytest.fixture
def no_skips(request):
    """A fresh instance of the plugin this run registered."""
    return type(request.config.pluginmanager.get_plugin("no-skips"))()


def test_a_skip_fails_the_run_and_is_named(pytester, no_skips):
    pytester.makepyfile(
        "import pytest\n"
        "def test_passes():\n    pass\n"
        "def test_needs_data():\n    pytest.skip('no data')\n"
    )
    result = pytester.runpytest(plugins=[no_skips])
    result.assert_outcomes(passed=1, skipped=1)
    assert result.ret == pytest.ExitCode.TESTS_FAILED
    result.stdout.fnmatch_lines(["*1 skipped, and a skip fails this suite*::test_needs_data*"])


def test_a_run_without_skips_passes(pytester, no_skips):
    pytester.makepyfile("def test_passes():\n    pass\n")
    result = pytester.runpytest(plugins=[no_skips])
    assert result.ret == pytest.ExitCode.OK


def test_an_empty_parameter_set_fails_the_run(pytester, no_skips):
    # What a data set parametrized only where present must never produce.
    pytester.makepyfile(
        "import pytest\n@pytest.mark.parametrize('x', [])\ndef test_nothing(x):\n    pass\n"
    )
    result = pytester.runpytest(plugins=[no_skips])
    assert result.ret == pytest.ExitCode.TESTS_FAILED
