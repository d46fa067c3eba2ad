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
written at connect, as after an e-stop) stays on the ground, and one whose signal is weaker
than preflight.min_rssi_dbm does too, until it is back.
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


def wait_rssi(d, c, name, dbm):
    """Until drone `name`'s link window holds only the new signal (the mean over a second)."""
    d.wait_for(lambda s: hil.drone_by_name(s, name).get("rssi_dbm") == dbm, scaled(3.0),
               "%s's acks at %d dBm" % (name, dbm), c)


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

            # The mock's Crazyradio 2.0 (5.4) measures every ack (inline mode 2): cf2's
            # signal at -85 dBm, below preflight.min_rssi_dbm (-80), is a no-go until it
            # comes back.
            self.assertEqual(hil.drone_by_name(c.ok("status"), "cf1")["rssi_dbm"], -40)
            c.ok("sim.fault", drone="cf2", fault="signal", value=-85)
            wait_rssi(d, c, "cf2", -85)
            wait_verdicts(d, c, [True, False, False], "cf2's weak signal")
            out = preflight(self, d, 3, "cf2 weak")
            self.assertIn("cf2 link: its acks arrive at -85 dBm, weaker than -80 dBm", out)
            c.ok("sim.fault", drone="cf2", fault="signal", value=-40)
            wait_verdicts(d, c, [True, True, False], "cf2's signal back")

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


class PreflightThreeDonglesTest(hil.HilTestCase):
    def test_each_verdict_stays_on_its_own_drone_and_a_pa_shows_no_rssi(self):
        # Six drones on three dongles, radio 1 a Crazyradio PA: link ids repeat per dongle
        # (each dongle has a link 0 and a link 1), so the faults go on second drones of
        # radios 1 and 2. The PA sets the power-detector bit but measures no RSSI.
        d = self.started(hil.config_path("flight6_three_radios.yaml"),
                         sets=["radios[1].mock_dongle=crazyradio_pa"])
        with d.client() as c:
            d.wait_for(lambda s: all(x.get("battery", {}).get("volts") for x in s["drones"]),
                       scaled(5.0), "every drone's battery", c)
            wait_verdicts(d, c, [True] * 6, "all six go")
            r = c.ok("preflight")
            link = {x["drone"]: next(ch for ch in x["checks"] if ch["check"] == "link")
                    for x in r["drones"]}
            air = {x["drone"]: next(ch for ch in x["checks"] if ch["check"] == "air")
                   for x in r["drones"]}
            for name in ("cf1", "cf2", "cf5", "cf6"):
                self.assertIn("-40 dBm", link[name]["value"], name)
            for name in ("cf3", "cf4"):
                self.assertIn("1.00 above -64 dBm", link[name]["value"], name)
                self.assertIn("Crazyradio PA", air[name]["value"], name)
            self.assertIn("Crazyradio 2.0", air["cf5"]["value"])

            c.ok("subscribe", events=["preflight"])
            c.ok("sim.fault", drone="cf4", fault="battery", value=0.5)
            c.ok("sim.fault", drone="cf6", fault="signal", value=-85)
            c.ok("sim.fault", drone="cf3", fault="signal", value=-85)  # the PA cannot tell
            wait_rssi(d, c, "cf6", -85)
            wait_verdicts(d, c, [True, True, True, False, True, False], "cf4 and cf6 no-go")
            out = preflight(self, d, 3, "cf4 low, cf6 weak, cf3 weak on the PA")
            self.assertIn("cf4 battery: 3.65 V at rest, below 3.80 V", out)
            self.assertIn("cf6 link: its acks arrive at -85 dBm, weaker than -80 dBm", out)
            self.assertNotIn("cf3 link:", out)
            r = c.ok("preflight")
            cf3 = next(x for x in r["drones"] if x["drone"] == "cf3")
            self.assertIn("0.00 above -64 dBm",
                          next(ch for ch in cf3["checks"] if ch["check"] == "link")["value"])

            t = c.ok("takeoff")
            self.assertIn("preflight keeps on the ground: cf4 (battery", t["message"])
            self.assertIn("cf6 (link: its acks arrive at -85 dBm", t["message"])
            seen = set()
            while len(seen) < 2:
                ev = c.wait_event(
                    lambda e: e.get("kind") == "preflight" and e.get("drone") not in seen,
                    scaled(2.0))
                self.assertIsNotNone(ev, "preflight events: only %s" % sorted(seen))
                seen.add(ev["drone"])
            self.assertEqual(seen, {"cf4", "cf6"})
            s = d.wait_state("hovering", scaled(8.0), c)
            roles = {x["name"]: x["role"] for x in s["drones"]}
            self.assertEqual(roles, {"cf1": "member", "cf2": "member", "cf3": "member",
                                     "cf4": "ground", "cf5": "member", "cf6": "ground"})


if __name__ == "__main__":
    hil.main()
