#!/usr/bin/env python3
"""HIL 3: a dongle unplugged in mid-flight, then plugged back in.

Two mock dongles (radio 0: cf1, cf2; radio 1: cf3, cf4), min_drones 2. During `flying`,
{"cmd":"sim.fault","radio":0,"fault":"unplug"} on the raw socket: cf1 and cf2 go lost and
leave the formation, cf3 and cf4 reshape to 2 slots and fly on. `flockctl sim dongle 0
replug`: radio 0 is running again within ~3 s, cf1's and cf2's links come back, and they
land on their own (they do not rejoin: role solo/stopping/ground, never member). cf3 and
cf4 finish the trajectory, everyone lands, the daemon never exits on its own, and SIGTERM
exits 0.
"""

import json
import signal
import time

import hil
from hil import scaled

CONFIG = hil.config_path("flight4_two_radios.yaml")
ON_RADIO_0 = ("cf1", "cf2")
ON_RADIO_1 = ("cf3", "cf4")


class DongleUnplugTest(hil.HilTestCase):
    def test_unplug_and_replug_in_flight(self):
        d = self.started(CONFIG, report=True)
        self.fly_to(d, "flying")
        time.sleep(1.0)

        with d.client() as c:
            s = c.ok("status")
            self.assertEqual(s["formation"]["slots"], 4)
            self.assertEqual([dr["radio"] for dr in s["drones"]], [0, 0, 1, 1])

            r = c.request("sim.fault", radio=0, fault="unplug")
            self.assertTrue(r["ok"], json.dumps(r))
            self.assertEqual(r["result"], {"radio": 0, "fault": "unplug"})
            t_unplug = time.monotonic()

            def radio0_lost(st):
                return (all(hil.link_is(hil.drone_by_name(st, n), "lost") and
                            not hil.drone_by_name(st, n)["attached"] for n in ON_RADIO_0) and
                        st["formation"]["slots"] == 2)

            s = d.wait_for(radio0_lost, scaled(3.0), "radio 0's drones lost", c)
            hil.log("radio 0's drones lost and detached %.3f s after the unplug" %
                    (time.monotonic() - t_unplug))
            self.assertEqual(s["state"], "flying", "the others should fly on")
            self.assertNotEqual(hil.radio_by_id(s, 0)["state"], "running")
            self.assertEqual(hil.radio_by_id(s, 1)["state"], "running")
            for n in ON_RADIO_0:
                self.assertEqual(hil.drone_by_name(s, n)["role"], "lost")
            for n in ON_RADIO_1:
                dr = hil.drone_by_name(s, n)
                self.assertTrue(dr["attached"] and dr["role"] == "member", json.dumps(dr))
                self.assertTrue(hil.link_is(dr, "ok"), json.dumps(dr))

            d.ctl("sim", "dongle", "0", "replug")
            t_replug = time.monotonic()
            s = d.wait_for(lambda st: hil.radio_by_id(st, 0)["state"] == "running",
                           scaled(3.0), "radio 0 running again", c)
            hil.log("radio 0 running %.3f s after the replug" % (time.monotonic() - t_replug))

            def links_back(st):
                return all(hil.link_is(hil.drone_by_name(st, n), "ok") for n in ON_RADIO_0)

            d.wait_for(links_back, scaled(3.0), "radio 0's links back", c)
            hil.log("radio 0's links back %.3f s after the replug" % (time.monotonic() - t_replug))

            # They land on their own, outside the formation, while the others fly on.
            deadline = time.monotonic() + scaled(8.0)
            while True:
                st = c.ok("status")
                self.assertTrue(d.running(), "flockd exited" + d.tail())
                for n in ON_RADIO_0:
                    dr = hil.drone_by_name(st, n)
                    self.assertNotEqual(dr["role"], "member", "%s rejoined: %s" % (n, json.dumps(dr)))
                    self.assertFalse(dr["attached"])
                self.assertEqual(st["formation"]["slots"], 2)
                if all(hil.drone_by_name(st, n)["role"] == "ground" for n in ON_RADIO_0):
                    break
                if time.monotonic() > deadline:
                    self.fail("radio 0's drones did not land: %s%s" % (json.dumps(st), d.tail()))
                time.sleep(0.05)
            for n in ON_RADIO_0:
                self.assertLess(hil.drone_by_name(st, n)["position"][2], 0.1)
            hil.log("radio 0's drones on the ground, state %s" % st["state"])

            d.wait_state("holding", scaled(12.0), c)
            for n in ON_RADIO_1:
                self.assertEqual(hil.drone_by_name(c.ok("status"), n)["role"], "member")
            c.ok("land")
            s = d.wait_state("landed", scaled(8.0), c)
            for dr in s["drones"]:
                self.assertTrue(hil.link_is(dr, "ok"), json.dumps(dr))
                self.assertLess(dr["position"][2], 0.1, json.dumps(dr))

        self.assertTrue(d.running())
        d.signal(signal.SIGTERM)
        self.assertExit(d, 0, scaled(3.0), "SIGTERM on the ground")
        r = d.report()
        self.assertEqual(r["final_state"], "landed")
        self.assertEqual(sorted(x["drone"] for x in r["reshapes"]), list(ON_RADIO_0))
        radio_events = [(e["from"], e["to"]) for e in r["events"]
                        if e["kind"] == "radio" and e["radio"] == 0]
        self.assertIn("running", [to for _, to in radio_events[1:]], radio_events)
        # The closest approach counts every airborne drone: the replugged drones land alone,
        # their descents planned clear of the formation still flying (Mission's
        # start_clear_descent), so d_min holds for them too.
        ms = r["metrics"]["min_separation"]
        print("min separation", json.dumps(ms))
        self.assertGreaterEqual(ms["distance"], r["d_min"], json.dumps(ms))


if __name__ == "__main__":
    hil.main()
