#!/usr/bin/env python3
"""HIL 1: a whole flight commanded with flockctl, watched with `flockctl --json watch`.

flockd (no script) on the mock radio in real time: ready -> takeoff -> hovering -> assemble
-> holding -> go -> flying -> holding (the trajectory's end) -> land -> landed; then SIGTERM
exits 0 at once and removes the socket. Checks the fields of `flockctl --json status` in
flight and on the ground, the per-drone reference error from `metrics`, and that the watcher
received the state events in exactly that order.
"""

import json
import os
import signal
import subprocess
import time

import hil
from hil import scaled

CONFIG = hil.config_path("flight3.yaml")
NAMES = ["cf1", "cf2", "cf3"]


class FullFlightTest(hil.HilTestCase):
    def start_watch(self, d):
        """`flockctl --json watch` in the background, known to be subscribed on return."""
        out_path = os.path.join(self.tmp, "watch.jsonl")
        out = open(out_path, "wb")
        self.addCleanup(out.close)
        err_path = os.path.join(self.tmp, "watch.stderr")
        err = open(err_path, "wb")
        self.addCleanup(err.close)
        watch = self.popen([hil.FLOCKCTL, "--socket", d.socket, "--json", "watch"],
                           stdin=subprocess.DEVNULL, stdout=out, stderr=err)
        # The watcher is subscribed once it prints an event: "alive" on a live drone changes
        # nothing but is published as a fault event.
        deadline = time.monotonic() + scaled(5.0)
        while True:
            d.ctl("sim", "fault", "cf1", "alive")
            time.sleep(0.05)
            if any(e.get("kind") == "fault" for e in self.events(out_path)):
                return watch, out_path
            if watch.poll() is not None:
                with open(err_path, "rb") as f:
                    self.fail("flockctl watch exited %s: %s" % (watch.returncode,
                                                                f.read().decode()))
            if time.monotonic() > deadline:
                self.fail("flockctl watch printed no event within %.1f s" % scaled(5.0))

    @staticmethod
    def events(path):
        out = []
        with open(path, "rb") as f:
            for line in f.read().decode(errors="replace").splitlines():
                if line.strip():
                    out.append(json.loads(line))
        return out

    def check_status_fields(self, s, state):
        self.assertEqual(s["state"], state)
        self.assertIsInstance(s["t"], (int, float))
        self.assertEqual(sorted(s["stream"]["lateness_ms"]), ["max", "p50", "p99"])
        self.assertEqual(s["stream"]["rate_hz"], 100)
        self.assertGreater(s["stream"]["ticks"], 0)
        self.assertEqual(len(s["vc"]["position"]), 3)
        self.assertEqual([d["name"] for d in s["drones"]], NAMES)
        for d in s["drones"]:
            for key in ("name", "link", "attached", "role", "reference", "position",
                        "ack_rate", "latency_ms", "radio"):
                self.assertIn(key, d, "status drone without %r: %s" % (key, json.dumps(d)))
            self.assertTrue(hil.link_is(d, "ok"), json.dumps(d))
            self.assertEqual(len(d["reference"]), 3)
            self.assertEqual(len(d["position"]), 3)
            self.assertGreater(d["ack_rate"], 0.9, json.dumps(d))
            self.assertEqual(d["radio"], 0)
        self.assertEqual(len(s["radios"]), 1)
        self.assertEqual(s["radios"][0]["id"], 0)
        self.assertEqual(s["radios"][0]["state"], "running")
        # The air asked of it (3 drones x (100 setpoints + 1 echo) x 0.7 ms on the mock's
        # Crazyradio 2.0) and what it spent over the last second (it polls when idle).
        air = s["radios"][0]["air"]
        self.assertEqual(air["kind"], "Crazyradio 2.0 (inline)", json.dumps(air))
        self.assertAlmostEqual(air["demand"], 3 * 101 * 0.7e-3, places=4)
        if state != "ready":  # sampled once a second: none yet right after start-up
            self.assertIsNotNone(air["used"], json.dumps(air))
        if air["used"] is not None:
            self.assertGreater(air["used"], 0.0, json.dumps(air))
            self.assertLess(air["used"], 1.0, json.dumps(air))
        if state == "flying":
            # Streaming: at least the model's demand, which leaves out what the exchanges
            # wait on the host in real time (0.24 measured against 0.21 on an idle machine).
            self.assertGreater(air["used"], 0.9 * air["demand"], json.dumps(air))
            self.assertLess(air["used"], 2.0 * air["demand"], json.dumps(air))

    def test_full_flight_via_flockctl(self):
        d = self.started(CONFIG)
        watch, watch_path = self.start_watch(d)

        # Positions come with the first telemetry, shortly after ready.
        d.wait_for(lambda st: all(x["position"] for x in st["drones"]), scaled(3.0),
                   "telemetry positions")
        ground = d.ctl_json("status")
        self.check_status_fields(ground, "ready")
        for dr in ground["drones"]:
            self.assertFalse(dr["attached"])
            self.assertEqual(dr["role"], "ground")
        human = d.ctl("status").stdout
        self.assertRegex(human, r"(?m)^state:\s+ready")
        self.assertIn("cf2", human)

        # An error reply: exit 1, the code on stderr; with --json the whole reply on stdout.
        p = d.ctl("go", check=False)
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertIn("flockctl: invalid_state: ", p.stderr)
        p = d.ctl("--json", "land", "nobody", check=False)
        self.assertEqual(p.returncode, 1, p.stderr)
        reply = json.loads(p.stdout)
        self.assertEqual((reply["type"], reply["ok"], reply["error"]["code"]),
                         ("reply", False, "not_found"))
        p = d.ctl("sim", "fault", "cf1", "explode", check=False)
        self.assertEqual(p.returncode, 64, "a bad FAULT is a usage error: " + p.stderr)

        r = d.ctl_json("takeoff")
        self.assertEqual(r["state"], "taking_off")
        d.wait_state("hovering", scaled(6.0))
        r = d.ctl_json("assemble")
        self.assertEqual(r["state"], "assembling")
        d.wait_state("holding", scaled(8.0))
        r = d.ctl_json("go")
        self.assertEqual(r["state"], "flying")
        d.wait_state("flying", scaled(2.0))

        time.sleep(2.0)  # into the line, at cruise speed
        s = d.ctl_json("status")
        self.check_status_fields(s, "flying")
        self.assertEqual(s["formation"]["slots"], 3)
        self.assertGreater(s["vc"]["velocity"][0], 0.2, "the VC should move along +x")
        for dr in s["drones"]:
            self.assertTrue(dr["attached"], json.dumps(dr))
            self.assertEqual(dr["role"], "member")
            err = sum((a - b) ** 2 for a, b in zip(dr["position"], dr["reference"])) ** 0.5
            self.assertLess(err, 0.15, "%s is %.3f m off its reference" % (dr["name"], err))

        d.wait_for(lambda st: st["state"] == "holding", scaled(12.0), "the trajectory's end")
        r = d.ctl_json("land")
        self.assertEqual(r["state"], "landing")
        landed = d.wait_state("landed", scaled(8.0))
        self.check_status_fields(landed, "landed")
        for dr in landed["drones"]:
            self.assertIn(dr["role"], ("ground", "stopping"))
            self.assertLess(dr["position"][2], 0.1, "%s not on the ground" % dr["name"])

        m = d.ctl_json("metrics")
        self.assertEqual([x["name"] for x in m["drones"]], NAMES)
        for x in m["drones"]:
            e = x["reference_error"]
            self.assertIsNotNone(e, "no reference error for %s: %s" % (x["name"], json.dumps(m)))
            self.assertGreater(e["n"], 100)
            self.assertLess(e["mean"], 0.1, "%s: reference error %.3f m" % (x["name"], e["mean"]))
        self.assertGreaterEqual(m["min_separation"]["distance"], 0.5)

        # The watcher saw every state change of the flight, in order.
        watch.send_signal(signal.SIGINT)
        self.assertEqual(watch.wait(timeout=scaled(5.0)), 0, "flockctl watch after SIGINT")
        states = [e for e in self.events(watch_path) if e.get("kind") == "state"]
        self.assertEqual([e["to"] for e in states],
                         ["taking_off", "hovering", "assembling", "holding", "flying",
                          "holding", "landing", "landed"],
                         json.dumps(states, indent=1))
        for a, b in zip(states, states[1:]):
            self.assertEqual(b["from"], a["to"])
            self.assertLessEqual(a["t"], b["t"])
        for e in self.events(watch_path):
            self.assertEqual(e["type"], "event")

        t = time.monotonic()
        d.signal(signal.SIGTERM)
        self.assertExit(d, 0, scaled(3.0), "SIGTERM on the ground")
        log_exit = time.monotonic() - t
        hil.log("exit %.2f s after SIGTERM" % log_exit)
        self.assertFalse(os.path.exists(d.socket), "the socket file is left behind")


if __name__ == "__main__":
    hil.main()
