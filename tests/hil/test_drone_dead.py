#!/usr/bin/env python3
"""HIL 2: a drone goes dead in mid-flight; the others reshape, fly on and land.

During `flying`, `flockctl sim fault cf2 dead`: within 1.0 s (health.lost_after_s is 0.3 s)
the status shows cf2's link lost and cf2 out of the formation, which has 2 slots; cf1 and
cf3 stay members, finish the trajectory and land. The --report has one reshape record for
cf2 with completed_t - fault_t <= 2.0 s, and the minimum separation of the formation's
members over the whole flight is at least d_min.
"""

import json
import signal
import time

import hil
from hil import scaled

CONFIG = hil.config_path("flight3.yaml")


class DroneDeadTest(hil.HilTestCase):
    def test_dead_drone_mid_flight(self):
        d = self.started(CONFIG, report=True)
        self.fly_to(d, "flying")
        time.sleep(1.5)

        with d.client() as c:
            before = c.ok("status")
            self.assertEqual(before["formation"]["slots"], 3)
            t_fault_wall = time.monotonic()
            d.ctl("sim", "fault", "cf2", "dead")

            def cf2_gone(s):
                cf2 = hil.drone_by_name(s, "cf2")
                return (hil.link_is(cf2, "lost") and not cf2["attached"] and
                        s["formation"]["slots"] == 2)

            s = d.wait_for(cf2_gone, scaled(3.0), "cf2 lost and detached", c, period=0.01)
            took = time.monotonic() - t_fault_wall
            hil.log("cf2 lost and detached %.3f s after the fault" % took)
            self.assertLessEqual(took, scaled(1.0),
                                 "cf2 detached %.3f s after the fault%s" % (took, d.tail()))
            self.assertEqual(s["state"], "flying")
            self.assertEqual(hil.drone_by_name(s, "cf2")["role"], "lost")
            for name in ("cf1", "cf3"):
                dr = hil.drone_by_name(s, name)
                self.assertTrue(dr["attached"], json.dumps(dr))
                self.assertEqual(dr["role"], "member")
                self.assertTrue(hil.link_is(dr, "ok"), json.dumps(dr))

            # The survivors keep flying to the trajectory's end, then land.
            d.wait_state("holding", scaled(12.0), c)
            s = c.ok("status")
            self.assertEqual(s["formation"]["slots"], 2)
            c.ok("land")
            d.wait_state("landed", scaled(8.0), c)

        d.signal(signal.SIGTERM)
        self.assertExit(d, 0, scaled(3.0), "SIGTERM on the ground")
        r = d.report()
        self.assertTrue(r["completed"], "report: flight not completed")
        self.assertEqual(r["final_state"], "landed")
        self.assertEqual(len(r["reshapes"]), 1, json.dumps(r["reshapes"]))
        rs = r["reshapes"][0]
        self.assertEqual(rs["drone"], "cf2")
        self.assertIsNotNone(rs["fault_t"], json.dumps(rs))
        self.assertIsNotNone(rs["completed_t"], json.dumps(rs))
        self.assertLessEqual(rs["detected_t"] - rs["fault_t"], scaled(1.0), json.dumps(rs))
        self.assertLessEqual(rs["completed_t"] - rs["fault_t"], scaled(2.0), json.dumps(rs))
        ms = r["metrics"]["min_separation"]
        self.assertGreaterEqual(ms["distance"], r["d_min"], json.dumps(ms))
        kinds = [(e["kind"], e.get("drone")) for e in r["events"]]
        for k in (("fault", "cf2"), ("link", "cf2"), ("detach", "cf2")):
            self.assertIn(k, kinds)


if __name__ == "__main__":
    hil.main()
