#!/usr/bin/env python3
"""HIL 4: signals.

SigtermWhileFlyingTest: SIGTERM during `flying` lands every drone and only then exits 0; the
socket keeps answering while they land, and the report's events show the state going to
landing, then landed, after the signal.

PromptExitTest: SIGINT twice while airborne exits at once (non-zero allowed: the drones are
left to their firmware); SIGTERM on the ground exits 0 at once (and flockctl then exits 2:
no daemon). A second flockd on a live socket exits 69; a stale socket file is replaced.
"""

import json
import os
import signal
import time

import hil
from hil import scaled

CONFIG = hil.config_path("flight3.yaml")


class SigtermWhileFlyingTest(hil.HilTestCase):
    def test_sigterm_lands_then_exits_0(self):
        d = self.started(CONFIG, report=True)
        self.fly_to(d, "flying")
        time.sleep(1.0)
        with d.client() as c:
            t_signal = c.ok("status")["t"]
            d.signal(signal.SIGTERM)
            t_wall = time.monotonic()
            # Still there, landing.
            s = d.wait_state("landing", scaled(1.0), c)
            self.assertTrue(d.running())
            hil.log("landing at t = %.2f s (SIGTERM at %.2f s)" % (s["t"], t_signal))
        code = self.assertExit(d, 0, scaled(15.0), "SIGTERM in flight")
        took = time.monotonic() - t_wall
        hil.log("exit %d %.2f s after SIGTERM" % (code, took))
        # Braking and a 0.5 m descent take well over a second: it did not just quit.
        self.assertGreater(took, 1.0)
        self.assertFalse(os.path.exists(d.socket), "the socket file is left behind")
        r = d.report()
        self.assertEqual(r["final_state"], "landed")
        self.assertTrue(r["completed"])
        after = [e for e in r["events"] if e["kind"] == "state" and e["t"] >= t_signal]
        self.assertEqual([e["to"] for e in after], ["landing", "landed"],
                         json.dumps(after, indent=1))
        self.assertEqual(after[0]["from"], "flying")
        landed = [e["drone"] for e in r["events"] if e["kind"] == "landed"]
        self.assertEqual(sorted(landed), ["cf1", "cf2", "cf3"])
        self.assertIn("SIGTERM", d.stderr())


class PromptExitTest(hil.HilTestCase):
    def test_sigint_twice_exits_now(self):
        d = self.started(CONFIG)
        d.ctl("takeoff")
        d.wait_state("taking_off", scaled(2.0))
        d.signal(signal.SIGINT)
        d.wait_state("landing", scaled(1.0))
        d.signal(signal.SIGINT)
        t = time.monotonic()
        code = self.assertExit(d, range(0, 256), scaled(2.0), "a second SIGINT")
        hil.log("exit %d %.3f s after the second SIGINT" % (code, time.monotonic() - t))
        self.assertIn("second SIGINT", d.stderr())

    def test_sigterm_on_the_ground_exits_0(self):
        d = self.started(CONFIG)
        d.signal(signal.SIGTERM)
        t = time.monotonic()
        self.assertExit(d, 0, scaled(2.0), "SIGTERM on the ground")
        hil.log("exit %.3f s after SIGTERM" % (time.monotonic() - t))
        self.assertFalse(os.path.exists(d.socket))
        # No daemon: flockctl says so and exits 2, at once.
        p = d.ctl("status", check=False, timeout=scaled(5.0))
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("cannot connect", p.stderr)


    def test_socket_in_use_and_stale_socket(self):
        first = self.started(CONFIG)
        # A second flockd on the same socket refuses to start (69) and leaves the first alone.
        second = self.daemon(CONFIG, name="second", socket_path=first.socket)
        self.assertExit(second, hil.EX_UNAVAILABLE, scaled(10.0), "starting on a live socket")
        self.assertIn("socket in use", second.stderr())
        self.assertEqual(first.status()["state"], "ready")
        # A socket file left by a daemon that died is replaced by the next one.
        first.signal(signal.SIGKILL)
        first.wait(scaled(5.0))
        self.assertTrue(os.path.exists(first.socket), "SIGKILL should leave the socket file")
        third = self.daemon(CONFIG, name="third", socket_path=first.socket)
        third.wait_socket()
        third.wait_state("ready", scaled(8.0))
        self.assertIn("replaced the stale socket", third.stderr())
        third.signal(signal.SIGTERM)
        self.assertExit(third, 0, scaled(3.0), "SIGTERM on the ground")


if __name__ == "__main__":
    hil.main()
