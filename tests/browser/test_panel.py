"""The admin panel in a real browser: signing in, base persons, calibrations, the
hand-size chart, the covariance test, the live view and its enrollment, sessions, clients and their
tokens, and the audit log. The tests run in file
order and build on each other (one browser, one server), as a person would use the
panel; each one checks what the page shows against the REST API."""

import json
import re
import time
import uuid
from pathlib import Path

from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import Select
from websockets.sync.client import connect

import pytest

from conftest import ROOT, own_server, shot, text_of, wait

PROFILES = ROOT / "profiles"
SUBJECT = "browser-subject"
SUBJECT_HAND = 19.3
LIVE_RECORDING = "user-17.6.recording.json"


def recording(name):
    return json.loads((PROFILES / name).read_text())


def css(driver, selector):
    return driver.find_element(By.CSS_SELECTOR, selector)


def points(driver, selector):
    """An SVG shape's points, read in one step: the view redraws it on every answer."""
    return driver.execute_script("return document.querySelector(arguments[0])?.getAttribute('points')", selector)


def go(driver, server, page):
    driver.get(f"{server.url}/admin/#/{page}")
    wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "main h1"), what=f"page {page}")


def msg_of(driver, form_title_id):
    return css(driver, f'form[aria-labelledby="{form_title_id}"] .msg')


def confirm_dialog(driver, button_text):
    dialog = wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "dialog[open]"), what="a dialog")[0]
    for b in dialog.find_elements(By.TAG_NAME, "button"):
        if b.text == button_text:
            b.click()
            return
    raise AssertionError(f"no {button_text!r} button in the dialog")


def assert_labelled(driver):
    """Every visible control has a name: an input its label, a button its text."""
    unnamed = driver.execute_script(
        """
        return [...document.querySelectorAll('input, select, textarea, button')]
          .filter((e) => e.getClientRects().length || e.type === 'file')
          .filter((e) => e.tagName === 'BUTTON'
            ? !(e.textContent.trim() || e.getAttribute('aria-label'))
            : !((e.labels && e.labels.length) || e.getAttribute('aria-label')))
          .map((e) => e.outerHTML.slice(0, 120));
        """
    )
    assert not unnamed, f"controls without a label: {unnamed}"


def page_shot(driver, name):
    assert_labelled(driver)
    shot(driver, name)


def outside(box, frame, slack=0.5):
    """How far (px) a box {left, right, top, bottom} sticks out of a frame, or 0."""
    return max(0.0, frame["left"] - box["left"], box["right"] - frame["right"], frame["top"] - box["top"], box["bottom"] - frame["bottom"]) - slack


def chart_geometry(driver):
    """The hand-size chart's width, its card's content width, and the screen boxes of
    the chart and of each of its texts."""
    return driver.execute_script(
        """
        const chart = document.querySelector('svg.chart');
        const card = chart.closest('.card');
        const style = getComputedStyle(card);
        const box = (e) => { const r = e.getBoundingClientRect(); return { left: r.left, right: r.right, top: r.top, bottom: r.bottom }; };
        return {
          width: chart.getBoundingClientRect().width,
          drawnFor: Number(chart.getAttribute('width')),
          room: Math.floor(chart.parentElement.clientWidth),
          content: card.clientWidth - parseFloat(style.paddingLeft) - parseFloat(style.paddingRight),
          chart: box(chart),
          texts: [...chart.querySelectorAll('text')].map((t) => ({ text: t.textContent, base: !!t.closest('g.base'), ...box(t) })),
        };
        """
    )


def redrawn(g):
    """The width the chart was last drawn for, once that is its room's width; else 0."""
    return g["drawnFor"] if g["drawnFor"] == g["room"] else 0


def assert_chart_fits(driver):
    g = chart_geometry(driver)
    assert g["width"] >= 0.9 * g["content"], f"the chart is {g['width']:.0f} px wide in a card {g['content']:.0f} px wide"
    cut = [(t["text"], round(outside(t, g["chart"]), 1)) for t in g["texts"] if outside(t, g["chart"]) > 0]
    assert not cut, f"texts cut off by the chart's edge (by px): {cut}"
    names = [t for t in g["texts"] if t["base"]]
    assert len(names) >= 2
    overlapping = [
        (a["text"], b["text"])
        for i, a in enumerate(names)
        for b in names[i + 1:]
        if min(a["right"], b["right"]) - max(a["left"], b["left"]) > 0.5 and min(a["bottom"], b["bottom"]) - max(a["top"], b["top"]) > 0.5
    ]
    assert not overlapping, f"base persons' names drawn over each other: {overlapping}"


def hands_geometry(driver):
    """The live picture's screen box and, for every drawn shape of the hands (with half
    its stroke) and every label, how far it sticks out of the picture."""
    return driver.execute_script(
        """
        const pic = document.querySelector('svg.hands');
        const frame = pic.getBoundingClientRect();
        const out = (r, pad) => Math.max(frame.left - (r.left - pad), (r.right + pad) - frame.right, frame.top - (r.top - pad), (r.bottom + pad) - frame.bottom);
        const shapes = [...pic.querySelectorAll('g.hand polyline, g.hand polygon, g.hand circle')].map((e) => {
          const style = getComputedStyle(e);
          const pad = style.stroke === 'none' ? 0 : (parseFloat(style.strokeWidth) || 0) / 2 * e.getScreenCTM().a;
          return { what: `${e.closest('g.hand').getAttribute('class')} ${e.closest('[data-finger]')?.dataset.finger ?? e.tagName}`, out: out(e.getBoundingClientRect(), pad) };
        });
        const labels = [...pic.querySelectorAll('text')].map((t) => ({ what: t.textContent, out: out(t.getBoundingClientRect(), 0) }));
        const hands = [...pic.querySelectorAll('g.hand')].map((g) => g.getBoundingClientRect());
        return {
          frame: { width: frame.width, height: frame.height },
          hands: hands.length,
          drawnHeight: hands.length ? Math.max(...hands.map((r) => r.height)) : 0,
          cut: [...shapes, ...labels].filter((s) => s.out > 0.5),
        };
        """
    )


def mean_abs_error(estimates, truth):
    total = 0.0
    for est, true in zip(estimates, truth):
        for f in range(5):
            for j in range(3):
                total += abs(est["angles"][f][j] - true[f][j])
    return total / (15 * len(truth))


def test_discovery_routes(server, driver, console):
    status, index, headers = server.call("GET", "/", token=None, headers={"Accept": "text/html"})
    assert status == 200 and "text/html" in headers["Content-Type"]
    for link in ["/admin/", "/healthz", "/openapi.yaml", "/docs"]:
        assert f'href="{link}"' in index
    status, links, _ = server.call("GET", "/", token=None, headers={"Accept": "application/json"})
    assert status == 200 and links["links"]["admin"] == "/admin/" and links["links"]["openapi"] == "/openapi.yaml"
    status, spec, headers = server.call("GET", "/openapi.yaml", token=None)
    assert status == 200 and spec == (ROOT / "openapi.yaml").read_text(), "the served contract is the file"
    status, _, headers = server.call("GET", "/admin/", token=None)
    csp = headers["Content-Security-Policy"]
    assert "script-src 'self'" in csp and "frame-ancestors 'none'" in csp and "unsafe-inline" not in csp
    assert headers["X-Content-Type-Options"] == "nosniff"

    driver.get(server.url + "/")
    assert driver.find_element(By.CSS_SELECTOR, 'a[href="/admin/"]')
    shot(driver, "index")
    driver.get(server.url + "/docs")
    rows = driver.find_elements(By.CSS_SELECTOR, "table.ops td.path")
    assert any(r.text == "/v1/calibrations/{id}/stream" for r in rows)
    shot(driver, "docs")


def test_a_wrong_token_is_refused_in_words(server, driver, console):
    console.allow("/v1/sessions", 403)
    driver.get(server.url + "/admin/")
    field = wait(driver, lambda d: d.find_elements(By.NAME, "token"), what="the sign-in form")[0]
    field.send_keys("not-the-admin-token\n")
    msg = wait(driver, lambda d: [m for m in d.find_elements(By.CSS_SELECTOR, ".signin .msg-error") if m.text], what="the refusal")[0]
    assert "Wrong admin token" in msg.text and "the token is not an admin token" in msg.text, msg.text
    assert "again" not in msg.text, msg.text
    assert not css(driver, "#nav").is_displayed(), "no page is reachable without a good token"
    assert driver.execute_script("return sessionStorage.getItem('handfit.admin-token')") is None
    page_shot(driver, "sign-in")


def test_sign_in_lists_the_bundled_base_persons(server, driver, console):
    driver.get(server.url + "/admin/")
    field = wait(driver, lambda d: d.find_elements(By.NAME, "token"), what="the sign-in form")[0]
    field.clear()
    field.send_keys(server.token + "\n")
    wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "table.data tbody tr[data-id]"), what="the base persons")
    listed = {r.get_attribute("data-name") for r in driver.find_elements(By.CSS_SELECTOR, "table.data tbody tr[data-id]")}
    stored = {p["name"] for p in server.ok("GET", "/v1/base-persons")["base_persons"]}
    assert listed == stored and stored
    # The token lives in this tab's sessionStorage only, never in a URL or localStorage.
    assert driver.execute_script("return sessionStorage.getItem('handfit.admin-token')") == server.token
    assert driver.execute_script("return localStorage.length") == 0
    assert server.token not in driver.current_url


def test_upload_a_base_person_from_a_recording(server, driver, console, tmp_path):
    for p in server.ok("GET", "/v1/base-persons")["base_persons"]:
        if p["name"] == SUBJECT:
            server.ok("DELETE", f"/v1/base-persons/{p['id']}")
    go(driver, server, "base-persons")
    css(driver, "#bp-file").send_keys(str(PROFILES / "user-19.1.recording.json"))
    name = wait(driver, lambda d: [e for e in d.find_elements(By.NAME, "name") if e.is_enabled()], what="the file to be read")[0]
    assert name.get_attribute("value") == "user-19.1"
    name.clear()
    name.send_keys(SUBJECT)
    hand = driver.find_element(By.NAME, "hand")
    hand.clear()
    hand.send_keys(str(SUBJECT_HAND))
    driver.find_element(By.XPATH, "//button[text()='Add base person']").click()
    row = wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, f'tr[data-name="{SUBJECT}"]'), timeout=30, what="the new row")[0]
    assert "Added" in msg_of(driver, "bp-add-title").text
    stored = [p for p in server.ok("GET", "/v1/base-persons")["base_persons"] if p["name"] == SUBJECT]
    assert len(stored) == 1 and stored[0]["hand_size_cm"] == SUBJECT_HAND
    full = server.ok("GET", f"/v1/base-persons/{stored[0]['id']}")
    worst_r2 = min(c["r2"] for m in full["diagnostics"]["motions"].values() for f in m["cubics"] for c in f)
    assert f"R² {worst_r2:.3f}" in row.text, row.text
    assert "19.30" in row.text and "15 (3 each)" in row.text
    row.find_element(By.XPATH, ".//button[text()='Details']").click()
    wait(driver, lambda d: SUBJECT in d.find_element(By.CSS_SELECTOR, "main section.card h2").text, what="the details")
    page_shot(driver, "base-persons")


def test_a_broken_file_is_refused_with_a_readable_message(server, driver, console, tmp_path):
    go(driver, server, "base-persons")
    not_json = tmp_path / "broken.recording.json"
    not_json.write_text('{"name": "half a file", "motions": {')
    css(driver, "#bp-file").send_keys(str(not_json))
    msg = wait(driver, lambda d: [m for m in d.find_elements(By.CSS_SELECTOR, ".msg-error") if m.text], what="the refusal")[0]
    assert "broken.recording.json is not JSON" in msg.text, msg.text

    # A JSON recording the server refuses: one frame with four sensors.
    bad = recording("user-19.1.recording.json")
    bad["name"] = "browser-broken"
    bad["hand_size_cm"] = 25.0
    bad["motions"]["tripod"][1][2]["s"] = [1.0, 2.0, 3.0, 4.0]
    path = tmp_path / "bad.recording.json"
    path.write_text(json.dumps(bad))
    status, problem, _ = server.call("POST", "/v1/base-persons", {"recording": bad})
    assert status == 400, problem
    console.allow("/v1/base-persons", 400)
    css(driver, "#bp-file").send_keys(str(path))
    wait(driver, lambda d: d.find_element(By.NAME, "name").get_attribute("value") == "browser-broken", what="the file to be read")
    driver.find_element(By.XPATH, "//button[text()='Add base person']").click()
    msg = msg_of(driver, "bp-add-title")
    wait(driver, lambda d: "refused" in msg.text, what="the server's refusal")
    # The server's words, but for where in the body it stopped (the panel's JSON is
    # spaced differently).
    detail = re.sub(r" at line \d+ column \d+$", "", problem["detail"])
    assert detail and detail in msg.text and "400 invalid_input" in msg.text, msg.text
    assert "browser-broken" not in {p["name"] for p in server.ok("GET", "/v1/base-persons")["base_persons"]}


def test_create_open_filter_and_delete_calibrations(server, driver, console):
    go(driver, server, "calibrations")
    wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "#cal-file"), what="the form")
    user = driver.find_elements(By.NAME, "user")[1]  # [0] is the filter
    user.send_keys("browser-user")
    css(driver, "#cal-file").send_keys(str(PROFILES / "user-19.1.recording.json"))
    wait(driver, lambda d: d.find_element(By.NAME, "fist").get_attribute("value").startswith("[["), what="the fist")
    driver.find_element(By.XPATH, "//button[text()='Create calibration']").click()
    detail = wait(driver, lambda d: [e for e in d.find_elements(By.CSS_SELECTOR, "#calibration-detail h2") if "browser-user" in e.text], timeout=30, what="the new calibration")[0]
    mine = server.ok("GET", "/v1/calibrations?user=browser-user")["calibrations"]
    assert len(mine) == 1
    body = css(driver, "#calibration-detail").text
    # The form's first mode is the server's default.
    assert f"{mine[0]['hand_size_cm']:.3f} cm" in body and "blend" in body, body

    # A raw glove: fist and normalization samples typed in.
    user.clear()
    user.send_keys("browser-raw")
    fist = driver.find_element(By.NAME, "fist")
    fist.clear()
    fist.send_keys("[[2400, 3150, 3150, 3050, 3030]]")
    driver.find_element(By.ID, "cal-raw").click()
    samples = {"0": "610, 580, 600, 620, 590", "30": "905, 880, 900, 915, 890", "60": "1210, 1185, 1200, 1220, 1190", "90": "1510, 1480, 1500, 1525, 1490"}
    for angle, values in samples.items():
        driver.find_element(By.NAME, f"s{angle}").send_keys(values)
    driver.find_element(By.XPATH, "//button[text()='Create calibration']").click()
    wait(driver, lambda d: "browser-raw" in d.find_element(By.CSS_SELECTOR, "#calibration-detail h2").text, timeout=30, what="the raw calibration")
    raw = server.ok("GET", "/v1/calibrations?user=browser-raw")["calibrations"]
    assert len(raw) == 1 and raw[0]["raw_frames"]
    coefficients = server.ok("GET", f"/v1/calibrations/{raw[0]['id']}")["normalization"]["coefficients"]
    cells = driver.find_elements(By.CSS_SELECTOR, "#calibration-detail table tbody tr")
    shown = [[float(td.text) for td in tr.find_elements(By.TAG_NAME, "td")] for tr in cells]
    assert len(shown) == 5
    for got, want in zip(shown, coefficients):
        assert all(abs(g - w) <= 1e-5 * max(1.0, abs(w)) for g, w in zip(got, want)), (shown, coefficients)

    # Filter by user.
    flt = driver.find_elements(By.NAME, "user")[0]
    flt.send_keys("browser-raw")
    driver.find_element(By.XPATH, "//button[text()='Filter']").click()
    wait(driver, lambda d: {r.get_attribute("data-user") for r in d.find_elements(By.CSS_SELECTOR, "tbody tr[data-id]")} == {"browser-raw"}, what="the filter")
    page_shot(driver, "calibrations")

    # Delete the raw one, confirming.
    row = css(driver, f'tr[data-id="{raw[0]["id"]}"]')
    row.find_element(By.XPATH, ".//button[text()='Delete']").click()
    confirm_dialog(driver, "Delete")
    wait(driver, lambda d: not d.find_elements(By.CSS_SELECTOR, f'tr[data-id="{raw[0]["id"]}"]'), what="the row to go")
    status, _, _ = server.call("GET", f"/v1/calibrations/{raw[0]['id']}")
    assert status == 404


# Each calibration mode of the server, as it goes on the wire and as the panel labels it.
def create_from_form(driver, form, user):
    """Fills the new-calibration form's fist from a recording file, creates it, and
    waits for it to open."""
    css(driver, "#cal-file").send_keys(str(PROFILES / "user-19.1.recording.json"))
    wait(driver, lambda d: d.find_element(By.NAME, "fist").get_attribute("value").startswith("[["), what="the fist")
    form.find_element(By.XPATH, ".//button[text()='Create calibration']").click()
    wait(driver, lambda d: user in d.find_element(By.CSS_SELECTOR, "#calibration-detail h2").text, timeout=30, what="the new calibration")


MODES = [
    ("blend", None, "blend"),
    ("personalized", None, "personalized"),
    ("adaptive", None, "adaptive"),
    ("fixed", "synthetic-17.1", "fixed: synthetic-17.1"),
]


@pytest.mark.parametrize("mode, base_person, label", MODES, ids=[m[0] for m in MODES])
def test_each_mode_is_created_from_the_form_and_labelled_alike_everywhere(server, driver, console, mode, base_person, label):
    user = f"browser-mode-{mode}"
    for c in server.ok("GET", f"/v1/calibrations?user={user}")["calibrations"]:
        server.ok("DELETE", f"/v1/calibrations/{c['id']}")
    go(driver, server, "calibrations")
    driver.refresh()  # a fresh form, not the one an earlier test filled in
    form = wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, 'form[aria-labelledby="cal-new-title"]'), what="the form")[0]
    form.find_element(By.NAME, "user").send_keys(user)
    modes = Select(form.find_element(By.NAME, "mode"))
    assert [o.get_attribute("value") for o in modes.options] == [m[0] for m in MODES]
    modes.select_by_value(mode)
    fixed = form.find_element(By.NAME, "fixed")
    assert fixed.is_enabled() == (base_person is not None), "the base person is asked for the fixed mode only"
    want = mode
    if base_person:
        bp = next(p for p in server.ok("GET", "/v1/base-persons")["base_persons"] if p["name"] == base_person)
        wait(driver, lambda d: [o for o in Select(fixed).options if o.get_attribute("value") == bp["id"]], what="the base persons")
        Select(fixed).select_by_value(bp["id"])
        want = {"fixed": bp["id"]}
    create_from_form(driver, form, user)
    stored = server.ok("GET", f"/v1/calibrations?user={user}")["calibrations"]
    assert len(stored) == 1 and stored[0]["mode"] == want, stored
    cal_id = stored[0]["id"]

    # The detail...
    shown = css(driver, "#calibration-detail").find_element(By.XPATH, ".//dt[text()='Mode']/following-sibling::dd[1]").text
    assert shown == label, shown
    # ...the list...
    headers = [th.text.strip(" ▲▼") for th in driver.find_elements(By.CSS_SELECTOR, "table.data thead th")]
    row = wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, f'tr[data-id="{cal_id}"]'), what="the row")[0]
    cell = row.find_elements(By.TAG_NAME, "td")[headers.index("Mode")].text
    assert cell == label, (headers, cell)
    # ...and the live view's choice of calibration.
    go(driver, server, f"live/{cal_id}")
    calibration = wait(driver, lambda d: [o for o in Select(d.find_element(By.NAME, "calibration")).options if o.get_attribute("value") == cal_id], what="the calibrations")[0]
    assert calibration.is_selected()
    assert calibration.text.split(" · ")[2] == label, calibration.text


def test_a_calibration_is_made_for_a_client_from_the_form(server, driver, console):
    name = f"headset-{uuid.uuid4().hex[:8]}"
    made = server.ok("POST", "/v1/clients", {"name": name})
    client_id, token = made["client"]["id"], made["token"]["token"]
    user = f"browser-for-{name}"
    try:
        go(driver, server, "calibrations")
        driver.refresh()  # the clients listed now, in a fresh form
        form = wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, 'form[aria-labelledby="cal-new-title"]'), what="the form")[0]
        form.find_element(By.NAME, "user").send_keys(user)
        owner = Select(form.find_element(By.NAME, "owner"))
        wait(driver, lambda d: [o for o in owner.options if o.get_attribute("value") == client_id], what="the client")
        assert owner.first_selected_option.get_attribute("value") == "", "the admin's own by default"
        owner.select_by_value(client_id)
        create_from_form(driver, form, user)
        stored = server.ok("GET", f"/v1/calibrations?user={user}")["calibrations"]
        assert len(stored) == 1 and stored[0]["owner"] == client_id, stored
        # It is the client's: its own token lists it.
        status, mine, _ = server.call("GET", f"/v1/calibrations?user={user}", token=token)
        assert status == 200 and [c["id"] for c in mine["calibrations"]] == [stored[0]["id"]], mine
    finally:
        for c in server.ok("GET", f"/v1/calibrations?user={user}")["calibrations"]:
            server.ok("DELETE", f"/v1/calibrations/{c['id']}")
        server.ok("DELETE", f"/v1/clients/{client_id}")


def test_hand_size_chart_shows_base_persons_users_and_the_line(server, driver, console):
    go(driver, server, "hand-size")
    wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "svg.chart g.base"), what="the chart")
    model = server.ok("GET", "/v1/hand-size-model")
    drawn = {g.get_attribute("data-name") for g in driver.find_elements(By.CSS_SELECTOR, "svg.chart g.base")}
    assert drawn == {p["name"] for p in model["points"]} and SUBJECT in drawn
    users = {g.get_attribute("data-name") for g in driver.find_elements(By.CSS_SELECTOR, "svg.chart g.user")}
    assert "browser-user" in users
    assert driver.find_elements(By.CSS_SELECTOR, "svg.chart line.fit")
    assert f"{model['a']:.6g}"[:6] in text_of(driver, ".equation")
    assert_chart_fits(driver)
    page_shot(driver, "hand-size")
    # Narrower, the chart is drawn again at its card's new width.
    size = driver.get_window_size()
    driver.set_window_size(700, size["height"])
    try:
        wait(driver, lambda d: redrawn(chart_geometry(d)) < 700, what="the chart to be redrawn narrower")
        assert_chart_fits(driver)
    finally:
        driver.set_window_size(size["width"], size["height"])
    wait(driver, lambda d: redrawn(chart_geometry(d)) > 700, what="the chart to be redrawn wider")
    assert_chart_fits(driver)


def test_covariance_test_of_two_base_persons(server, driver, console):
    go(driver, server, "covariance")
    persons = server.ok("GET", "/v1/base-persons")["base_persons"]
    # Two bundled base persons: Box's M needs at least 6 trials a person (they have 10).
    a = next(p for p in persons if p["name"] == "synthetic-17.1")
    b = next(p for p in persons if p["name"] == "synthetic-19.5")
    wait(driver, lambda d: len(Select(d.find_element(By.NAME, "b")).options) == len(persons), what="the choices")
    Select(driver.find_element(By.NAME, "a")).select_by_value(a["id"])
    Select(driver.find_element(By.NAME, "b")).select_by_value(b["id"])
    driver.find_element(By.XPATH, "//button[text()='Run the test']").click()
    wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "#cov-result tbody tr"), what="the result")
    expected = server.ok("GET", f"/v1/base-persons/{a['id']}/covariance-test/{b['id']}?alpha=0.001")
    for motion, m in expected["motions"].items():
        row = css(driver, f'#cov-result tr[data-motion="{motion}"]')
        assert ("equal" if m["equal"] else "differ") in row.text and f"{m['rejected']} of 25" in row.text, row.text
    page_shot(driver, "covariance")


def test_live_view_streams_a_bundled_recording(server, driver, console):
    go(driver, server, "live")
    # A recording file of one's own is read as a source...
    css(driver, "#live-file").send_keys(str(PROFILES / "user-19.1.recording.json"))
    wait(driver, lambda d: "user-19.1.recording.json: “user-19.1”, 19.1 cm, 5 motions" in text_of(d, "#live-source"), what="the file")
    # ...and so is a bundled one, which this test streams.
    wait(driver, lambda d: len(Select(d.find_element(By.NAME, "bundled")).options) > 1, what="the bundled recordings")
    bundled = {o.get_attribute("value") for o in Select(driver.find_element(By.NAME, "bundled")).options} - {""}
    assert bundled == {r["file"] for r in server.ok("GET", "/admin/recordings")["recordings"]}
    Select(driver.find_element(By.NAME, "bundled")).select_by_value(LIVE_RECORDING)
    wait(driver, lambda d: d.find_element(By.ID, "live-calibrate").is_enabled(), what="the recording")
    driver.find_element(By.ID, "live-calibrate").click()
    wait(driver, lambda d: "Calibrated" in d.find_element(By.CSS_SELECTOR, "main > .msg").text, timeout=30, what="the calibration")
    cal_id = Select(driver.find_element(By.NAME, "calibration")).first_selected_option.get_attribute("value")
    assert server.ok("GET", f"/v1/calibrations/{cal_id}")["user"] == "live user-17.6"
    Select(driver.find_element(By.NAME, "motion")).select_by_value("standard")
    # At the recording's own rate (about 3 s for this motion), so that a busy machine,
    # where each look at the page takes a round trip to the browser, still sees the
    # hand in many shapes.
    Select(driver.find_element(By.NAME, "speed")).select_by_value("1")

    finger = 'svg.hands g.hand.est g.finger[data-finger="index"] polyline'
    at_rest = points(driver, finger)
    driver.find_element(By.ID, "live-start").click()
    seen = set()
    status = css(driver, "#live-status")
    deadline = time.time() + 40
    while status.get_attribute("data-state") != "finished" and time.time() < deadline:
        seen.add(points(driver, finger))
        time.sleep(0.05)
    assert status.get_attribute("data-state") == "finished", status.text
    seen.add(points(driver, finger))
    assert len(seen - {at_rest}) >= 5, f"the drawn index finger took only {len(seen)} shapes"

    frames = [f for trial in recording(LIVE_RECORDING)["motions"]["standard"] for f in trial]
    err = css(driver, "#live-error")
    assert int(err.get_attribute("data-frames")) == len(frames)
    shown = float(err.get_attribute("data-error"))
    estimates = server.ok("POST", f"/v1/calibrations/{cal_id}/estimate", {"frames": [f["s"] for f in frames]})["estimates"]
    expected = mean_abs_error(estimates, [f["angles"] for f in frames])
    assert abs(shown - expected) < 1e-9, (shown, expected)
    assert f"{expected:.3f}°" in err.text, err.text
    # The ratio bars are the last answer's.
    last = estimates[-1]["ratios"]
    for motion, r in last.items():
        assert f"{r:.3f}" in css(driver, f'#live-ratios .ratio[data-motion="{motion}"]').text

    # Pause, then step one frame at a time (still at the recording's own rate, so that
    # the pause comes well before the motion's last frame).
    driver.find_element(By.ID, "live-start").click()
    wait(driver, lambda d: int(status.get_attribute("data-answered") or 0) > 20, what="frames to flow")
    driver.find_element(By.ID, "live-pause").click()
    answered = -1
    while True:  # answers already on their way still arrive
        time.sleep(0.3)
        now = int(status.get_attribute("data-answered"))
        if now == answered:
            break
        answered = now
    assert status.get_attribute("data-state") == "paused"
    before = points(driver, finger)
    driver.find_element(By.ID, "live-step").click()
    wait(driver, lambda d: int(status.get_attribute("data-answered")) == answered + 1, what="one more answer")
    time.sleep(0.2)
    assert int(status.get_attribute("data-answered")) == answered + 1, "a step sends one frame"
    # The angles shown are the estimate of that frame (seq = the frame's index), and the
    # drawing moved if that estimate differs from the one before it.
    previous, step_estimate = server.ok(
        "POST", f"/v1/calibrations/{cal_id}/estimate", {"frames": [frames[answered - 1]["s"], frames[answered]["s"]]}
    )["estimates"]
    if max(abs(a - b) for a, b in zip(previous["angles"][1], step_estimate["angles"][1])) > 0.5:
        assert points(driver, finger) != before
    g = hands_geometry(driver)
    assert g["hands"] == 2 and not g["cut"], g
    driver.find_element(By.CSS_SELECTOR, ".live details summary").click()
    index_row = driver.find_elements(By.CSS_SELECTOR, "#live-angles tbody tr")[1].text
    assert " ".join(f"{a:.2f}" for a in step_estimate["angles"][1]) in index_row, index_row
    page_shot(driver, "live")
    driver.find_element(By.ID, "live-stop").click()
    wait(driver, lambda d: status.get_attribute("data-state") == "idle", what="the stop")


def test_live_view_keeps_the_whole_hand_in_the_picture(server, driver, console, tmp_path):
    # True angles the bundled recordings reach and beyond: a knuckle bent with the rest
    # of the finger straight (fingertips farthest from the palm), overstretched fingers,
    # a hand bent past what it can; sensor values from a real recording and far outside
    # it, so that the estimates go to the ends too.
    real = [f["s"] for f in recording(LIVE_RECORDING)["motions"]["tripod"][0][::40]]
    poses = [
        [[0, 0, 90]] * 5,
        [[0, 0, 115]] * 5,
        [[-15, -15, -15]] * 5,
        [[0, 120, 0]] * 5,
        [[150, 150, 150]] * 5,
        [[-5, 60, 0]] + [[0, 0, 100]] * 4,
    ]
    sensors = real[:3] + [[-60.0] * 5, [330.0] * 5, [0.0, 330.0, -60.0, 330.0, 0.0]]
    frames = [{"s": s, "angles": a} for s, a in zip(sensors, poses)]
    path = tmp_path / "extreme.recording.json"
    path.write_text(json.dumps({"name": "extreme poses", "hand_size_cm": 19.0, "motions": {"standard": [frames]}}))
    cal = server.ok("GET", "/v1/calibrations?user=browser-user")["calibrations"][0]

    go(driver, server, f"live/{cal['id']}")
    wait(driver, lambda d: Select(d.find_element(By.NAME, "calibration")).first_selected_option.get_attribute("value") == cal["id"], what="the calibration")
    css(driver, "#live-file").send_keys(str(path))
    wait(driver, lambda d: "“extreme poses”" in text_of(d, "#live-source"), what="the file")
    status = css(driver, "#live-status")
    views = [o.get_attribute("value") for o in Select(driver.find_element(By.NAME, "view")).options]
    assert len(views) >= 2
    for n in range(1, len(frames) + 1):
        driver.find_element(By.ID, "live-step").click()
        wait(driver, lambda d: status.get_attribute("data-answered") == str(n), timeout=30, what=f"answer {n}")
        for view in views:
            Select(driver.find_element(By.NAME, "view")).select_by_value(view)
            g = hands_geometry(driver)
            assert g["hands"] == 2, g
            assert not g["cut"], f"frame {n}, view {view}: cut off by the picture's edge (px): {g['cut']}"
            # Room is made by fitting the picture, not by drawing a tiny hand.
            assert g["drawnHeight"] >= 0.4 * g["frame"]["height"], (n, view, g)
    assert status.get_attribute("data-state") == "finished"
    Select(driver.find_element(By.NAME, "view")).select_by_value(views[0])


def hand3d(driver):
    """The 3D view's state, read in one step: its data attributes, drawn points (CSS px
    by OpenXR joint name) and size."""
    return driver.execute_script(
        """
        const c = document.getElementById('live-hand3d');
        return { ...c.dataset, points: JSON.parse(c.dataset.points), width: c.clientWidth, height: c.clientHeight };
        """
    )


def projected(driver, view, layout, joints):
    """Where the panel's own projection (hand3d.js, imported into the page) puts these
    joints of the server's in this view: {name: [x, y, r]}."""
    return driver.execute_async_script(
        """
        const [view, layout, joints, done] = arguments;
        import('/admin/hand3d.js').then((m) => {
          const { points, radii } = m.jointsOf(layout, joints);
          const { pivot, reach } = m.framing(points, radii);
          const project = m.projector({ yaw: Number(view.yaw), pitch: Number(view.pitch), width: view.width, height: view.height, pivot, reach });
          const out = {};
          points.forEach((p, id) => { if (p) { const q = project(p); out[m.OPENXR_JOINTS[id]] = [q.x, q.y, radii[id] * q.scale]; } });
          done(out);
        }, (e) => done({ error: String(e) }));
        """,
        view, layout, joints,
    )


def test_live_view_draws_the_servers_joints_in_3d(server, driver, console, tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    # One frame twice (right hand, then left), a closed hand, and sensors far past a
    # fist, whose angles the correlation method's lines carry past the joints' ranges
    # and the server clamps into them.
    tripod = recording(LIVE_RECORDING)["motions"]["tripod"][0]
    sensors = [tripod[20]["s"], tripod[20]["s"], tripod[-1]["s"], [330.0] * 5]
    path = tmp_path / "joints.recording.json"
    path.write_text(json.dumps({"name": "joints", "hand_size_cm": 17.6, "motions": {"standard": [[{"s": s} for s in sensors]]}}))
    cal = server.ok("GET", "/v1/calibrations?user=live%20user-17.6")["calibrations"][0]
    rest = server.ok("POST", f"/v1/calibrations/{cal['id']}/estimate", {"frames": sensors[:3], "output": ["angles", "openxr", "webxr"]})["estimates"]
    rest += server.ok("POST", f"/v1/calibrations/{cal['id']}/estimate", {"frames": sensors[3:], "estimator": "correlation", "output": ["angles"]})["estimates"]
    left = server.ok("POST", f"/v1/calibrations/{cal['id']}/estimate", {"frames": sensors[:2], "output": ["openxr"], "hand": "left"})["estimates"]

    go(driver, server, f"live/{cal['id']}")
    wait(driver, lambda d: Select(d.find_element(By.NAME, "calibration")).first_selected_option.get_attribute("value") == cal["id"], what="the calibration")
    css(driver, "#live-file").send_keys(str(path))
    wait(driver, lambda d: "“joints”" in text_of(d, "#live-source"), what="the file")
    status = css(driver, "#live-status")
    assert hand3d(driver)["joints"] == "0"

    def step(n):
        driver.find_element(By.ID, "live-step").click()
        wait(driver, lambda d: status.get_attribute("data-answered") == str(n), timeout=30, what=f"answer {n}")
        return wait(driver, lambda d: (v := hand3d(d)) and int(v["joints"]) > 0 and v, what="the joints drawn")

    # The first frame, right hand, OpenXR's 26 joints: drawn where the view's projection
    # puts the server's joints of that frame.
    v = step(1)
    assert (v["joints"], v["layout"], v["hand"]) == ("26", "openxr", "right"), v
    expected = projected(driver, v, "openxr", rest[0]["openxr"])
    assert set(expected) == set(v["points"]) and len(expected) == 26
    for name, (x, y, r) in expected.items():
        got = v["points"][name]
        assert abs(got[0] - x) < 1e-6 and abs(got[1] - y) < 1e-6 and abs(got[2] - r) < 1e-6, (name, got, (x, y, r))
    inside = [n for n, (x, y, r) in v["points"].items() if not (r <= x <= v["width"] - r and r <= y <= v["height"] - r)]
    assert not inside, f"joints drawn past the canvas's edge: {inside}"

    # Dragging turns the view (half a degree a pixel), the arrow keys too, and the reset
    # button brings it back.
    canvas = css(driver, "#live-hand3d")
    before = hand3d(driver)
    ActionChains(driver).move_to_element(canvas).click_and_hold().move_by_offset(60, 0).move_by_offset(20, 30).release().perform()
    turned = hand3d(driver)
    assert abs((float(turned["yaw"]) - float(before["yaw"]) - 40 + 180) % 360 - 180) < 1e-9, (before["yaw"], turned["yaw"])
    assert abs(float(turned["pitch"]) - float(before["pitch"]) - 15) < 1e-9, (before["pitch"], turned["pitch"])
    assert turned["points"]["index_tip"] != before["points"]["index_tip"]
    canvas.send_keys(Keys.ARROW_LEFT)
    keyed = hand3d(driver)
    assert abs((float(keyed["yaw"]) - float(turned["yaw"]) + 10 + 180) % 360 - 180) < 1e-9, (turned["yaw"], keyed["yaw"])
    assert "turned" in text_of(driver, "#live-turn")
    driver.find_element(By.ID, "live-reset-view").click()
    reset = hand3d(driver)
    assert (reset["yaw"], reset["pitch"]) == (before["yaw"], before["pitch"]) and reset["points"] == before["points"]

    # The left hand: a new config, and the same frame is drawn as the mirror image of
    # the right hand (the view turned the other way round).
    driver.find_element(By.CSS_SELECTOR, "label[for='live-hand-left']").click()
    mirrored = step(2)
    assert mirrored["hand"] == "left" and float(mirrored["yaw"]) == -float(reset["yaw"]), mirrored
    assert [j["position"][0] for j in left[1]["openxr"]] == [-j["position"][0] for j in rest[1]["openxr"]], "the server's left hand is its right hand mirrored in x"
    cx = mirrored["width"] / 2
    for name, (x, y, r) in reset["points"].items():
        lx, ly, lr = mirrored["points"][name]
        assert abs((lx - cx) + (x - cx)) < 1e-6 and abs(ly - y) < 1e-6 and abs(lr - r) < 1e-6, (name, (x, y), (lx, ly))
    # ...which tests something only if the hand is not drawn on the mirror's line.
    off = max(abs(x - cx) for x, _, _ in reset["points"].values())
    assert off > 20, f"every joint is drawn within {off:.1f} px of the middle: no test of the mirror"

    # WebXR's 25 joints: the same hand without the palm.
    Select(driver.find_element(By.NAME, "layout")).select_by_value("webxr")
    v = step(3)
    assert (v["joints"], v["layout"], v["hand"]) == ("25", "webxr", "left") and "palm" not in v["points"], v

    # Angles the server clamped are named, marked in the table and drawn so.
    assert rest[3].get("clamped"), f"sensors far past a fist clamp no angle: {rest[3]}"
    Select(driver.find_element(By.NAME, "estimator")).select_by_value("correlation")
    v = step(4)
    assert status.get_attribute("data-estimator") == "correlation"
    clamped = json.loads(css(driver, "#live-clamped").get_attribute("data-clamped"))
    assert clamped == rest[3]["clamped"], (clamped, rest[3]["clamped"])
    assert int(v["clamped"]) == len(clamped)
    shown = text_of(driver, "#live-clamped")
    names = {0: ["IP", "MCP", "CMC"]}
    fingers = ["thumb", "index", "middle", "ring", "little"]
    for f, j in clamped:
        assert f"{fingers[f]} {names.get(f, ['DIP', 'PIP', 'MCP'])[j]}" in shown, shown
    driver.find_element(By.CSS_SELECTOR, ".live details summary").click()
    assert len(driver.find_elements(By.CSS_SELECTOR, "#live-angles td.clamped")) == len(clamped)
    index_row = driver.find_elements(By.CSS_SELECTOR, "#live-angles tbody tr")[1].text
    assert " ".join(f"{a:.2f}" for a in rest[3]["angles"][1]) in index_row.replace(" ●", ""), index_row
    assert status.get_attribute("data-state") == "finished"
    assert_labelled(driver)


ENROLL_USER = "browser-enroll"


def enrollment_rows(driver):
    """The enrollment card's motions, read in one step: {motion: its row's data and text}."""
    return driver.execute_script(
        "return Object.fromEntries([...document.querySelectorAll('#live-enroll-motions tbody tr')]"
        ".map((r) => [r.dataset.motion, { ...r.dataset, text: r.textContent }]))"
    )


def streamed_error(driver):
    """Streams the chosen recording whole and answers its mean error (degrees) and frames."""
    status = css(driver, "#live-status")
    driver.find_element(By.ID, "live-start").click()
    # The click opens a new session at once (the counts start again from nothing).
    assert status.get_attribute("data-state") in ("connecting", "playing"), status.text
    wait(driver, lambda d: status.get_attribute("data-state") == "finished", timeout=180, what="the recording streamed")
    err = css(driver, "#live-error")
    return float(err.get_attribute("data-error")), int(err.get_attribute("data-frames"))


def test_live_view_enrolls_a_recordings_trials(server, driver, console):
    for c in server.ok("GET", f"/v1/calibrations?user={ENROLL_USER}")["calibrations"]:
        server.ok("DELETE", f"/v1/calibrations/{c['id']}")
    rec = recording(LIVE_RECORDING)
    cal = server.ok("POST", "/v1/calibrations", {"user": ENROLL_USER, "fist": rec["fist"]})
    motions = sorted(server.ok("GET", f"/v1/calibrations/{cal['id']}")["model"]["motions"])
    assert motions and set(motions) <= set(rec["motions"]), motions
    go(driver, server, f"live/{cal['id']}")
    wait(driver, lambda d: Select(d.find_element(By.NAME, "calibration")).first_selected_option.get_attribute("value") == cal["id"], what="the calibration")
    wait(driver, lambda d: len(Select(d.find_element(By.NAME, "bundled")).options) > 1, what="the bundled recordings")
    Select(driver.find_element(By.NAME, "bundled")).select_by_value(LIVE_RECORDING)
    wait(driver, lambda d: "“user-17.6”" in text_of(d, "#live-source"), what="the recording")

    # The card lists the model's motions, what to do for each, none held yet, and the
    # recording's first trial of each to send; the recording's other motion is named.
    rows = wait(driver, lambda d: (r := enrollment_rows(d)) and sorted(r) == motions and all(v["recorded"] != "0" for v in r.values()) and r, what="the model's motions")
    for motion, row in rows.items():
        assert row["held"] == "0" and row["recorded"] == str(len(rec["motions"][motion])) and row["next"] == "1", row
        assert "Start open and relaxed" in row["text"] and "natural pace" in row["text"] and "trial 1 of" in row["text"], row
    assert "tripod" in rows and "as if holding a pen" in rows["tripod"]["text"]
    assert "bottle 500ml" in text_of(driver, "#live-enroll-other")
    assert "not enrolled" in text_of(driver, "#live-enroll-status")

    # The whole recording, streamed with the fist's calibration.
    Select(driver.find_element(By.NAME, "speed")).select_by_value("4")
    before, frames = streamed_error(driver)
    assert frames == sum(len(t) for trials in rec["motions"].values() for t in trials)

    # A click whose answer is lost on the way (the connection drops after the server
    # answered): clicking again sends the same request with the same key, and the
    # server enrolls it once.
    driver.execute_script(
        """
        const real = window.fetch;
        window.enrollKeys = [];
        window.fetch = async (url, opts) => {
          const res = await real(url, opts);
          if (String(url).endsWith('/enrollment')) {
            window.enrollKeys.push(opts.headers['Idempotency-Key']);
            if (window.enrollKeys.length === 1) throw new TypeError('the connection dropped');
          }
          return res;
        };
        """
    )
    enroll = driver.find_element(By.ID, "live-enroll")
    assert enroll.text == "Enroll with this recording’s trials"
    enroll.click()
    msg = css(driver, "#live-enroll-msg")
    wait(driver, lambda d: "did not go through" in msg.text, timeout=60, what="the lost answer")
    assert "the connection dropped" in msg.text and msg.get_attribute("role") == "alert", msg.text
    stored = server.ok("GET", f"/v1/calibrations/{cal['id']}")
    assert stored["mode"] == "enrolled", "the first request was enrolled; only its answer was lost"
    wait(driver, lambda d: enroll.is_enabled(), what="the button again")
    enroll.click()
    wait(driver, lambda d: "Enrolled" in msg.text, timeout=60, what="the enrollment")
    keys = driver.execute_script("return window.enrollKeys")
    assert len(keys) == 2 and keys[0] == keys[1] and re.fullmatch(r"[0-9a-f]{8}-[0-9a-f]{4}-4[0-9a-f]{3}-[0-9a-f]{4}-[0-9a-f]{12}", keys[0]), keys
    assert "mode is now enrolled" in msg.text and "A stream started from now on uses the enrolled model" in msg.text, msg.text
    rows = wait(driver, lambda d: (r := enrollment_rows(d)) and all(v["held"] == "1" for v in r.values()) and r, what="1 trial per motion")
    assert sorted(rows) == motions
    for motion, row in rows.items():
        assert row["next"] == ("2" if len(rec["motions"][motion]) > 1 else ""), row
    assert "is enrolled" in text_of(driver, "#live-enroll-status") and css(driver, "#live-enroll-status").get_attribute("data-mode") == "enrolled"
    stored = server.ok("GET", f"/v1/calibrations/{cal['id']}")
    assert stored["mode"] == "enrolled"
    assert {m: len(t) for m, t in stored["model"]["enrollment"]["trials"].items()} == {m: 1 for m in motions}, "enrolled once, not twice"
    chosen = Select(driver.find_element(By.NAME, "calibration")).first_selected_option
    assert chosen.get_attribute("value") == cal["id"] and chosen.text.split(" · ")[2] == "enrolled", chosen.text

    # A new stream uses the enrolled model: the same recording, closer to its true angles.
    after, frames_after = streamed_error(driver)
    assert frames_after == frames
    print(f"mean absolute error over {frames} frames: {before:.3f}° before enrollment, {after:.3f}° after")
    # One trial of each motion brings this recording's figure down by about an eighth
    # (5.24° to 4.53° beside the built-in base persons, 5.21° to 4.56° with this file's
    # own base person added): clearly lower, by more than a tenth.
    assert after < 0.9 * before, (before, after)
    sent = [f["s"] for trials in rec["motions"].values() for t in trials for f in t]
    estimates = server.ok("POST", f"/v1/calibrations/{cal['id']}/estimate", {"frames": sent})["estimates"]
    truth = [f["angles"] for trials in rec["motions"].values() for t in trials for f in t]
    assert abs(after - mean_abs_error(estimates, truth)) < 1e-9, "the figure is the enrolled model's"
    assert_labelled(driver)


def test_live_view_enrollment_says_why_nothing_was_enrolled(server, driver, console, tmp_path):
    console.allow("/enrollment", 422)
    cal = server.ok("GET", f"/v1/calibrations?user={ENROLL_USER}")["calibrations"][0]
    held = server.ok("GET", f"/v1/calibrations/{cal['id']}")["model"].get("enrollment")
    rec = recording(LIVE_RECORDING)
    go(driver, server, f"live/{cal['id']}")
    wait(driver, lambda d: Select(d.find_element(By.NAME, "calibration")).first_selected_option.get_attribute("value") == cal["id"], what="the calibration")
    msg = css(driver, "#live-enroll-msg")
    enroll = css(driver, "#live-enroll")

    # A trial that never closes the hand (its first frame held): the server refuses it
    # (422), and the card says so, naming the trial.
    still = [rec["motions"]["tripod"][0][0]] * 30
    path = tmp_path / "still.recording.json"
    path.write_text(json.dumps({"name": "still hand", "hand_size_cm": 17.6, "motions": {"tripod": [still]}}))
    css(driver, "#live-file").send_keys(str(path))
    wait(driver, lambda d: "“still hand”" in text_of(d, "#live-source"), what="the file")
    wait(driver, lambda d: enrollment_rows(d).get("tripod", {}).get("next") == "1", what="the card")
    enroll.click()
    wait(driver, lambda d: "refused" in msg.text, timeout=60, what="the refusal")
    assert "enrollment trial 0 (motion tripod)" in msg.text and "never closes" in msg.text and "422 unprocessable_input" in msg.text, msg.text
    assert "still.recording.json’s tripod trial 1" in msg.text and "Nothing was enrolled" in msg.text, msg.text
    assert msg.get_attribute("role") == "alert"
    assert server.ok("GET", f"/v1/calibrations/{cal['id']}")["model"].get("enrollment") == held, "a refused enrollment changes nothing"

    # A recording with none of the model's motions: said so, nothing sent.
    path = tmp_path / "bottle.recording.json"
    path.write_text(json.dumps({"name": "bottles only", "hand_size_cm": 17.6, "motions": {"bottle_500ml": rec["motions"]["bottle_500ml"]}}))
    driver.execute_script("window.enrollCalls = 0; const real = window.fetch; window.fetch = (url, opts) => { if (String(url).endsWith('/enrollment')) window.enrollCalls += 1; return real(url, opts); };")
    css(driver, "#live-file").send_keys(str(path))
    wait(driver, lambda d: "“bottles only”" in text_of(d, "#live-source"), what="the file")
    wait(driver, lambda d: (r := enrollment_rows(d)) and all(v["recorded"] == "0" for v in r.values()), what="the card")
    assert "no trial of it" in css(driver, "#live-enroll-motions").text
    enroll.click()
    wait(driver, lambda d: "holds none of this model’s motions" in msg.text, what="the message")
    assert "bottle.recording.json" in msg.text and "nothing was sent" in msg.text, msg.text
    assert driver.execute_script("return window.enrollCalls") == 0
    assert server.ok("GET", f"/v1/calibrations/{cal['id']}")["model"].get("enrollment") == held
    assert_labelled(driver)


def test_sessions_page_shows_live_sessions_as_they_come_and_go(server, driver, console):
    go(driver, server, "sessions")
    # The live view's test streamed every trial of one motion; its session is recorded
    # with that many frames.
    streamed = sum(len(trial) for trial in recording(LIVE_RECORDING)["motions"]["standard"])
    recent = server.ok("GET", "/v1/sessions?limit=50")["recent"]
    full = next((s for s in recent if s["frames"] == streamed), None)
    assert full is not None, (streamed, [s["frames"] for s in recent])
    assert full["close_code"] == 1000
    rows = wait(driver, lambda d: [r for r in d.find_elements(By.CSS_SELECTOR, "table.data tbody tr") if full["id"][:8] in r.text], what="the session")
    assert str(streamed) in rows[0].text and "1000" in rows[0].text

    # A session opened now shows up without reloading the page, and leaves the live
    # table when it closes.
    cal = server.ok("GET", "/v1/calibrations?user=browser-user")["calibrations"][0]
    url = server.url.replace("http", "ws", 1) + f"/v1/calibrations/{cal['id']}/stream"
    frames = [f["s"] for f in recording(LIVE_RECORDING)["motions"]["tripod"][0][:7]]
    with connect(url, additional_headers={"Authorization": f"Bearer {server.token}"}) as ws:
        for i, s in enumerate(frames):
            ws.send(json.dumps({"seq": i, "s": s}))
            assert json.loads(ws.recv())["seq"] == i
        live = server.ok("GET", "/v1/sessions")["live"]
        mine = next(s for s in live if s["calibration_id"] == cal["id"])
        row = wait(driver, lambda d: [r for r in d.find_elements(By.CSS_SELECTOR, "table.data")[0].find_elements(By.CSS_SELECTOR, "tbody tr") if mine["id"][:8] in r.text], timeout=8, what="the live session")[0]
        assert " 7 " in f" {row.text} ", row.text
        # The client that opened it, by name.
        opener = next(c["name"] for c in server.ok("GET", "/v1/clients")["clients"] if c["id"] == mine["client"])
        headers = [th.text.strip(" ▲▼") for th in driver.find_elements(By.CSS_SELECTOR, "table.data")[0].find_elements(By.CSS_SELECTOR, "thead th")]
        assert row.find_elements(By.TAG_NAME, "td")[headers.index("Client")].text == opener, row.text
        page_shot(driver, "sessions")
    wait(driver, lambda d: not [r for r in d.find_elements(By.CSS_SELECTOR, "table.data")[0].find_elements(By.CSS_SELECTOR, "tbody tr") if mine["id"][:8] in r.text], timeout=8, what="the session to end")


def test_rename_a_base_person(server, driver, console):
    target = next(p for p in server.ok("GET", "/v1/base-persons")["base_persons"] if p["name"] == SUBJECT)
    go(driver, server, "base-persons")
    row = wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, f'tr[data-name="{SUBJECT}"]'), what="the row")[0]
    row.find_element(By.XPATH, ".//button[text()='Rename']").click()
    dialog = wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "dialog[open]"), what="the dialog")[0]
    field = dialog.find_element(By.TAG_NAME, "input")
    field.clear()
    field.send_keys(SUBJECT + "-renamed")
    confirm_dialog(driver, "Save")
    wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, f'tr[data-name="{SUBJECT}-renamed"]'), what="the renamed row")
    after = server.ok("GET", f"/v1/base-persons/{target['id']}")
    assert after["name"] == SUBJECT + "-renamed" and "diagnostics" in after, "a rename keeps the fit"


def test_delete_a_base_person_after_confirming(server, driver, console):
    go(driver, server, "base-persons")
    rows = wait(driver, lambda d: [r for r in d.find_elements(By.CSS_SELECTOR, "tr[data-name]") if r.get_attribute("data-name").startswith(SUBJECT)], what="the row")
    name = rows[0].get_attribute("data-name")
    pid = rows[0].get_attribute("data-id")
    rows[0].find_element(By.XPATH, ".//button[text()='Delete']").click()
    confirm_dialog(driver, "Cancel")
    assert driver.find_elements(By.CSS_SELECTOR, f'tr[data-id="{pid}"]'), "cancel keeps it"
    rows[0].find_element(By.XPATH, ".//button[text()='Delete']").click()
    confirm_dialog(driver, "Delete")
    wait(driver, lambda d: not d.find_elements(By.CSS_SELECTOR, f'tr[data-id="{pid}"]'), what="the row to go")
    status, _, _ = server.call("GET", f"/v1/base-persons/{pid}")
    assert status == 404, f"{name} is still stored"


def test_the_pages_are_reachable_by_keyboard(server, driver, console):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    go(driver, server, "base-persons")
    wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "tbody tr[data-id]"), what="the list")
    driver.execute_script("document.activeElement.blur(); window.scrollTo(0, 0)")

    def tab_to(check, limit=60):
        for _ in range(limit):
            ActionChains(driver).send_keys(Keys.TAB).perform()
            if driver.execute_script(f"return ({check})(document.activeElement)"):
                return True
        return False

    reached = tab_to("(e) => e.dataset && e.dataset.page === 'live'")
    assert reached, "the Live link is not reachable with Tab"
    ActionChains(driver).send_keys(Keys.ENTER).perform()
    wait(driver, lambda d: d.current_url.endswith("#/live"), what="the live page")
    wait(driver, lambda d: d.find_elements(By.ID, "live-start"), what="the live page")
    assert tab_to("(e) => e.id === 'live-start'"), "the Start button is not reachable with Tab"
    # A sortable column sorts with the keyboard too.
    go(driver, server, "base-persons")
    wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "tbody tr[data-id]"), what="the list")
    driver.execute_script("document.activeElement.blur(); window.scrollTo(0, 0)")
    assert tab_to("(e) => e.classList && e.classList.contains('sort') && e.textContent.startsWith('Name')")
    ActionChains(driver).send_keys(Keys.ENTER).perform()
    names = [r.get_attribute("data-name") for r in driver.find_elements(By.CSS_SELECTOR, "tbody tr[data-id]")]
    assert names == sorted(names), names


def test_a_token_refused_later_sends_back_to_sign_in(server, driver, console):
    # Reads of base persons and calibrations are open on a server without client
    # tokens; the sessions page needs the admin token.
    console.allow("/v1/sessions", 403)
    go(driver, server, "base-persons")
    driver.execute_script("sessionStorage.setItem('handfit.admin-token', 'a-stale-token')")
    driver.get(server.url + "/admin/#/sessions")
    msg = wait(driver, lambda d: [m for m in d.find_elements(By.CSS_SELECTOR, ".signin .msg-error") if m.text], what="the sign-in form")[0]
    assert "Wrong admin token" in msg.text and "Sign in again" in msg.text, msg.text
    assert driver.execute_script("return sessionStorage.getItem('handfit.admin-token')") is None
    driver.find_element(By.NAME, "token").send_keys(server.token + "\n")
    wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "main h1") and d.find_element(By.CSS_SELECTOR, "main h1").text == "Sessions", what="the page asked for")


def no_trace_of(driver, secret):
    """True when the text is nowhere in the page: its markup, its fields' values, its
    storage or its URL."""
    return not driver.execute_script(
        """
        const s = arguments[0];
        const stored = (st) => [...Array(st.length).keys()].some((i) => String(st.getItem(st.key(i))).includes(s));
        return document.documentElement.outerHTML.includes(s)
          || [...document.querySelectorAll('input, textarea')].some((e) => e.value.includes(s))
          || stored(sessionStorage) || stored(localStorage) || location.href.includes(s);
        """,
        secret,
    )


def delete_clients(server, ids):
    """Deletes the stored clients of these ids that are not deleted yet (a failed test
    leaves no live token behind, which would end the open mode of later tests)."""
    for c in server.ok("GET", "/v1/clients")["clients"]:
        if c["id"] in ids and not c.get("deleted_at"):
            server.ok("DELETE", f"/v1/clients/{c['id']}")


def client_row(driver, client_id):
    return wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, f'tr[data-id="{client_id}"]'), what="the client's row")[0]


def drawn_token(driver):
    """The token shown in the box, once the box shows one."""
    box = wait(driver, lambda d: [b for b in d.find_elements(By.ID, "token-box") if b.is_displayed() and b.find_elements(By.ID, "token-text")], what="the token box")[0]
    return box, box.find_element(By.ID, "token-text").get_attribute("value")


def test_clients_a_token_is_shown_once_works_and_is_refused_once_revoked(server, driver, console):
    name = f"browser-client-{uuid.uuid4().hex[:8]}"
    created = []
    try:
        go(driver, server, "clients")
        # The configured admin is listed, marked, and offers no change.
        admin = client_row(driver, "config:admin")
        assert admin.get_attribute("data-configured") == "yes" and "configured" in admin.text and "not editable" in admin.text, admin.text
        assert not admin.find_elements(By.TAG_NAME, "button")

        form = css(driver, 'form[aria-labelledby="client-new-title"]')
        assert Select(form.find_element(By.NAME, "scope")).first_selected_option.get_attribute("value") == "client"
        form.find_element(By.NAME, "name").send_keys(name)
        form.find_element(By.XPATH, ".//button[text()='Create client']").click()
        box, first = drawn_token(driver)
        stored = [c for c in server.ok("GET", "/v1/clients")["clients"] if c["name"] == name]
        assert len(stored) == 1 and stored[0]["scope"] == "client" and len(stored[0]["tokens"]) == 1, stored
        client = stored[0]
        created.append(client["id"])
        first_id = client["tokens"][0]["id"]
        assert re.fullmatch(r"hf_[0-9a-f]{64}", first), first
        assert "will not be shown again" in box.text and first_id in box.text, box.text
        # Shown in the box's field only: not in the markup, the storage or the URL.
        assert driver.execute_script("return document.documentElement.outerHTML.includes(arguments[0])", first) is False
        assert driver.execute_script("return localStorage.length") == 0
        assert driver.execute_script("return sessionStorage.getItem('handfit.admin-token')") == server.token
        assert first not in driver.current_url
        row = client_row(driver, client["id"])
        assert row.find_elements(By.CSS_SELECTOR, f'li[data-token="{first_id}"][data-revoked="no"]')

        # The copy button puts it on the clipboard.
        origin = re.match(r"https?://[^/]+", server.url).group(0)
        driver.execute_cdp_cmd("Browser.grantPermissions", {"origin": origin, "permissions": ["clipboardReadWrite", "clipboardSanitizedWrite"]})
        driver.find_element(By.ID, "token-copy").click()
        wait(driver, lambda d: "Copied" in text_of(d, "#token-box .msg"), what="the copy")
        pasted = driver.execute_async_script("const done = arguments[0]; navigator.clipboard.readText().then(done, (e) => done(`failed: ${e}`))")
        assert pasted == first, pasted
        driver.execute_script("navigator.clipboard.writeText('')")

        # The token works on the API...
        status, _, _ = server.call("GET", "/v1/calibrations", token=first)
        assert status == 200
        # ...and once the box is dismissed it is gone from the page.
        driver.find_element(By.ID, "token-dismiss").click()
        assert not css(driver, "#token-box").is_displayed()
        assert no_trace_of(driver, first)

        # Another token (rotation): shown once too, and gone when the view changes.
        client_row(driver, client["id"]).find_element(By.XPATH, ".//button[text()='New token']").click()
        _, second = drawn_token(driver)
        assert second != first
        wait(driver, lambda d: len(client_row(d, client["id"]).find_elements(By.CSS_SELECTOR, 'li[data-revoked="no"]')) == 2, what="both tokens listed")
        go(driver, server, "sessions")
        assert no_trace_of(driver, second)
        driver.back()
        wait(driver, lambda d: d.find_element(By.CSS_SELECTOR, "main h1").text == "Clients", what="the clients page")
        client_row(driver, client["id"])
        assert not css(driver, "#token-box").is_displayed() and no_trace_of(driver, second)
        status, _, _ = server.call("GET", "/v1/calibrations", token=second)
        assert status == 200

        # Revoking the first, after confirming: refused from then on, the second works.
        li = client_row(driver, client["id"]).find_element(By.CSS_SELECTOR, f'li[data-token="{first_id}"]')
        li.find_element(By.XPATH, ".//button[text()='Revoke']").click()
        confirm_dialog(driver, "Cancel")
        assert server.call("GET", "/v1/calibrations", token=first)[0] == 200, "cancel keeps it"
        li.find_element(By.XPATH, ".//button[text()='Revoke']").click()
        confirm_dialog(driver, "Revoke")
        wait(driver, lambda d: client_row(d, client["id"]).find_elements(By.CSS_SELECTOR, f'li[data-token="{first_id}"][data-revoked="yes"]'), what="the token marked revoked")
        status, problem, _ = server.call("GET", "/v1/calibrations", token=first)
        assert status == 403, problem
        assert server.call("GET", "/v1/calibrations", token=second)[0] == 200
        revoked = next(t for t in server.ok("GET", f"/v1/clients/{client['id']}")["tokens"] if t["id"] == first_id)
        assert "revoked_at" in revoked
        page_shot(driver, "clients")

        # The audit log lists the creation and the revocation, newest first.
        go(driver, server, "audit")
        wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "tbody tr[data-seq]"), what="the entries")
        seqs = [int(r.get_attribute("data-seq")) for r in driver.find_elements(By.CSS_SELECTOR, "tbody tr[data-seq]")]
        assert seqs == sorted(seqs, reverse=True), seqs
        made = css(driver, f'tr[data-action="client.create"][data-object="{client["id"]}"]')
        assert "ok" in made.text and "admin" in made.text and name in made.text, made.text
        gone = css(driver, f'tr[data-action="token.revoke"][data-object="{first_id}"]')
        assert "ok" in gone.text, gone.text
        page_shot(driver, "audit")
        # Filtered by action, only that action.
        flt = css(driver, 'form[role="search"]')
        flt.find_element(By.NAME, "action").send_keys("token.revoke")
        flt.find_element(By.XPATH, ".//button[text()='Filter']").click()
        wait(driver, lambda d: {r.get_attribute("data-action") for r in d.find_elements(By.CSS_SELECTOR, "tbody tr[data-seq]")} == {"token.revoke"}, what="the filter")
        assert css(driver, f'tr[data-object="{first_id}"]')

        # Deleting the client, after confirming: its other token is refused too.
        go(driver, server, "clients")
        client_row(driver, client["id"]).find_element(By.XPATH, ".//button[text()='Delete']").click()
        confirm_dialog(driver, "Cancel")
        assert server.call("GET", "/v1/calibrations", token=second)[0] == 200, "cancel keeps it"
        client_row(driver, client["id"]).find_element(By.XPATH, ".//button[text()='Delete']").click()
        confirm_dialog(driver, "Delete")
        # A deleted client is gone from the list, and from the API (404).
        wait(driver, lambda d: not d.find_elements(By.CSS_SELECTOR, f'tr[data-id="{client["id"]}"]'), what="the client gone from the list")
        assert server.call("GET", f"/v1/clients/{client['id']}")[0] == 404
        assert server.call("GET", "/v1/calibrations", token=second)[0] == 403
    finally:
        delete_clients(server, created)


def test_audit_pages_older_and_newer_by_before(server, driver, console):
    made = server.ok("POST", "/v1/clients", {"name": f"browser-paging-{uuid.uuid4().hex[:8]}"})
    try:
        # More token.create entries than a page holds (50).
        for _ in range(55):
            server.ok("POST", f"/v1/clients/{made['client']['id']}/tokens")
        go(driver, server, "audit")
        flt = wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, 'form[role="search"]'), what="the filter")[0]
        flt.find_element(By.NAME, "action").send_keys("token.create")
        flt.find_element(By.XPATH, ".//button[text()='Filter']").click()

        def shown():
            rows = driver.find_elements(By.CSS_SELECTOR, "tbody tr[data-seq]")
            return [int(r.get_attribute("data-seq")) for r in rows] if {r.get_attribute("data-action") for r in rows} == {"token.create"} else []

        first = wait(driver, lambda d: len(shown()) == 50 and shown(), what="a full first page")
        assert first == [e["seq"] for e in server.ok("GET", "/v1/audit?action=token.create&limit=50")["entries"]]
        older = driver.find_element(By.ID, "audit-older")
        older.click()
        page2 = wait(driver, lambda d: (s := shown()) and s[0] < first[-1] and s, what="the older page")
        assert page2 == [e["seq"] for e in server.ok("GET", f"/v1/audit?action=token.create&limit=50&before={first[-1]}")["entries"]]
        assert "Page 2" in text_of(driver, "#audit-range")
        driver.find_element(By.ID, "audit-newer").click()
        wait(driver, lambda d: shown() == first, what="the first page again")
        assert not driver.find_element(By.ID, "audit-newer").is_enabled()
        assert_labelled(driver)
    finally:
        delete_clients(server, [made["client"]["id"]])


def test_calibrations_show_their_owner_and_a_user_is_erased_after_confirming(server, driver, console):
    made = server.ok("POST", "/v1/clients", {"name": f"browser-owner-{uuid.uuid4().hex[:8]}"})
    client, tok = made["client"], made["token"]["token"]
    user = f"browser-erase-{uuid.uuid4().hex[:8]}"
    try:
        fist = {"user": user, "fist": recording("user-19.1.recording.json")["fist"]}
        for _ in range(2):
            status, body, _ = server.call("POST", "/v1/calibrations", fist, token=tok)
            assert status == 201, body
        server.ok("POST", "/v1/calibrations", fist)
        stored = server.ok("GET", f"/v1/calibrations?user={user}")["calibrations"]
        names = {c["id"]: c["name"] for c in server.ok("GET", "/v1/clients")["clients"]}
        assert sorted(c["owner"] for c in stored).count(client["id"]) == 2, stored

        go(driver, server, "calibrations")
        driver.refresh()
        flt = wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "form.filter"), what="the filter")[0]
        flt.find_element(By.NAME, "user").send_keys(user)
        flt.find_element(By.XPATH, ".//button[text()='Filter']").click()
        wait(driver, lambda d: len(d.find_elements(By.CSS_SELECTOR, "tbody tr[data-id]")) == 3, what="the user's calibrations")
        headers = [th.text.strip(" ▲▼") for th in driver.find_elements(By.CSS_SELECTOR, "table.data thead th")]
        for c in stored:
            cell = css(driver, f'tr[data-id="{c["id"]}"]').find_elements(By.TAG_NAME, "td")[headers.index("Owner")].text
            assert cell == names[c["owner"]], (cell, c["owner"])

        # The opened one says its owner too.
        mine = next(c["id"] for c in stored if c["owner"] == client["id"])
        css(driver, f'tr[data-id="{mine}"]').find_element(By.XPATH, ".//button[text()='Open']").click()
        owner = "//section[@id='calibration-detail']//dt[text()='Owner']/following-sibling::dd[1]"
        wait(driver, lambda d: d.find_elements(By.XPATH, owner) and d.find_element(By.XPATH, owner).text == f"{client['name']} ({client['id']})", what="the owner in the detail")

        form = css(driver, 'form[aria-labelledby="cal-erase-title"]')
        form.find_element(By.NAME, "user").send_keys(user)
        form.find_element(By.XPATH, ".//button[text()='Erase user…']").click()
        dialog = wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, "dialog[open]"), what="the dialog")[0]
        assert "(3 now)" in dialog.text, dialog.text
        confirm_dialog(driver, "Cancel")
        assert len(server.ok("GET", f"/v1/calibrations?user={user}")["calibrations"]) == 3, "cancel keeps them"
        form.find_element(By.XPATH, ".//button[text()='Erase user…']").click()
        confirm_dialog(driver, "Erase")
        msg = msg_of(driver, "cal-erase-title")
        wait(driver, lambda d: "Erased" in msg.text, what="the erasure")
        assert f"Erased “{user}”: 3 calibrations and 0 session records." == msg.text, msg.text
        assert server.ok("GET", f"/v1/calibrations?user={user}")["calibrations"] == []
        wait(driver, lambda d: not d.find_elements(By.CSS_SELECTOR, "tbody tr[data-id]"), what="the rows to go")
        assert not css(driver, "#calibration-detail").is_displayed(), "the erased calibration's detail is closed"
    finally:
        delete_clients(server, [client["id"]])
