#!/usr/bin/env python3
"""HIL 7: a scripted mission, unattended, in real time.

configs/scripted.yaml (the demo's script, shortened): takeoff, assemble, go, cf2 dead 3 s
into the line, land. `flockd --exit-when-done --report FILE` flies it and exits 0; the report
says completed, one reshape (cf2), the formation kept d_min. While it flies, the control
socket answers (status shows the script's progress). A script that ends in an emergency
stop exits non-zero, and its report says not completed. Drones whose positioning puts
them away from their pads (simulation.position_bias_m: each drone's onboard positioning off
by a seeded offset of 0.5 m std per axis) are not taken off: the script stops at `takeoff`
with `misplaced`, naming them, nothing flies, and flockd exits non-zero.
"""

import json
import time

import hil
from hil import scaled

CONFIG = hil.config_path("scripted.yaml")


class ScriptedRunTest(hil.HilTestCase):
    def test_script_flies_reshapes_lands_and_exits_0(self):
        d = self.daemon(CONFIG, args=["--exit-when-done"], report=True)
        d.wait_socket()
        seen = set()
        cf2_lost_in_flight = False
        deadline = time.monotonic() + scaled(40.0)
        with d.client() as c:
            while d.running() and time.monotonic() < deadline:
                try:
                    s = c.ok("status")
                except (hil.ConnectionClosed, OSError):
                    break  # it exits: the socket goes with it
                seen.add(s["state"])
                cf2 = hil.drone_by_name(s, "cf2")
                # (the link's health is read live from the radio; the formation follows at
                # the next tick, so one status may show the link lost and cf2 still attached)
                if (s["state"] == "flying" and hil.link_is(cf2, "lost") and
                        not cf2["attached"] and s["formation"]["slots"] == 2):
                    cf2_lost_in_flight = True
                time.sleep(0.05)
        code = self.assertExit(d, 0, scaled(5.0), "the script's end")
        # (hovering and holding last one tick each: the script's next step starts at once)
        self.assertTrue({"taking_off", "flying", "landing"} <= seen,
                        "states seen: %s" % sorted(seen))
        self.assertTrue(cf2_lost_in_flight, "status never showed cf2 lost and detached in flight")
        r = d.report()
        self.assertTrue(r["completed"], json.dumps({k: r[k] for k in ("final_state",
                                                                      "reshapes")}))
        self.assertEqual(r["final_state"], "landed")
        self.assertFalse(r["simulated_clock"])
        self.assertEqual(len(r["reshapes"]), 1, json.dumps(r["reshapes"]))
        rs = r["reshapes"][0]
        self.assertEqual(rs["drone"], "cf2")
        self.assertIsNotNone(rs["fault_t"])
        self.assertIsNotNone(rs["completed_t"])
        self.assertLessEqual(rs["completed_t"] - rs["fault_t"], scaled(2.0), json.dumps(rs))
        ms = r["metrics"]["min_separation"]
        self.assertGreaterEqual(ms["distance"], r["d_min"], json.dumps(ms))
        flying = [e for e in r["events"] if e["kind"] == "state" and e["to"] == "flying"]
        self.assertEqual(len(flying), 1)
        self.assertAlmostEqual(rs["fault_t"] - flying[0]["t"], 3.0, delta=scaled(0.05))
        # The report table on stdout.
        self.assertIn("flight completed", d.stdout())
        hil.log("scripted run: exit %d, %.1f s of mission time" % (code, r["duration_s"]))

    def test_script_ending_in_estop_exits_non_zero(self):
        d = self.daemon(CONFIG, args=["--exit-when-done"], report=True,
                        sets=["mission.script=[takeoff, estop]"])
        code = self.assertExit(d, range(1, 256), scaled(20.0), "a script ending in estop")
        hil.log("estop script: exit %d" % code)
        r = d.report()
        self.assertFalse(r["completed"])
        self.assertEqual(r["final_state"], "emergency")

    def test_drones_away_from_their_pads_do_not_take_off(self):
        d = self.daemon(CONFIG, args=["--exit-when-done"], report=True,
                        sets=["simulation.position_bias_m=0.5"])
        code = self.assertExit(d, range(1, 256), scaled(20.0), "a refused take-off")
        r = d.report()
        self.assertFalse(r["completed"])
        refused = [e for e in r["events"] if e["kind"] == "takeoff_refused"]
        self.assertEqual(len(refused), 1, json.dumps(r["events"][-10:]))
        self.assertRegex(refused[0]["detail"], r"cf\d reports \(")
        self.assertIn("not taking off", refused[0]["detail"])
        self.assertIn("misplaced", d.stderr())
        states = [e["to"] for e in r["events"] if e["kind"] == "state"]
        self.assertNotIn("taking_off", states)
        hil.log("misplaced: exit %d, %s" % (code, refused[0]["detail"]))


if __name__ == "__main__":
    hil.main()
