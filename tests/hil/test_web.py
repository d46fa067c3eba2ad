#!/usr/bin/env python3
"""HIL: the live view and the replayer in a real browser (docs/live-view.md).

Headless Chromium, driven by Selenium through /usr/bin/chromedriver, reads the page the way
an operator sees it: the DOM the page keeps (rows `tr.drone-row` with their data-*
attributes, the markers in `svg#top-view` and `svg#side-view`, `#state`, `#t`,
`#last-reply`, `ul#events`), and clicks its buttons.

WebLiveTest: flockd on the mock radio in real time (configs/web.yaml: six drones on two
dongles, a room with a pillar and a table), the web server on an ephemeral port, the page
opened at `flockctl web-url`.
  - Every drone's row shows, within one update (1/rate_hz plus slack), the role, link,
    position and reference that the control socket's `status` reports at that moment
    (positions within what the drones can move between the two times), on the ground, in
    the hover and in flight; the markers are there with their role and link classes.
  - Without the token (and with a wrong one) a click on take-off is refused
    (`#last-reply[data-ok=false][data-code=forbidden]`) and the mission does not move.
  - With it, take-off, assemble and go from the buttons fly the mission; mid-flight, with
    every drone in its slot, a screenshot is saved (FLOCKD_TEST_ARTIFACTS, else the temp
    dir) and the top view's markers are where the drones are (to scale).
  - cf5 (the second drone of radio 1: not first in the list, not on radio 0, and link 1 of
    its dongle as cf2 is of radio 0) goes dead: its row and markers turn lost while every
    other drone stays an ok member.
  - The E-STOP button: the state goes to emergency, and in the radio capture the emergency
    stop reaches every live drone (acked) and every dongle's broadcast after the click and
    before the exit, followed by stop setpoints only.
  - No JavaScript error in the browser's log.

WebReplayTest: a scripted flight on the simulated clock (configs/web_replay.yaml, cf5 dead
on the way) recorded to CSV, served by `flockd-view`; in the page: pause, seek to a few times
t (forwards and back, on a row's time and between rows), and every drone's position and
reference, role and link, and the VC, equal the recording's rows at the greatest t' <= t
(within 1e-9); playing at speed 4 advances the replay 4 times as fast as the wall clock.

WebFiftyDronesTest: the issue's "readable at 10 Hz updates for 50 drones without dropping
frames in an ordinary browser". A synthetic recording in the Recorder's format (cf1..cf50 in
a ring of 5 m around a VC flying a circle, 100 Hz rows for 40 s, three drones lost on the
way), served by `flockd-view --rate 10`; over 8 s of wall time:
  - the page counts every frame its socket delivers, as many as the server sent (the
    frames' replay times say how many were due), at least elapsed x 10 - 2 of them;
  - its handling of a frame (window.flockdView.frameMs) has a p95 well under the period;
  - a frame as shown: all 50 rows and 100 markers with the frame's values (the recording's
    rows at its t), the markers in their views and to scale, role and link classes;
  - no JavaScript error in the browser's log.

Chromium, its driver and Selenium are required (scripts/install-deps installs them): without
them the tests fail, saying so; they do not skip.
"""

import bisect
import csv
import importlib.util
import json
import math
import os
import re
import select
import shutil
import signal
import subprocess
import sys
import threading
import time

import hil
from hil import scaled

LIVE = hil.config_path("web.yaml")
REPLAY = hil.config_path("web_replay.yaml")
DRONES = ["cf1", "cf2", "cf3", "cf4", "cf5", "cf6"]
RADIOS = {"cf1": 0, "cf2": 0, "cf3": 0, "cf4": 1, "cf5": 1, "cf6": 1}
VICTIM = "cf5"  # configs/web.yaml: radio 1, second there; link 1 of its dongle, like cf2
RATE_HZ = 10  # web.rate_hz in both configs

CHROMEDRIVER = os.environ.get("FLOCKD_CHROMEDRIVER", "/usr/bin/chromedriver")
CHROME_ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,1000"]
INSTALL_HINT = ("the browser tests need Chromium, its WebDriver and Selenium (Debian: chromium, "
                "chromium-driver, python3-selenium); scripts/install-deps installs them")


def flockd_view_exe():
    """FLOCKD_VIEW_EXE, else build/web/flockd-view beside build/daemon/flockd, else PATH."""
    exe = os.environ.get("FLOCKD_VIEW_EXE")
    if exe:
        return exe
    build = os.path.dirname(os.path.dirname(os.path.abspath(hil.FLOCKD)))
    for candidate in (os.path.join(build, "web", "flockd-view"),
                      os.path.join(build, "daemon", "flockd-view")):
        if os.access(candidate, os.X_OK):
            return candidate
    return shutil.which("flockd-view") or os.path.join(build, "web", "flockd-view")


def import_selenium():
    """The selenium package, or an AssertionError saying how to get it."""
    if importlib.util.find_spec("selenium") is None:
        # Debian's python3-selenium is in the system interpreter's dist-packages, which a
        # python3 of another prefix (pyenv, a venv) does not search; it is pure Python.
        dist = "/usr/lib/python3/dist-packages"
        if os.path.isdir(os.path.join(dist, "selenium")) and dist not in sys.path:
            sys.path.append(dist)
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError as e:
        raise AssertionError("no Selenium for %s (%s): %s" % (sys.executable, e, INSTALL_HINT))
    return webdriver, Service


# What the page shows, read in one go (one JS turn: rows, #t and the frame are consistent).
SNAPSHOT_JS = r"""
const q = (s) => document.querySelector(s);
const text = (s) => { const e = q(s); return e ? e.textContent.trim() : null; };
const attrs = (e, names) => {
  const o = {};
  for (const n of names) o[n] = e.getAttribute(n);
  return o;
};
const rows = [...document.querySelectorAll('tr.drone-row')].map((r) => attrs(r,
  ['data-name', 'data-role', 'data-link', 'data-x', 'data-y', 'data-z',
   'data-ref-x', 'data-ref-y', 'data-ref-z']));
const markers = {};
for (const v of ['top-view', 'side-view']) {
  const svg = document.querySelector('svg#' + v);
  markers[v] = svg ? [...svg.querySelectorAll('circle.drone-marker')].map((c) => {
    const b = c.getBoundingClientRect();
    return {name: c.getAttribute('data-name'),
            cls: (c.getAttribute('class') || '').split(/\s+/),
            cx: b.left + b.width / 2, cy: b.top + b.height / 2, w: b.width, h: b.height};
  }) : null;
  if (svg) { const b = svg.getBoundingClientRect();
    markers[v + '-box'] = [b.left, b.top, b.right, b.bottom]; }
}
const fv = window.flockdView;
const f = fv && fv.lastFrame ? fv.lastFrame : null;
const reply = q('#last-reply');
return {
  connected: document.body.getAttribute('data-connected'),
  mode: document.body.getAttribute('data-mode'),
  state: text('#state'), t: text('#t'),
  frames: q('#frames') ? q('#frames').getAttribute('data-count') : null,
  rows, markers,
  frame: f ? {t: f.t, state: f.state, vc: f.vc, replay: f.replay || null,
              drones: (f.drones || []).map((d) => ({name: d.name, p: d.p, ref: d.ref,
                                                    role: d.role, link: d.link}))} : null,
  reply: reply ? attrs(reply, ['data-ok', 'data-code', 'data-cmd']) : null,
  replyChanges: window.__testReplyChanges || 0,
  events: [...document.querySelectorAll('ul#events > li')].map(
    (li) => [li.getAttribute('data-kind'), li.textContent]),
  replayT: text('#replay-t'),
  sent: window.__testSent || [],
};
"""

# Counts every change to #last-reply (attributes, text, the element replaced), so that a
# reply identical to the last one is still seen; and keeps what the page sends.
INSTRUMENT_JS = r"""
if (!window.__testObserver) {
  window.__testReplyChanges = 0;
  const touches = (n) => n && n.nodeType === 1 &&
    (n.id === 'last-reply' || n.closest('#last-reply') || n.querySelector('#last-reply'));
  window.__testObserver = new MutationObserver((records) => {
    for (const r of records) {
      const t = r.target.nodeType === 1 ? r.target : r.target.parentElement;
      if (touches(t) || [...r.addedNodes].some(touches)) {
        window.__testReplyChanges++;
        return;
      }
    }
  });
  window.__testObserver.observe(document.body,
    {subtree: true, attributes: true, childList: true, characterData: true});
  window.__testSent = [];
  const send = WebSocket.prototype.send;
  WebSocket.prototype.send = function (data) {
    try { window.__testSent.push(JSON.parse(data)); } catch (e) { /* not JSON */ }
    return send.call(this, data);
  };
}
return true;
"""


def num(v):
    return None if v in (None, "") else float(v)


def fit(points):
    """The least-squares slope of y over x."""
    mx = sum(x for x, _ in points) / len(points)
    my = sum(y for _, y in points) / len(points)
    return sum((x - mx) * (y - my) for x, y in points) / sum((x - mx) ** 2 for x, _ in points)


def row_pos(row, prefix):
    vals = [row.get("data-%s%s" % (prefix, k)) for k in "xyz"]
    if all(v in (None, "") for v in vals):
        return None
    return tuple(float(v) for v in vals)


class Browser:
    """One headless Chromium; its console log gathered as it goes (get_log drains it)."""

    def __init__(self, test):
        webdriver, Service = import_selenium()
        if not os.access(CHROMEDRIVER, os.X_OK):
            raise AssertionError("no %s: %s" % (CHROMEDRIVER, INSTALL_HINT))
        opts = webdriver.ChromeOptions()
        for a in CHROME_ARGS:
            opts.add_argument(a)
        opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        try:
            self.driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER),
                                           options=opts)
        except Exception as e:  # noqa: BLE001 - the reason, with the hint
            raise AssertionError("cannot start headless Chromium (%s): %s" % (e, INSTALL_HINT))
        test.addCleanup(self.quit)
        self.driver.set_page_load_timeout(scaled(20.0))
        self.driver.set_script_timeout(scaled(10.0))
        self.log = []
        self.test = test

    def quit(self):
        if self.driver is not None:
            try:
                self.drain_log()
                self.driver.quit()
            except Exception:  # noqa: BLE001 - already gone
                pass
            self.driver = None

    def drain_log(self):
        try:
            self.log += self.driver.get_log("browser")
        except Exception:  # noqa: BLE001
            pass
        return self.log

    def js_errors(self):
        """SEVERE entries but the favicon's 404 (the one request no page makes itself)."""
        return [e for e in self.drain_log() if e.get("level") == "SEVERE" and
                not (e.get("source") == "network" and "favicon" in e.get("message", ""))]

    def open(self, url, mode):
        self.driver.get("about:blank")  # so that a new fragment is a new page load
        self.driver.get(url)
        self.js(INSTRUMENT_JS)
        return self.wait(lambda s: s["connected"] == "true" and s["mode"] == mode and
                         s["frame"] is not None, scaled(10.0),
                         "the page connected (body[data-connected=true][data-mode=%s]) with a "
                         "frame" % mode)

    def js(self, script, *args):
        return self.driver.execute_script(script, *args)

    def snapshot(self):
        return self.js(SNAPSHOT_JS)

    def wait(self, predicate, timeout, what):
        deadline = time.monotonic() + timeout
        while True:
            s = self.snapshot()
            if predicate(s):
                return s
            if time.monotonic() >= deadline:
                self.test.fail("the page: timed out after %.1f s waiting for %s; it shows:\n%s"
                               % (timeout, what, describe(s)))
            time.sleep(0.02)

    def find(self, css):
        from selenium.webdriver.common.by import By
        found = self.driver.find_elements(By.CSS_SELECTOR, css)
        return found[0] if found else None

    def click(self, css, timeout=None):
        """Waits until the element exists and is enabled, then clicks it."""
        deadline = time.monotonic() + (scaled(5.0) if timeout is None else timeout)
        while True:
            el = self.find(css)
            if el is not None and el.is_enabled() and el.is_displayed():
                el.click()
                return
            if time.monotonic() >= deadline:
                self.test.fail("no enabled, visible %s on the page within %.1f s (%s)" %
                               (css, timeout or scaled(5.0),
                                "absent" if el is None else "disabled or hidden"))
            time.sleep(0.05)

    def command(self, cmd, css=None):
        """Clicks a command button; returns #last-reply's attributes once it changes for it."""
        before = self.snapshot()["replyChanges"]
        self.click(css or 'button[data-cmd="%s"]' % cmd)
        self.accept_dialog()
        s = self.wait(lambda s: s["replyChanges"] > before and s["reply"] and
                      s["reply"]["data-cmd"] == cmd and s["reply"]["data-ok"] in ("true", "false"),
                      scaled(3.0), "#last-reply for %s" % cmd)
        return s["reply"]

    def send(self, obj):
        """window.flockdView.send(obj); returns #last-reply's attributes once it changes for
        it."""
        before = self.snapshot()["replyChanges"]
        sent = self.js("return window.flockdView.send(arguments[0]);", obj)
        self.test.assertIsNotNone(sent, "flockdView.send(%s) sent nothing" % obj)
        s = self.wait(lambda s: s["replyChanges"] > before and s["reply"] and
                      s["reply"]["data-cmd"] == obj["cmd"] and
                      s["reply"]["data-ok"] in ("true", "false"),
                      scaled(3.0), "#last-reply for %s" % obj)
        return s["reply"]

    def accept_dialog(self):
        """A confirm() before a command (the E-STOP may ask): accepted."""
        try:
            self.driver.switch_to.alert.accept()
        except Exception:  # noqa: BLE001 - no dialog
            pass


def describe(s):
    if s is None:
        return "nothing"
    out = dict(s)
    out["events"] = s.get("events", [])[-8:]
    out["sent"] = s.get("sent", [])[-5:]
    if out.get("frame"):
        out["frame"] = dict(out["frame"])
    return json.dumps(out, indent=1)[:6000]


def finish_view(test, b, view):
    """No JavaScript error in the page, then the browser closed and flockd-view stopped by
    SIGTERM; its exit status."""
    errors = b.js_errors()
    b.quit()
    test.assertEqual(errors, [], "errors in the browser's log:\n%s" %
                     "\n".join(json.dumps(e) for e in errors))
    view.send_signal(signal.SIGTERM)
    try:
        return view.wait(scaled(5.0))
    except subprocess.TimeoutExpired:
        test.fail("flockd-view still running %.1f s after SIGTERM" % scaled(5.0))


def artifacts_dir(test):
    path = os.environ.get("FLOCKD_TEST_ARTIFACTS") or test.tmp
    os.makedirs(path, exist_ok=True)
    return path


class WebLiveTest(hil.HilTestCase):
    # The fastest a drone (or its reference) moves where the rows are compared with status:
    # on the ground, hovering, and flying the line in formation at the VC's 0.5 m/s (the
    # controller's overshoot on top). Between two samples dt apart it moves at most
    # V_BOUND * dt, plus one telemetry period (the 50 Hz log block: p is the last one
    # received) and the 4-decimal, 2-decimal roundings.
    V_BOUND = 1.0
    # Where drones move faster: right after a loss, the others step aside or reshape at up
    # to the transition's 2 m/s relative speed (mission.transition.max_relative_speed's
    # default) on top of the VC's 0.5 m/s.
    V_TRANSITION = 2.5
    TELEMETRY_S = 0.02
    NOISE_M = 0.01

    def setUp(self):
        super().setUp()
        self.capture = os.path.join(self.tmp, "capture.jsonl")
        self.d = self.started(LIVE, args=["--capture", self.capture])
        self.browser = Browser(self)
        self.events = self.d.client(timeout=scaled(2.0))
        self.addCleanup(self.events.close)
        self.assertTrue(self.events.ok("subscribe")["subscribed"])

    # --- checks ---

    def web_url(self):
        s = self.d.status()
        self.assertIn("web", s, "status has no `web`: %s" % json.dumps(s)[:500])
        web = s["web"]
        m = re.fullmatch(r"127\.0\.0\.1:(\d+)", str(web.get("listen")))
        self.assertTrue(m and int(m.group(1)) != 0, "web.listen: %s" % web)
        port = int(m.group(1))
        self.assertEqual(web.get("token_file"), os.path.join(self.tmp, "flockd.web-token"),
                         "the token file's default: named after the control socket, beside it")
        with open(web["token_file"]) as f:
            content = f.read()
        self.assertRegex(content, r"^[0-9a-f]{32}\n$", "the token file")
        self.assertEqual(os.stat(web["token_file"]).st_mode & 0o777, 0o640)
        token = content.strip()
        p = self.d.ctl("web-url")
        url = p.stdout.strip()
        self.assertEqual(url, "http://127.0.0.1:%d/#token=%s" % (port, token),
                         "flockctl web-url")
        return url, port, token

    def follows_status(self, what, client, v_bound=None):
        """Status now; then the page must show a frame at least as new within one update,
        whose every row agrees with it (positions within what a drone moving at v_bound
        covers between the two). Returns (status, snapshot)."""
        s = client.ok("status")
        asked = time.monotonic()
        t_s = s["t"]
        # #t has 2 decimals: a frame at t_s or later shows t_s rounded, or more
        snap = self.browser.wait(lambda p: p["t"] not in (None, "") and p["frame"] and
                                 float(p["t"]) >= round(t_s, 2) - 1e-9 and
                                 abs(float(p["t"]) - p["frame"]["t"]) <= 0.005 + 1e-9,
                                 1.0 / RATE_HZ + scaled(0.4),
                                 "%s: a frame at t >= %.3f (status's t), within one update" %
                                 (what, t_s))
        waited = time.monotonic() - asked
        t_f = float(snap["t"])
        dt = abs(t_f - t_s) + 0.005
        self.assertLessEqual(t_f - t_s, 1.0 / RATE_HZ + scaled(0.3) + 0.01,
                             "%s: the first frame the page shows after status is %.3f s "
                             "newer" % (what, t_f - t_s))
        rows = {r["data-name"]: r for r in snap["rows"]}
        self.assertEqual([r["data-name"] for r in snap["rows"]],
                         [dr["name"] for dr in s["drones"]], "%s: the rows" % what)
        allowed = (v_bound or self.V_BOUND) * (dt + self.TELEMETRY_S) + self.NOISE_M
        worst = 0.0
        for dr in s["drones"]:
            row = rows[dr["name"]]
            self.assertEqual((row["data-role"], row["data-link"]), (dr["role"], dr["link"]),
                             "%s: %s's row says %s/%s, status %s/%s" %
                             (what, dr["name"], row["data-role"], row["data-link"], dr["role"],
                              dr["link"]))
            for key, prefix in (("position", ""), ("reference", "ref-")):
                shown, known = row_pos(row, prefix), dr.get(key)
                if known is None:
                    self.assertIsNone(shown, "%s: %s's row shows a %s status does not know" %
                                      (what, dr["name"], key))
                    continue
                self.assertIsNotNone(shown, "%s: %s's row has no %s" % (what, dr["name"], key))
                gap = math.dist(shown, known)
                worst = max(worst, gap)
                self.assertLessEqual(gap, allowed,
                                     "%s: %s's row %s %s is %.3f m from status's %s "
                                     "(frame t %.2f, status t %.3f: at most %.3f m)" %
                                     (what, dr["name"], key, shown, gap, known, t_f, t_s,
                                      allowed))
        self.check_markers(snap, s, what)
        hil.log("%s: the page followed status within %.0f ms (frame t %.2f, status %.3f), "
                "rows within %.3f m (allowed %.3f)" % (what, waited * 1000, t_f, t_s, worst,
                                                       allowed))
        return s, snap

    def check_markers(self, snap, s, what):
        for view in ("top-view", "side-view"):
            markers = snap["markers"][view]
            self.assertIsNotNone(markers, "%s: no svg#%s" % (what, view))
            by_name = {m["name"]: m for m in markers}
            self.assertEqual(sorted(by_name), sorted(dr["name"] for dr in s["drones"]),
                             "%s: svg#%s circle.drone-marker" % (what, view))
            for dr in s["drones"]:
                cls = by_name[dr["name"]]["cls"]
                self.assertIn("role-" + dr["role"], cls, "%s: %s's marker in %s: %s" %
                              (what, dr["name"], view, cls))
                self.assertIn("link-" + dr["link"], cls, "%s: %s's marker in %s: %s" %
                              (what, dr["name"], view, cls))

    def check_top_view_to_scale(self, snap):
        """The top view's markers are where the rows say the drones are: every pair as far
        apart on the screen as in the room, up to one scale."""
        markers = {m["name"]: m for m in snap["markers"]["top-view"]}
        box = snap["markers"]["top-view-box"]
        pos = {r["data-name"]: row_pos(r, "") for r in snap["rows"]}
        for name, m in markers.items():
            self.assertTrue(box[0] <= m["cx"] <= box[2] and box[1] <= m["cy"] <= box[3] and
                            m["w"] > 0, "%s's marker is not in the top view: %s, view %s" %
                            (name, m, box))
        ratios = []
        for i, a in enumerate(DRONES):
            for b in DRONES[i + 1:]:
                world = math.dist(pos[a][:2], pos[b][:2])
                screen = math.dist((markers[a]["cx"], markers[a]["cy"]),
                                   (markers[b]["cx"], markers[b]["cy"]))
                if world > 0.5:
                    ratios.append((screen / world, a, b))
        lo, hi = min(ratios), max(ratios)
        hil.log("top view: %.1f to %.1f px a metre over %d pairs" % (lo[0], hi[0], len(ratios)))
        self.assertGreater(lo[0], 5.0, "the top view draws the formation %.1f px a metre" % lo[0])
        self.assertLess(hi[0] / lo[0], 1.15, "the top view's markers are not to scale: %s-%s "
                        "%.1f px/m, %s-%s %.1f px/m" % (lo[1], lo[2], lo[0], hi[1], hi[2], hi[0]))

    def in_formation(self, s):
        if s["state"] != "flying" or s["formation"].get("reshaping"):
            return False
        v = s.get("vc", {}).get("velocity") or [0, 0, 0]
        if math.hypot(*v) < 0.2:  # on its way along the line, not accelerating off the start
            return False
        for dr in s["drones"]:
            if dr["role"] != "member" or dr["position"] is None or \
                    math.dist(dr["position"], dr["reference"]) > 0.1:
                return False
        return True

    # --- the test ---

    def check_arena_drawn(self, b):
        """The room of configs/web.yaml drawn to scale in the top view (issue 17's live view):
        the box [-3, 9] x [-4, 4], the pillar (a cylinder at (3.0, 3.2), r 0.2) and the table
        (a box x 6.5..7.5, y -3.6..-2.8), placed by their fractions of the box worked out by
        hand from the config, y up (SVG's y down)."""
        g = b.driver.execute_script("""
            const box = document.querySelector('#top-view .arena-box');
            const q = n => document.querySelector('#top-view .obstacle[data-name="' + n + '"]');
            const r = e => e && e.getBBox();
            const p = q('pillar'), t = q('table');
            return {box: r(box), pillar: r(p), pillarTag: p && p.tagName,
                    table: r(t), tableTag: t && t.tagName,
                    count: document.querySelectorAll('#top-view .obstacle').length};""")
        self.assertIsNotNone(g["box"], "no arena box in the top view")
        self.assertEqual(g["count"], 2, "obstacles drawn: %s" % g)
        self.assertEqual((g["pillarTag"], g["tableTag"]), ("circle", "rect"), str(g))
        box = g["box"]
        self.assertAlmostEqual(box["width"] / box["height"], 12.0 / 8.0, delta=0.02,
                               msg="the arena box's proportions: %s" % box)

        def frac(rect, cx_m, cy_m):  # where the centre of `rect` is, as fractions of the box
            fx = (rect["x"] + rect["width"] / 2 - box["x"]) / box["width"]
            fy = (rect["y"] + rect["height"] / 2 - box["y"]) / box["height"]
            return fx, fy, (cx_m + 3.0) / 12.0, (4.0 - cy_m) / 8.0

        for name, rect, cx, cy in (("pillar", g["pillar"], 3.0, 3.2),
                                   ("table", g["table"], 7.0, -3.2)):
            fx, fy, ex, ey = frac(rect, cx, cy)
            self.assertAlmostEqual(fx, ex, delta=0.01, msg="%s's x in the box" % name)
            self.assertAlmostEqual(fy, ey, delta=0.01, msg="%s's y in the box" % name)
        self.assertAlmostEqual(g["pillar"]["width"] / box["width"], 0.4 / 12.0, delta=0.003,
                               msg="the pillar's diameter to scale")
        self.assertAlmostEqual(g["table"]["width"] / box["width"], 1.0 / 12.0, delta=0.003,
                               msg="the table's width to scale")
        hil.log("arena drawn to scale: box %.0f x %.0f px, pillar and table in place" %
                (box["width"], box["height"]))

    def test_live_view(self):
        d, b = self.d, self.browser
        url, port, token = self.web_url()
        with d.client(timeout=scaled(2.0)) as c:
            # Read-only without the token: nothing a click sends moves the mission.
            b.open("http://127.0.0.1:%d/" % port, "live")
            buttons = ['button[data-cmd="%s"]' % k for k in
                       ("takeoff", "assemble", "go", "pause", "resume", "land")] + \
                ["button#estop", 'button[data-cmd="detach"][data-drone="cf3"]']
            for css in buttons:
                self.assertIsNotNone(b.find(css), "no %s on the page" % css)
            enabled = [css for css in buttons if b.find(css).is_enabled()]
            hil.log("without the token, %d of %d command buttons enabled" %
                    (len(enabled), len(buttons)))
            if 'button[data-cmd="takeoff"]' in enabled:  # a page that lets one click
                reply = b.command("takeoff")
                self.assertEqual((reply["data-ok"], reply["data-code"]), ("false", "forbidden"),
                                 "take-off clicked without the token: %s" % reply)
            # What the page sends without a token (none at all, and an empty one) is refused.
            for msg in ({"cmd": "takeoff"}, {"cmd": "takeoff", "token": ""}):
                reply = b.send(msg)
                self.assertEqual((reply["data-ok"], reply["data-code"]), ("false", "forbidden"),
                                 "%s without the token: %s" % (msg, reply))
            # A wrong token typed in: the button is there to click, the station refuses it.
            el = b.find("input#token")
            self.assertIsNotNone(el, "no input#token")
            el.clear()
            el.send_keys("0123456789abcdef" * 2)
            reply = b.command("takeoff")
            self.assertEqual((reply["data-ok"], reply["data-code"]), ("false", "forbidden"),
                             "take-off clicked with a wrong token: %s" % reply)
            time.sleep(0.5)
            self.assertEqual(c.ok("status")["state"], "ready", "a refused take-off moved it")
            self.events.wait_event(lambda e: False, 0.2)
            moved = [e for e in self.events.events if e["kind"] in ("state", "takeoff")]
            self.assertEqual(moved, [], "events after a refused take-off")

            self.check_arena_drawn(b)

            # With the token (from the URL's fragment).
            s0 = b.open(url, "live")
            self.assertEqual([r["data-name"] for r in s0["rows"]], DRONES)
            for name in DRONES:
                self.assertIsNotNone(
                    b.find('tr.drone-row[data-name="%s"] button[data-cmd="detach"]'
                           '[data-drone="%s"]' % (name, name)), "%s's detach button" % name)
            self.follows_status("ready", c)
            frames0 = int(b.snapshot()["frames"])
            t_frames0 = time.monotonic()

            reply = b.command("takeoff")
            self.assertEqual(reply["data-ok"], "true", "take-off with the token: %s" % reply)
            d.wait_state("hovering", scaled(6.0), c)
            s, _ = self.follows_status("hovering", c)
            frames1 = int(b.snapshot()["frames"])
            rate = (frames1 - frames0) / (time.monotonic() - t_frames0)
            hil.log("#frames: %d -> %d, %.1f a second" % (frames0, frames1, rate))
            self.assertGreater(rate, 0.5 * RATE_HZ, "#frames[data-count] counts %.1f/s" % rate)
            self.assertLess(rate, 1.5 * RATE_HZ, "#frames[data-count] counts %.1f/s" % rate)

            self.assertEqual(b.command("assemble")["data-ok"], "true")
            d.wait_state("holding", scaled(8.0), c)
            self.assertEqual(b.command("go")["data-ok"], "true")
            d.wait_state("flying", scaled(2.0), c)
            d.wait_for(self.in_formation, scaled(6.0), "every drone in its slot, on the line",
                       c)
            s, snap = self.follows_status("flying in formation", c)
            self.check_top_view_to_scale(snap)
            shot = os.path.join(artifacts_dir(self), "web-live-flying.png")
            self.assertTrue(b.driver.save_screenshot(shot), "no screenshot")
            with open(shot, "rb") as f:
                png = f.read()
            self.assertTrue(png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 10_000,
                            "the screenshot: %d bytes" % len(png))
            print("screenshot: %s" % shot, flush=True)
            hil.log("screenshot (t = %.2f, flying, all six in their slots): %s" % (s["t"], shot))
            self.follows_status("flying", c)

            # A fault on cf5: its row and markers, nobody else's.
            d.ctl("sim", "fault", VICTIM, "dead")

            def settled(st):
                return all((dr["role"] == "lost") == (dr["name"] == VICTIM)
                           for dr in st["drones"])

            d.wait_for(settled, scaled(2.0), VICTIM + " lost, nobody else", c, period=0.01)
            s, snap = self.follows_status(VICTIM + " lost", c, self.V_TRANSITION)
            for dr in s["drones"]:
                if dr["name"] == VICTIM:
                    self.assertEqual((dr["role"], dr["link"]), ("lost", "lost"), dr)
                    self.assertEqual(dr["radio"], RADIOS[VICTIM])
                else:
                    self.assertEqual((dr["role"], dr["link"]), ("member", "ok"), dr)
            row = {r["data-name"]: r for r in snap["rows"]}[VICTIM]
            self.assertEqual((row["data-role"], row["data-link"]), ("lost", "lost"), row)
            top = {m["name"]: m["cls"] for m in snap["markers"]["top-view"]}
            self.assertIn("link-lost", top[VICTIM])
            self.assertNotIn("link-ok", top[VICTIM])
            for name in DRONES:
                if name != VICTIM:
                    self.assertIn("role-member", top[name], name)
                    self.assertIn("link-ok", top[name], name)
            b.wait(lambda p: any(k == "lost" and VICTIM in txt for k, txt in p["events"]),
                   scaled(2.0), "ul#events > li[data-kind=lost] naming " + VICTIM)
            d.wait_for(lambda st: st["formation"]["slots"] == 5 and
                       not st["formation"]["reshaping"] and
                       all(dr["role"] == "lost" or math.dist(dr["position"], dr["reference"]) <
                           0.1 for dr in st["drones"]), scaled(5.0),
                       "the reshape to 5, every member within 0.1 m of its new slot", c)
            self.follows_status("flying on without " + VICTIM, c)

            # The E-STOP.
            reply = b.command("estop", "button#estop")
            self.assertEqual(reply["data-ok"], "true", "E-STOP: %s" % reply)
            estop = self.events.wait_event(lambda e: e["kind"] == "estop", scaled(1.0))
            self.assertIsNotNone(estop, "no estop event after the E-STOP click")
            self.assertNotIn("drone", estop, "the E-STOP stopped one drone only: %s" % estop)
            d.wait_state("emergency", scaled(1.0), c)
            b.wait(lambda p: "emergency" in (p["state"] or ""), 1.0 / RATE_HZ + scaled(0.4),
                   "#state emergency within one update")
            # Motors off: they fall (0.35 s from 0.6 m); on the floor, the rows again.
            time.sleep(1.0)
            self.follows_status("after the emergency stop", c)
            t_end = c.ok("status")["t"]

        errors = b.js_errors()
        b.quit()
        self.assertEqual(errors, [], "errors in the browser's log:\n%s" %
                         "\n".join(json.dumps(e) for e in errors))
        d.signal(signal.SIGTERM)
        self.assertExit(d, 0, scaled(5.0), "SIGTERM after the E-STOP")
        self.check_capture(estop["t"], t_end)

    def check_capture(self, t_estop, t_end):
        """The emergency stop on the air after the click (mission time t_estop) and before
        the exit: capture t = mission t + the gap between the capture's epoch and the
        mission's (>= 0, and below the first exchange's t), so [t_estop, t_end) holds what
        the click sent and nothing of the exit's own final stop."""
        with open(self.capture) as f:
            lines = [json.loads(line) for line in f]
        offset_bound = lines[0]["t"]
        self.assertLess(offset_bound, 1.0, "the capture starts late: %s" % lines[0])

        def decode(tx):
            raw = bytes.fromhex(tx)
            return (raw[0] >> 4, raw[0] & 3, raw[1:]) if raw else (None, None, b"")

        window = [ln for ln in lines if t_estop <= ln["t"] < t_end]
        quick = t_estop + offset_bound + scaled(0.3)
        for radio in (0, 1):
            bc = [ln for ln in window if ln.get("link") == "broadcast" and ln["radio"] == radio
                  and decode(ln["tx"]) == (9, 1, b"\x03")]
            self.assertTrue(bc and bc[0]["t"] <= quick,
                            "no emergency-stop broadcast on radio %d within %.2f s of the click"
                            % (radio, quick - t_estop))
        for name in DRONES:
            if name == VICTIM:
                continue  # dead: no ack to be had; the broadcast on its radio is its e-stop
            mine = [ln for ln in window if ln.get("link") == name]
            stops = [ln for ln in mine if decode(ln["tx"]) in ((9, 1, b"\x03"), (6, 1, b"\x03"))]
            self.assertTrue(stops, "no emergency stop sent to %s after the click" % name)
            acked = [ln for ln in stops if ln["acked"]]
            self.assertTrue(acked and acked[0]["t"] <= quick,
                            "%s: no acked emergency stop within %.2f s of the click: %s" %
                            (name, quick - t_estop, json.dumps(stops[:3])))
            first = acked[0]["t"]
            after = [decode(ln["tx"]) for ln in mine if ln["t"] > first and ln["acked"]]
            setpoints = [x for x in after if x[:2] == (7, 0)]
            self.assertTrue(setpoints, "%s: no setpoint after the e-stop" % name)
            self.assertTrue(all(x == (7, 0, b"\x00") for x in setpoints),
                            "%s: a flying setpoint after the e-stop: %s" %
                            (name, [x for x in setpoints if x != (7, 0, b"\x00")][:3]))
            hil.log("%s: e-stop acked %.1f ms after the click (capture time), then %d stop "
                    "setpoints" % (name, (first - t_estop) * 1000, len(setpoints)))


def serve_view(test, rec, args):
    """flockd-view --listen 127.0.0.1:0 ARGS REC, a helper process of the test; returns
    (process, its stdout lines up to the serving line, that line's match: recording, URL,
    port). Fails if it exits or prints no serving line within 10 s. The rest of its stdout
    is drained, so that it never blocks on a full pipe."""
    exe = flockd_view_exe()
    test.assertTrue(os.access(exe, os.X_OK), "no flockd-view at %s (not built?)" % exe)
    stderr = os.path.join(test.tmp, "view.stderr")
    with open(stderr, "wb") as err:
        p = test.popen([exe, "--listen", "127.0.0.1:0"] + list(args) + [rec],
                       stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=err)
    lines, buf = [], b""
    pattern = re.compile(r"flockd-view: serving (.+) on (http://127\.0\.0\.1:(\d+)/)")
    deadline = time.monotonic() + scaled(10.0)
    while not (lines and pattern.fullmatch(lines[-1])) and len(lines) < 20:
        r, _, _ = select.select([p.stdout], [], [], max(0.0, deadline - time.monotonic()))
        if not r:
            test.fail("flockd-view printed no serving line within %.1f s: %r" %
                      (scaled(10.0), lines + [buf]))
        chunk = os.read(p.stdout.fileno(), 4096)
        if not chunk:
            with open(stderr) as f:
                test.fail("flockd-view exited (%s) before its serving line: %r\n%s" %
                          (p.wait(), lines + [buf], f.read()))
        buf += chunk
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            lines.append(line.decode(errors="replace"))
    m = pattern.fullmatch(lines[-1])
    test.assertTrue(m, "flockd-view's stdout: %r" % lines)
    test.assertNotEqual(m.group(3), "0")
    threading.Thread(target=lambda: [None for _ in iter(lambda: os.read(
        p.stdout.fileno(), 65536), b"")], daemon=True).start()
    return p, lines, m


class WebReplayTest(hil.HilTestCase):
    def record(self):
        rec = os.path.join(self.tmp, "flight.csv")
        d = self.daemon(REPLAY, args=["--exit-when-done"], sets=["recording.path=" + rec])
        self.assertExit(d, 0, scaled(60.0), "the scripted flight")
        by_drone, vc = {}, []
        with open(rec, newline="") as f:
            for row in csv.DictReader(f):
                row["_t"] = float(row["t"])
                (vc if row["who"] == "vc" else by_drone.setdefault(row["who"], [])).append(row)
        self.assertEqual(sorted(by_drone), DRONES)
        return rec, vc, by_drone

    def serve(self, rec):
        """flockd-view on the recording; returns (process, URL) from its first stdout line.
        A first line that is not the serving line is a failure, reported at the end of the
        test (the URL is still taken from a later line, so that the rest is checked too)."""
        p, lines, m = serve_view(self, rec, ["--config", REPLAY])
        if len(lines) > 1:
            self.problems.append("flockd-view's first stdout line is not `flockd-view: serving "
                                 "RECORDING on URL` but %r (the serving line is line %d)" %
                                 (lines[0], len(lines)))
        self.assertTrue(m.group(1) == rec or os.path.basename(m.group(1)) == "flight.csv",
                        lines[-1])
        return p, m.group(2)

    @staticmethod
    def at(rows, t):
        """The row with the greatest t' <= t (the last of equal ones)."""
        i = bisect.bisect_right([r["_t"] for r in rows], t)
        return rows[i - 1] if i else None

    def seek(self, b, t):
        """Seeks with input#replay-seek (its value set, a change event); returns the t the
        page sent."""
        info = b.js("""
            const i = document.querySelector('input#replay-seek');
            if (!i) return null;
            const n = (window.__testSent || []).length;
            const min = parseFloat(i.min || '0'), max = parseFloat(i.max || '100');
            return {min, max, step: i.step, n};""")
        self.assertIsNotNone(info, "no input#replay-seek")
        duration = self.duration
        # The range in seconds (max the duration), or in any other unit: the same fraction.
        if abs(info["max"] - duration) <= 1.0:
            value = t
        else:
            value = info["min"] + (info["max"] - info["min"]) * t / duration
        b.js("""const i = document.querySelector('input#replay-seek');
                i.value = String(arguments[0]);
                i.dispatchEvent(new Event('change', {bubbles: true}));""", value)
        s = b.wait(lambda p: any(m.get("cmd") == "seek" for m in p["sent"][info["n"]:]),
                   scaled(2.0), "a seek sent after the change event on input#replay-seek")
        sent = [m for m in s["sent"][info["n"]:] if m.get("cmd") == "seek"][-1]
        self.assertIsInstance(sent.get("t"), (int, float), sent)
        # The range's step may round it, by no more than a step (or 0.1 s).
        self.assertLess(abs(sent["t"] - t), 0.11, "asked for t = %.4f, the page sent %s" %
                        (t, sent))
        return float(sent["t"])

    def expected(self, t):
        vc = self.at(self.vc, t)
        return vc, {name: self.at(rows, t) for name, rows in self.by_drone.items()}

    def matches(self, snap, t):
        """Empty when the page shows the recording at t; else what differs."""
        vc, rows = self.expected(t)
        diffs = []
        shown = {r["data-name"]: r for r in snap["rows"]}
        if sorted(shown) != DRONES:
            return ["rows %s" % sorted(shown)]
        for name in DRONES:
            want, row = rows[name], shown[name]
            for col, attr in (("x", "data-ref-x"), ("y", "data-ref-y"), ("z", "data-ref-z"),
                              ("px", "data-x"), ("py", "data-y"), ("pz", "data-z")):
                a, e = num(row[attr]), num(want[col])
                if (a is None) != (e is None) or (a is not None and abs(a - e) > 1e-9):
                    diffs.append("%s %s = %r, the recording's %s at t' = %s: %r" %
                                 (name, attr, row[attr], col, want["t"], want[col]))
            for col in ("role", "link"):
                if row["data-" + col] != want[col]:
                    diffs.append("%s data-%s %r, recorded %r" % (name, col, row["data-" + col],
                                                                  want[col]))
        f = snap["frame"]
        if f is None or not f.get("vc") or f["vc"].get("p") is None:
            diffs.append("no VC in the last frame")
        else:
            for k, col in enumerate("xyz"):
                if abs(f["vc"]["p"][k] - float(vc[col])) > 1e-9:
                    diffs.append("VC %s = %r, recorded %s" % (col, f["vc"]["p"][k], vc[col]))
            if f.get("state") != vc["state"]:
                diffs.append("frame state %r, recorded %r" % (f.get("state"), vc["state"]))
        return diffs

    def wait_match(self, b, t):
        """The page shows the recording at t within a few updates; else fails with what
        differs."""
        deadline = time.monotonic() + scaled(3.0)
        while True:
            snap = b.snapshot()
            diffs = self.matches(snap, t)
            if not diffs:
                return snap
            if time.monotonic() >= deadline:
                self.fail("after a seek to t = %.4f the page does not show the recording's rows "
                          "at t' = %s (%d differences):\n  %s" %
                          (t, self.at(self.vc, t)["t"], len(diffs), "\n  ".join(diffs[:20])))
            time.sleep(0.03)

    def test_replay(self):
        self.problems = []
        rec, self.vc, self.by_drone = self.record()
        self.duration = self.vc[-1]["_t"]
        lost_at = min(r["_t"] for r in self.by_drone[VICTIM] if r["role"] == "lost")
        hil.log("recorded %d VC rows to t = %.2f s; %s lost from t = %.2f" %
                (len(self.vc), self.duration, VICTIM, lost_at))
        self.assertGreater(self.duration, 12.0)
        view, url = self.serve(rec)
        b = Browser(self)
        b.open(url, "replay")
        b.click("button#replay-pause")
        b.wait(lambda p: p["frame"]["replay"] and p["frame"]["replay"]["playing"] is False,
               scaled(2.0), "the replay paused (frame.replay.playing false)")
        on_row = next(r["_t"] for r in self.vc if r["_t"] > 3.0)  # exactly a row's time
        # With the slider (its step may round the time), then with seeks the page sends as
        # given (flockdView.send), between two rows: just before cf5's first `lost` row (the
        # row before it shows), and just after it.
        for how, want in (("slider", 6.2345), ("slider", on_row), ("slider", 1.0),
                          ("send", lost_at + 0.0049), ("send", lost_at - 0.0001),
                          ("send", 12.3456), ("slider", self.duration - 0.5)):
            if how == "slider":
                t = self.seek(b, want)
            else:
                t = want
                reply = b.send({"cmd": "seek", "t": t})
                self.assertEqual(reply["data-ok"], "true", "seek %.4f: %s" % (t, reply))
            snap = self.wait_match(b, t)
            self.assertIs(snap["frame"]["replay"]["playing"], False, "seeking started it")
            time.sleep(0.3)  # paused: it stays there
            self.assertEqual(self.matches(b.snapshot(), t), [], "moved while paused")
            victim = {r["data-name"]: r for r in snap["rows"]}[VICTIM]["data-role"]
            hil.log("seek (%s) to %.4f: the rows at t' = %s, VC and every drone equal (%s %s)"
                    % (how, t, self.at(self.vc, t)["t"], VICTIM, victim))
            if want == lost_at - 0.0001:
                self.assertNotEqual(victim, "lost", "the row after t shows")
            if want == lost_at + 0.0049:
                self.assertEqual(victim, "lost", "the row before t shows")
        roles = {r["data-name"]: r["data-role"] for r in b.snapshot()["rows"]}
        self.assertEqual(roles[VICTIM], "lost", "at the end %s is lost: %s" % (VICTIM, roles))

        # Speed 4: replay time over wall time, fitted over the samples of 2.5 s.
        sel = b.find("select#replay-speed")
        self.assertIsNotNone(sel, "no select#replay-speed")
        ok = b.js("""const s = document.querySelector('select#replay-speed');
            const o = [...s.options].find((o) => parseFloat(o.value) === 4);
            if (!o) return [...s.options].map((o) => o.value);
            s.value = o.value;
            s.dispatchEvent(new Event('change', {bubbles: true}));
            return true;""")
        self.assertIs(ok, True, "select#replay-speed has no 4: %s" % ok)
        b.wait(lambda p: p["frame"]["replay"]["speed"] == 4, scaled(2.0), "speed 4")
        self.seek(b, 1.0)
        b.click("button#replay-play")
        b.wait(lambda p: p["frame"]["replay"]["playing"] is True, scaled(2.0), "playing")
        samples = []
        end = time.monotonic() + 2.5
        while time.monotonic() < end:
            s = b.snapshot()
            samples.append((time.monotonic(), s["frame"]["t"], s["replayT"]))
            time.sleep(0.05)
        b.click("button#replay-pause")
        n = len(samples)
        slope = fit([(w, t) for w, t, _ in samples])
        shown = []
        for w, t, text in samples:
            m = re.search(r"-?\d+(\.\d+)?", text or "")
            self.assertTrue(m, "#replay-t shows %r" % text)
            shown.append((w, float(m.group(0))))
            # #replay-t says the time of the frame the page has (to its 2 decimals)
            self.assertLess(abs(float(m.group(0)) - t), 0.41, "#replay-t %r, frame t %.2f" %
                            (text, t))
        slope_shown = fit(shown)
        hil.log("speed 4: replay t %.2f -> %.2f over %.2f s of wall time: frames x%.2f, "
                "#replay-t x%.2f (%d samples)" % (samples[0][1], samples[-1][1],
                                                  samples[-1][0] - samples[0][0], slope,
                                                  slope_shown, n))
        self.assertLess(abs(slope - 4.0), 0.6, "replay at speed 4: frames at x%.2f" % slope)
        self.assertLess(abs(slope_shown - 4.0), 0.6, "replay at speed 4: #replay-t at x%.2f" %
                        slope_shown)
        code = finish_view(self, b, view)
        hil.log("flockd-view exited %s on SIGTERM" % code)
        self.assertEqual(self.problems, [], "\n".join(self.problems))


# Before the page's own script: every frame message its WebSocket delivers is counted
# (window.__testWsFrames), by a listener of the socket's own, beside the page's onmessage.
COUNT_WS_JS = r"""
window.__testWsFrames = 0;
window.WebSocket = class extends window.WebSocket {
  constructor(...args) {
    super(...args);
    this.addEventListener('message', (ev) => {
      try { if (JSON.parse(ev.data).type === 'frame') window.__testWsFrames++; } catch (e) { }
    });
  }
};
"""

# One JS turn: the page's frame counters, the socket's, and where the replay was at the
# page's last frame.
COUNT_JS = r"""
const v = window.flockdView, f = v && v.lastFrame, r = f && f.replay;
const el = document.querySelector('#frames');
return {frames: v ? v.frames : null, shown: el ? el.getAttribute('data-count') : null,
        ws: window.__testWsFrames === undefined ? null : window.__testWsFrames,
        t: r ? r.t : null, playing: r ? r.playing : null, speed: r ? r.speed : null,
        ms: v && Array.isArray(v.frameMs) ? v.frameMs.length : null};
"""

# One JS turn: the last frame, every row and every marker (so they belong to that frame).
FIFTY_JS = r"""
const f = window.flockdView.lastFrame;
const names = ['data-name', 'data-role', 'data-link', 'data-x', 'data-y', 'data-z',
               'data-ref-x', 'data-ref-y', 'data-ref-z'];
const rows = [...document.querySelectorAll('tr.drone-row')].map((r) => {
  const o = {};
  for (const n of names) o[n] = r.getAttribute(n);
  const pos = r.querySelector('.pos');
  o.pos = pos ? pos.textContent : null;
  return o;
});
const views = {};
for (const id of ['top-view', 'side-view']) {
  const svg = document.getElementById(id);
  if (!svg) continue;
  const b = svg.getBoundingClientRect();
  views[id] = {box: [b.left, b.top, b.right, b.bottom],
               markers: [...svg.querySelectorAll('circle.drone-marker')].map((c) => {
                 const r = c.getBoundingClientRect();
                 return {name: c.getAttribute('data-name'), cls: c.getAttribute('class'),
                         vis: c.getAttribute('visibility'), x: r.left + r.width / 2,
                         y: r.top + r.height / 2, w: r.width};
               })};
}
return {t: f.t, vc: f.vc, state: f.state,
        drones: f.drones.map((d) => ({name: d.name, p: d.p, ref: d.ref, role: d.role,
                                      link: d.link})),
        rows, views};
"""


class WebFiftyDronesTest(hil.HilTestCase):
    """The issue's "readable at 10 Hz updates for 50 drones without dropping frames in an
    ordinary browser": a synthetic recording of 50 drones (cf1..cf50 in a ring of 5 m around a
    VC flying a circle, rows at 100 Hz for 40 s, three of them lost on the way), written in
    the Recorder's format and served by flockd-view at 10 Hz, watched by headless Chromium
    for WINDOW_S of wall time: the page counts every frame the server sent, handles each well
    within the frame period (flockdView.frameMs), its 50 rows and 100 markers show the frame
    it has, and its log has no error."""

    N = 50
    RING_R = 5.0       # the formation: a ring of this radius around the VC, turning with it
    VC_R = 3.0         # the VC: a circle of this radius around the origin,
    Z = 1.5            # at this height,
    DURATION = 40.0    # once in this long (0.47 m/s)
    ROW_HZ = 100       # a tick's rows every 10 ms
    # A drone's first `lost` row; its link is `degraded` for DEGRADED_S before, and from then
    # on its row keeps its last known position, velocity, battery and reference. Two inside
    # the window the page is watched (from about t = 2 s to 10 s), one after it.
    LOST = {"cf7": 4.0, "cf23": 6.5, "cf41": 25.0}
    DEGRADED_S = 1.0
    WINDOW_S = 8.0
    # The page's own work on a frame (from its text to the last DOM write: flockdView.frameMs),
    # 95th percentile. A frame comes every 100 ms; after the handler the browser has yet to
    # recompute style, lay out and paint what changed (in software here, --disable-gpu, on a
    # shared 2-core VM) and clicks (the E-STOP) must get their turn: half the period is the
    # handler's. Chromium is not what a sanitized build slows down, the machine it shares is:
    # the bound is stretched by hil.py's factor, to at most 80 ms (a handler that takes the
    # whole period falls behind the frames).
    P95_MS = min(50.0 * hil.SLOW, 80.0)

    def names(self):
        return ["cf%d" % (i + 1) for i in range(self.N)]

    def slot(self, i, t):
        """Drone i's reference (position, velocity) at t and the VC's (position, velocity,
        yaw): the ring turns with the VC's path-facing yaw."""
        w = 2 * math.pi / self.DURATION
        c, s = math.cos(w * t), math.sin(w * t)
        vc = (self.VC_R * c, self.VC_R * s, self.Z)
        vc_v = (-self.VC_R * w * s, self.VC_R * w * c, 0.0)
        yaw = math.remainder(w * t + math.pi / 2, 2 * math.pi)
        a = 2 * math.pi * i / self.N + w * t
        ref = (vc[0] + self.RING_R * math.cos(a), vc[1] + self.RING_R * math.sin(a), self.Z)
        ref_v = (vc_v[0] - self.RING_R * w * math.sin(a), vc_v[1] + self.RING_R * w * math.cos(a),
                 0.0)
        return ref, ref_v, vc, vc_v, yaw

    def write_recording(self, path):
        """The recording as daemon/recorder.cpp writes it (t %.3f; poses, yaw (rad) and
        velocities %.4f; vbat %.3f; a VC row, then one row per drone, every tick); returns
        its lines tick by tick (tick k at t = k / ROW_HZ), the header apart."""
        ticks = []
        frozen = {}
        with open(path, "w", newline="") as f:
            f.write("t,who,state,role,link,x,y,z,yaw,vx,vy,vz,px,py,pz,pvx,pvy,pvz,vbat\n")
            for k in range(int(round(self.DURATION * self.ROW_HZ)) + 1):
                t = k / self.ROW_HZ
                _, _, vc, vc_v, yaw = self.slot(0, t)
                lines = ["%.3f,vc,flying,,,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,,,,,,,\n" %
                         ((t,) + vc + (yaw,) + vc_v)]
                for i, name in enumerate(self.names()):
                    lost_at = self.LOST.get(name, math.inf)
                    if t >= lost_at:
                        lines.append("%.3f,%s,,lost,lost,%s" % (t, name, frozen[name]))
                        continue
                    ref, ref_v, _, _, _ = self.slot(i, t)
                    # a few centimetres off the reference, each drone its own way
                    off = (0.03 * math.sin(1.3 * t + i), 0.03 * math.cos(0.7 * t + 2 * i),
                           0.01 * math.sin(2.1 * t + 3 * i))
                    off_v = (0.039 * math.cos(1.3 * t + i), -0.021 * math.sin(0.7 * t + 2 * i),
                             0.021 * math.cos(2.1 * t + 3 * i))
                    p = tuple(r + o for r, o in zip(ref, off))
                    pv = tuple(r + o for r, o in zip(ref_v, off_v))
                    vbat = 4.15 - 0.01 * t - 0.004 * (i % 7)
                    tail = ("%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f," % (ref + (yaw,) + ref_v) +
                            "%.4f,%.4f,%.4f,%.4f,%.4f,%.4f," % (p + pv) + "%.3f\n" % vbat)
                    frozen[name] = tail
                    link = "degraded" if t >= lost_at - self.DEGRADED_S else "ok"
                    lines.append("%.3f,%s,,member,%s,%s" % (t, name, link, tail))
                f.writelines(lines)
                ticks.append(lines)
        return ticks

    def write_config(self, path):
        """The flight's config for flockd-view (its arena frames the views, to scale): the
        50 drones on three dongles, each on the ground below its first slot."""
        out = ["radios:"] + ["  - { id: %d, driver: mock }" % r for r in range(3)] + ["drones:"]
        for i, name in enumerate(self.names()):
            ref = self.slot(i, 0.0)[0]
            out.append("  - { name: %s, uri: radio://%d/%d/2M/E7E7E7E7%02X, "
                       "initial_position: [%.3f, %.3f, 0] }" %
                       (name, i // 17, 80 + 10 * (i // 17), i + 1, ref[0], ref[1]))
        out += ["formation: { shape: polygon, side: 0.6, d_min: 0.4, d_max: 11.0 }",
                "trajectory:",
                "  start: [0, 0, %.1f]" % self.Z,
                "  segments: [ { line: { length: 1 } } ]",
                "arena: { min: [-9, -9, 0], max: [9, 9, 3], margin: 0.3 }", ""]
        with open(path, "w") as f:
            f.write("\n".join(out))

    def expected(self, t):
        """The recording's rows at frame time t (a tick's own t): {who: row}."""
        k = int(round(t * self.ROW_HZ))
        self.assertTrue(0 <= k < len(self.ticks) and abs(k / self.ROW_HZ - t) < 1e-9,
                        "the frame's t %r is no tick of the recording" % t)
        header = "t,who,state,role,link,x,y,z,yaw,vx,vy,vz,px,py,pz,pvx,pvy,pvz,vbat".split(",")
        return {r["who"]: r for r in csv.DictReader(self.ticks[k], fieldnames=header)}

    def test_fifty_drones(self):
        t_start = time.monotonic()
        rec = os.path.join(self.tmp, "fifty.csv")
        cfg = os.path.join(self.tmp, "fifty.yaml")
        self.ticks = self.write_recording(rec)
        self.write_config(cfg)
        hil.log("wrote %s: %d ticks of %d rows, %.1f MB, in %.1f s" %
                (rec, len(self.ticks), len(self.ticks[0]), os.path.getsize(rec) / 1e6,
                 time.monotonic() - t_start))
        b = Browser(self)  # first: the replay plays from its start, Chromium takes seconds
        b.driver.execute_cdp_cmd("Page.addScriptToEvaluateOnNewDocument",
                                 {"source": COUNT_WS_JS})
        view, lines, m = serve_view(self, rec, ["--config", cfg, "--rate", str(RATE_HZ)])
        self.assertEqual(len(lines), 1, "flockd-view's stdout before its serving line: %r" %
                         lines)
        self.assertEqual(m.group(1), rec, lines[0])
        s = b.open(m.group(2), "replay")
        self.assertEqual([r["data-name"] for r in s["rows"]], self.names(), "the rows")
        b.wait(lambda p: int(p["frames"] or 0) >= 3, scaled(2.0), "three frames")

        # (1) Over the window the server sent a frame each 1/rate s and the page counted every
        # one. The socket's own count is what was delivered; the frames the server sent
        # between two the page had are also their replay times apart times the rate (speed
        # 1: a replay second is a wall second), which says whether any coalesced on the way
        # (docs/live-view.md: a client that falls behind gets the newest frame only).
        def count():
            before = time.monotonic()
            c = b.js(COUNT_JS)
            return (before + time.monotonic()) / 2, c
        w0, c0 = count()
        self.assertIsNotNone(c0["ms"], "no window.flockdView.frameMs (an array) on the page")
        self.assertIsNotNone(c0["ws"], "the frame count of the page's socket is not installed")
        time.sleep(self.WINDOW_S)
        w1, c1 = count()
        elapsed = w1 - w0
        got = c1["frames"] - c0["frames"]
        delivered = c1["ws"] - c0["ws"]
        sent = round((c1["t"] - c0["t"]) * RATE_HZ)
        hil.log("in %.2f s of wall time the page counted %d frames (%.2f a second), its socket "
                "delivered %d; %d were due (replay t %.2f -> %.2f)" %
                (elapsed, got, got / elapsed, delivered, sent, c0["t"], c1["t"]))
        for c in (c0, c1):
            self.assertEqual((c["playing"], c["speed"]), (True, 1), "the replay: %s" % c)
        self.assertEqual(c1["shown"], str(c1["frames"]), "#frames[data-count]")
        self.assertEqual(got, delivered, "the page counted %d of the %d frames its socket "
                         "delivered in %.2f s" % (got, delivered, elapsed))
        self.assertLessEqual(abs(delivered - sent), 1, "%d frames were due from the server "
                             "(replay t %.2f -> %.2f at %d Hz), %d reached the page" %
                             (sent, c0["t"], c1["t"], RATE_HZ, delivered))
        self.assertGreaterEqual(got, elapsed * RATE_HZ - 2,
                                "the page counted %d frames in %.2f s at %d Hz: it is behind, "
                                "or the server is (%d were due between the two frames read)" %
                                (got, elapsed, RATE_HZ, sent))

        # (2) How long the page took over each of them.
        self.assertEqual(c1["ms"], min(c1["frames"], 200),
                         "flockdView.frameMs keeps one duration a frame, the last 200")
        ms = sorted(b.js("return window.flockdView.frameMs.slice(-arguments[0]);", got))
        self.assertEqual(len(ms), got)
        p50, p95 = ms[len(ms) // 2], ms[math.ceil(0.95 * len(ms)) - 1]
        hil.log("frame handling over the window's %d frames: p50 %.2f ms, p95 %.2f ms, max "
                "%.2f ms (bound on p95: %.0f ms)" % (len(ms), p50, p95, ms[-1], self.P95_MS))
        self.assertLess(p95, self.P95_MS, "the page's handling of a frame: p95 %.1f ms (p50 "
                        "%.1f, max %.1f) over %d frames" % (p95, p50, ms[-1], len(ms)))

        # (3) A frame as shown: its 50 rows and 100 markers, read with it in one go.
        f = b.js(FIFTY_JS)
        want = self.expected(f["t"])
        self.assertEqual(f["state"], want["vc"]["state"])
        for k, col in enumerate("xyz"):
            self.assertAlmostEqual(f["vc"]["p"][k], float(want["vc"][col]), delta=1e-9)
        self.assertEqual([d["name"] for d in f["drones"]], self.names(), "the frame's drones")
        self.assertEqual([r["data-name"] for r in f["rows"]], self.names(), "the rows")
        lost = [d["name"] for d in f["drones"] if d["role"] == "lost"]
        self.assertEqual(lost, sorted((n for n, t in self.LOST.items() if f["t"] >= t),
                                      key=self.names().index), "lost at t = %.2f" % f["t"])
        self.assertGreaterEqual(len(lost), 2, "the frame sampled (t = %.2f) is too early to "
                                "show lost drones" % f["t"])
        for d, row in zip(f["drones"], f["rows"]):
            csv_row, name = want[d["name"]], d["name"]
            for key, cols in (("p", ("px", "py", "pz")), ("ref", ("x", "y", "z"))):
                for k, col in enumerate(cols):
                    self.assertAlmostEqual(d[key][k], float(csv_row[col]), delta=1e-9,
                                           msg="%s %s[%d] in the frame at t %s" %
                                           (name, key, k, csv_row["t"]))
            self.assertEqual((d["role"], d["link"]), (csv_row["role"], csv_row["link"]), name)
            shown = {"p": row_pos(row, ""), "ref": row_pos(row, "ref-")}
            for key in ("p", "ref"):
                self.assertIsNotNone(shown[key], "%s's row has no %s: %s" % (name, key, row))
                self.assertLess(math.dist(shown[key], d[key]), 1e-9,
                                "%s's row shows %s %s, its frame %s" %
                                (name, key, shown[key], d[key]))
            self.assertEqual((row["data-role"], row["data-link"]), (d["role"], d["link"]), name)
            text = [float(x) for x in re.findall(r"-?\d+\.\d+", row["pos"] or "")]
            self.assertTrue(len(text) == 3 and math.dist(text, d["p"]) < 0.01,
                            "%s's position cell reads %r, its frame %s" % (name, row["pos"],
                                                                           d["p"]))
        frame = {d["name"]: d for d in f["drones"]}
        for svg_id, vi in (("top-view", 1), ("side-view", 2)):
            self.assertIn(svg_id, f["views"], "no svg#" + svg_id)
            box, markers = f["views"][svg_id]["box"], f["views"][svg_id]["markers"]
            self.assertEqual(sorted(mk["name"] for mk in markers), sorted(self.names()),
                             "svg#%s circle.drone-marker" % svg_id)
            for mk in markers:
                d = frame[mk["name"]]
                cls = (mk["cls"] or "").split()
                self.assertTrue("role-" + d["role"] in cls and "link-" + d["link"] in cls,
                                "%s's marker in svg#%s: class %r, its frame %s/%s" %
                                (mk["name"], svg_id, mk["cls"], d["role"], d["link"]))
                self.assertEqual(mk["vis"], "visible", "%s's marker in svg#%s" %
                                 (mk["name"], svg_id))
                self.assertTrue(box[0] <= mk["x"] <= box[2] and box[1] <= mk["y"] <= box[3] and
                                mk["w"] > 0, "%s's marker is not in svg#%s: %s, the view %s" %
                                (mk["name"], svg_id, mk, box))
            # To scale: x across and y (z) up at one scale, fitted over x; every marker within
            # 1.5 px of where its frame's position puts it.
            pts = [(frame[mk["name"]]["p"], mk) for mk in markers]
            k = fit([(p[0], mk["x"]) for p, mk in pts])
            self.assertGreater(k, 5.0, "svg#%s draws %.1f px a metre" % (svg_id, k))
            mx = sum(p[0] for p, _ in pts) / len(pts)
            mv = sum(p[vi] for p, _ in pts) / len(pts)
            sx = sum(mk["x"] for _, mk in pts) / len(pts)
            sy = sum(mk["y"] for _, mk in pts) / len(pts)
            worst, name = max((math.hypot(mk["x"] - (sx + k * (p[0] - mx)),
                                          mk["y"] - (sy - k * (p[vi] - mv))), mk["name"])
                              for p, mk in pts)
            hil.log("%s: %d markers at %.1f px a metre, the farthest (%s) %.2f px from its "
                    "place" % (svg_id, len(markers), k, name, worst))
            self.assertLess(worst, 1.5, "svg#%s: %s's marker is %.2f px from where its frame "
                            "puts it (%s)" % (svg_id, name, worst, frame[name]["p"]))
        hil.log("the frame at t = %.2f: 50 rows and 100 markers as in the recording (%s lost)"
                % (f["t"], ", ".join(lost)))

        # (4) Nothing went wrong in the page.
        finish_view(self, b, view)
        hil.log("%.1f s in all" % (time.monotonic() - t_start))


if __name__ == "__main__":
    hil.main()
