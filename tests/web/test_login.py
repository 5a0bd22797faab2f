"""Login with each role and with a wrong token; the token lives in the tab's session storage."""

from __future__ import annotations

import pytest
from playwright.sync_api import expect


@pytest.mark.parametrize("role", ["operator", "regulator", "admin"])
def test_each_role_logs_in_and_out(dashboard, open_tab, role):
    tab = open_tab(dashboard.url)
    page = tab.login(dashboard.tokens[role])
    expect(page.get_by_test_id("fleet")).to_be_visible()
    expect(page.get_by_test_id("whoami")).to_contain_text(f"web-{role}")
    expect(page.get_by_test_id("live-state")).to_have_text("live")
    stored = page.evaluate("Object.values(sessionStorage)")
    assert stored == [dashboard.tokens[role]]
    assert page.evaluate("localStorage.length") == 0 and not page.context.cookies()
    tab.screenshot(f"login-{role}")
    page.get_by_test_id("logout").click()
    expect(page.locator('input[name="token"]')).to_be_visible()
    assert page.evaluate("sessionStorage.length") == 0
    page.reload()  # nothing remembered: still the login page
    expect(page.locator('input[name="token"]')).to_be_visible()


def test_a_wrong_token_gets_a_clear_message(dashboard, open_tab):
    tab = open_tab(dashboard.url)
    tab.expected_refusals.add("status of 401 (Unauthorized) /api/v1/me")
    page = tab.login("prg_not-a-token")
    expect(page.get_by_test_id("login-error")).to_contain_text("not accepted")
    expect(page.get_by_test_id("login-error")).to_contain_text("unknown, expired or revoked")
    expect(page.get_by_test_id("fleet")).to_have_count(0)
    assert page.evaluate("sessionStorage.length") == 0
    tab.screenshot("login-wrong-token")
    # and the right one still works from the same form
    page.fill('input[name="token"]', dashboard.tokens["regulator"])
    page.click('button[type="submit"]')
    expect(page.get_by_test_id("fleet")).to_be_visible()
