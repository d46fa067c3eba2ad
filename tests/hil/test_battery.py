#!/usr/bin/env python3
"""HIL: the battery watch, in flight and on the ground.

BatterySagTest: paper-12 (twelve drones, two dongles), flown by its script with
min_drones 10. Five seconds into the trajectory drone8 (dongle 1, not first in the list)
has its battery sag 0.8 V (3.9 V under load to 3.1 V, below critical 3.2 V), and a second
later drone3 (dongle 0) 0.55 V (to 3.35 V: below warning only). drone8 alone is landed
where it is, the eleven others reshape within 2.5 s of the sag and fly on to the
trajectory's end; drone3 only gets a warning. No two drones, drone8 on its way down and on
the floor included, come within d_min, on the recorded truth.

BatteryStatusTest: on the ground the status carries each drone's battery (4.15 V at rest,
pm.state 0); a sag makes the level a warning, with its event, and lands nobody; a sag out
of range is refused with an error reply and the daemon goes on.
"""

import csv
import json
import os

import hil
from hil import scaled

PAPER_12 = os.path.join(hil.HERE, "..", "..", "config", "examples", "paper-12.yaml")
FLIGHT3 = hil.config_path("flight3.yaml")


class BatterySagTest(hil.HilTestCase):
    def test_a_critical_battery_on_the_second_dongle_lands_that_drone_alone(self):
        recording = self.tmp + "/recording.csv"
        script = ("mission.script=[takeoff, assemble, go, "
                  "{do: fault, after_s: 5, drone: drone8, fault: battery, value: 0.8}, "
                  "{do: fault, after_s: 1, drone: drone3, fault: battery, value: 0.55}, land]")
        d = self.daemon(PAPER_12, sets=[script, "mission.min_drones=10",
                                        "recording.path=" + recording],
                        args=["--exit-when-done"], report=True)
        self.assertExit(d, 0, scaled(60.0), "the battery flight")
        r = d.report()
        self.assertTrue(r["completed"], r["final_state"])
        self.assertEqual(r["final_state"], "landed")
        events = r["events"]

        battery = [(e["drone"], e["to"]) for e in events if e["kind"] == "battery"]
        self.assertEqual(battery, [("drone8", "critical"), ("drone3", "warning")])
        critical = [e for e in events if e["kind"] == "battery" and e["to"] == "critical"][0]
        self.assertLess(critical["volts"], 3.2)
        sag_t = [e["t"] for e in events if e["kind"] == "fault" and e["drone"] == "drone8"][0]
        # Held 1 s below 3.2 V, sampled every 0.5 s: found 1.0 to 1.5 s after the sag.
        self.assertGreaterEqual(critical["t"] - sag_t, 1.0)
        self.assertLessEqual(critical["t"] - sag_t, 1.6)
        self.assertEqual([e["drone"] for e in events if e["kind"] == "battery_critical"],
                         ["drone8"])
        self.assertEqual([e["drone"] for e in events if e["kind"] == "detach"], ["drone8"])
        self.assertEqual([e for e in events if e["kind"] == "link" and e["to"] == "lost"], [])
        # The trajectory was flown to its end by the eleven: the landing came after it.
        done = [e["t"] for e in events if e["kind"] == "trajectory_done"]
        landing = [e["t"] for e in events if e["kind"] == "state" and e["to"] == "landing"]
        self.assertEqual(len(done), 1, json.dumps(events[-20:]))
        self.assertGreaterEqual(landing[0], done[0])

        (rs,) = r["reshapes"]
        self.assertEqual(rs["drone"], "drone8")
        hil.log("battery: drone8 critical %.2f s after its sag, members within 0.10 m %s s "
                "after it" % (critical["t"] - sag_t, rs["settled_0_10_s"]))
        self.assertIsNotNone(rs["settled_0_10_s"], json.dumps(rs))
        self.assertLessEqual(rs["settled_0_10_s"], 2.5, json.dumps(rs))

        landed = [e["drone"] for e in events if e["kind"] == "landed"]
        self.assertEqual(sorted(landed), sorted("drone%d" % k for k in range(12)))

        sep, t, pair = hil.min_separation(recording)
        hil.log("battery: closest pair %s %.3f m at t = %s" % (pair, sep, t))
        self.assertGreaterEqual(sep, r["d_min"], "%s at t = %s" % (pair, t))

        # The recording's vbat column: drone8's voltage before and after its sag.
        with open(recording, newline="") as f:
            rows = [row for row in csv.DictReader(f) if row["who"] == "drone8" and row["vbat"]]
        before = [float(row["vbat"]) for row in rows if float(row["t"]) < sag_t]
        after = [float(row["vbat"]) for row in rows if float(row["t"]) > sag_t + 1.0]
        self.assertTrue(before and after, "drone8 has no vbat in the recording")
        self.assertGreater(min(before), 3.4)  # above the warning level until the sag
        self.assertLess(min(after), 3.2)  # below critical after it


class BatteryStatusTest(hil.HilTestCase):
    def test_status_and_a_warning_on_the_ground(self):
        d = self.started(FLIGHT3)
        with d.client() as c:
            def measured(s):
                return all(x.get("battery", {}).get("volts") for x in s["drones"])

            s = d.wait_for(measured, scaled(5.0), "every drone's battery", c)
            for x in s["drones"]:
                b = x["battery"]
                self.assertAlmostEqual(b["volts"], 4.15, delta=0.01, msg=json.dumps(x))
                self.assertEqual(b["level"], "ok")
                self.assertEqual(b["pm_state"], 0)
                self.assertEqual(b["log"], "running")

            bad = c.request("sim.fault", drone="cf2", fault="battery", value=5.0)
            self.assertFalse(bad["ok"], json.dumps(bad))
            self.assertIn("[0, 4]", bad["error"]["message"])

            c.ok("subscribe", events=["battery", "detach", "land"])
            c.ok("sim.fault", drone="cf2", fault="battery", value=0.9)  # 3.25 V at rest
            ev = c.wait_event(lambda e: e.get("kind") == "battery", scaled(5.0))
            self.assertEqual((ev["drone"], ev["to"]), ("cf2", "warning"))
            s = c.ok("status")
            self.assertEqual(hil.drone_by_name(s, "cf2")["battery"]["level"], "warning")
            self.assertEqual(hil.drone_by_name(s, "cf1")["battery"]["level"], "ok")
            self.assertEqual(s["state"], "ready")
            self.assertEqual(hil.drone_by_name(s, "cf2")["role"], hil.drone_by_name(s, "cf1")["role"])
            self.assertEqual([e for e in c.events if e.get("kind") in ("detach", "land")], [])


if __name__ == "__main__":
    hil.main()
