#!/usr/bin/env python3
"""HIL: preflight before the take-off, on the mock radio.

Three drones (flight3.yaml, min_drones 2). First all pass (`flockctl preflight` exits 0,
every row GO). Then cf2's battery sags 0.5 V (3.65 V at rest, below takeoff_min_v 3.8 V):
`flockctl preflight` exits 3 and names cf2's battery. The take-off goes on without cf2:
the reply says so, a `preflight` event names it, cf2 stays on the ground detached while cf1
and cf3 hover. With a second bad drone (cf3 on a link losing 30 % of its packets each way:
acked, but after about one retransmission a packet) only one drone passes, below min_drones: the take-off is refused with code
`preflight` and nothing flies. A swarm whose firmware answers CRTP protocol 6 (before
2023.11) is refused the same way; a drone whose supervisor is locked (stabilizer.stop
written at connect, as after an e-stop) stays on the ground.
"""

import json

import hil
from hil import scaled

CONFIG = hil.config_path("flight3.yaml")


def preflight(test, d, rc, what):
    """flockctl preflight's table, logged; its exit status must be rc."""
    p = d.ctl("preflight", check=False)
    hil.log("preflight, %s:\n%s" % (what, p.stdout))
    test.assertEqual(p.returncode, rc, p.stdout + p.stderr)
    return p.stdout


def wait_verdicts(d, c, want, what):
    """Until the preflight command's go per drone is `want`."""
    d.wait_for(lambda s: [x["go"] for x in c.ok("preflight")["drones"]] == want, scaled(5.0),
               what, c)


class PreflightTest(hil.HilTestCase):
    def test_a_low_battery_stays_on_the_ground_and_too_few_refuse_the_takeoff(self):
        d = self.started(CONFIG)
        with d.client() as c:
            d.wait_for(lambda s: all(x.get("battery", {}).get("volts") for x in s["drones"]),
                       scaled(5.0), "every drone's battery", c)
            out = preflight(self, d, 0, "all good")
            self.assertIn("3 go, 0 no-go", out)
            r = c.ok("preflight")
            self.assertEqual([x["go"] for x in r["drones"]], [True, True, True])
            self.assertEqual([ch["check"] for ch in r["drones"][0]["checks"]],
                             ["link", "params", "telemetry", "position", "battery",
                              "firmware", "supervisor", "air"])

            c.ok("subscribe", events=["preflight", "detach"])
            c.ok("sim.fault", drone="cf2", fault="battery", value=0.5)
            d.wait_for(lambda s: hil.drone_by_name(s, "cf2")["battery"]["volts"] < 3.7,
                       scaled(3.0), "cf2's sagged battery", c)
            out = preflight(self, d, 3, "cf2 low")
            self.assertIn("cf2 battery: 3.65 V at rest, below 3.80 V", out)
            r = c.ok("preflight")
            self.assertEqual([x["go"] for x in r["drones"]], [True, False, True])

            t = c.ok("takeoff")
            self.assertIn("preflight keeps on the ground: cf2 (battery: 3.65 V at rest",
                          t["message"])
            ev = c.wait_event(lambda e: e.get("kind") == "preflight", scaled(2.0))
            self.assertEqual(ev["drone"], "cf2")
            s = d.wait_state("hovering", scaled(6.0), c)
            cf2 = hil.drone_by_name(s, "cf2")
            self.assertEqual(cf2["role"], "ground", json.dumps(cf2))
            self.assertFalse(cf2["attached"])
            for name in ("cf1", "cf3"):
                self.assertEqual(hil.drone_by_name(s, name)["role"], "member")

    def test_a_locked_supervisor_stays_on_the_ground(self):
        # stabilizer.stop written at connect: the firmware's supervisor goes to its
        # emergency stop and locks (supervisor.c), as after an e-stop, until a reboot.
        d = self.started(CONFIG, sets=["drones[2].firmware_params={stabilizer.stop: 1}"])
        with d.client() as c:
            wait_verdicts(d, c, [True, True, False], "cf3's supervisor locked")
            out = preflight(self, d, 3, "cf3 locked")
            self.assertIn("cf3 supervisor: the supervisor says locked", out)
            t = c.ok("takeoff")
            self.assertIn("cf3 (supervisor: the supervisor says locked", t["message"])
            s = d.wait_state("hovering", scaled(6.0), c)
            self.assertEqual(hil.drone_by_name(s, "cf3")["role"], "ground")

    def test_an_old_firmware_refuses_the_takeoff(self):
        # Every simulated drone answers CRTP protocol 6 (firmware before 2023.11): no-go.
        d = self.started(CONFIG, sets=["simulation.protocol_version=6"])
        with d.client() as c:
            wait_verdicts(d, c, [False, False, False], "every drone's old firmware")
            out = preflight(self, d, 3, "old firmware")
            self.assertIn("cf1 firmware: CRTP protocol 6, older than 7", out)
            self.assertEqual(hil.drone_by_name(c.ok("status"), "cf1")["firmware"]["protocol"], 6)
            r = c.request("takeoff")
            self.assertFalse(r["ok"], json.dumps(r))
            self.assertEqual(r["error"]["code"], "preflight")
            self.assertIn("0 drones pass preflight", r["error"]["message"])

    def test_below_min_drones_the_takeoff_is_refused(self):
        d = self.started(CONFIG)
        with d.client() as c:
            d.wait_for(lambda s: all(x.get("battery", {}).get("volts") for x in s["drones"]),
                       scaled(5.0), "every drone's battery", c)
            c.ok("sim.fault", drone="cf2", fault="battery", value=0.5)
            c.ok("sim.fault", drone="cf3", fault="loss", value=0.3)

            wait_verdicts(d, c, [True, False, False], "cf2 and cf3 no-go")
            r = c.request("takeoff")
            self.assertFalse(r["ok"], json.dumps(r))
            self.assertEqual(r["error"]["code"], "preflight")
            msg = r["error"]["message"]
            self.assertIn("1 drones pass preflight, mission.min_drones is 2", msg)
            self.assertIn("cf3 (link: ", msg)
            self.assertIn("retransmissions per acked packet", msg)
            s = c.ok("status")
            self.assertEqual(s["state"], "ready")
            self.assertEqual([x["role"] for x in s["drones"]], ["ground"] * 3)


if __name__ == "__main__":
    hil.main()
