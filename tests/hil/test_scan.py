#!/usr/bin/env python3
"""HIL: finding the drones, on three mock dongles in real time (flight6_three_radios.yaml).

cf4 (dongle 1, not first in the list) was flashed with channel 60: its simulated drone
listens on radio://1/60/2M/E7E7E7E704 while its URI says 85. A Crazyflie fresh from the
box (factory address E7E7E7E7E7) sits in the room on channel 33 at 1M.

ScanTest: `flockctl scan` exits 3 and says cf4 answers on channel 60 and nowhere where its
URI says, the five others are found where configured, the stranger is listed with its
channel and rate, every dongle is listed, and 250K and channels above 100 are said not
scanned (mock dongles are Crazyradio 2.0s). The links of the five found drones stay up
through the scan. The take-off then goes on without cf4 (absent: it never answered;
min_drones 2). A scan with
drones in the air is refused with an error reply, and the daemon goes on.

FlockdScanTest: `flockd --scan` without a daemon says the same (as JSON); with every
drone where its URI says it exits 0 (the table); with radio 1 a Crazyradio PA it finds a
drone on an odd channel at 2M (the PA steps by two) and a stranger at 250K on channel 110,
which only the PA reaches.
"""

import json
import subprocess

import hil
from hil import scaled

CONFIG = hil.config_path("flight6_three_radios.yaml")
MISPLACED = ['simulation.listen_at={cf4: "radio://1/60/2M/E7E7E7E704"}',
             'simulation.unconfigured=["radio://2/33/1M/E7E7E7E7E7"]',
             # cf4 never answers where its URI says: give up on it after 1 s, not 3
             "mission.connect_timeout_s=1"]
NAMES = ["cf1", "cf2", "cf3", "cf4", "cf5", "cf6"]


def check_result(test, r):
    """The scan's JSON for the misplaced cf4 and the stranger."""
    verdicts = {d["drone"]: d["verdict"] for d in r["drones"]}
    test.assertEqual(verdicts, {n: ("elsewhere" if n == "cf4" else "found") for n in NAMES},
                     json.dumps(r["drones"]))
    cf4 = [d for d in r["drones"] if d["drone"] == "cf4"][0]
    test.assertEqual(cf4["uri"], "radio://1/85/2M/E7E7E7E704")
    test.assertEqual([e["uri"] for e in cf4["elsewhere"]], ["radio://1/60/2M/E7E7E7E704"])
    test.assertEqual([(u["channel"], u["rate"], u["address"]) for u in r["unconfigured"]],
                     [(33, "1M", "E7E7E7E7E7")])
    test.assertEqual([d["radio"] for d in r["dongles"]], [0, 1, 2])
    for d in r["dongles"]:
        test.assertEqual((d["state"], d["kind"], d["inline"]), ("running", "crazyradio2", True))
        test.assertGreater(d["swept_s"], 0.0)
    test.assertEqual(len(r["not_scanned"]), 2, r["not_scanned"])
    test.assertEqual(r["errors"], [])
    test.assertEqual(r["summary"]["found"], 5)
    test.assertFalse(r["summary"]["all_found"])


class ScanTest(hil.HilTestCase):
    def test_a_drone_on_the_wrong_channel_of_the_second_dongle_is_found_there(self):
        # Scanned once start-up is over: cf4 is absent (it never answered), the others'
        # links are up and must stay up.
        d = self.started(CONFIG, sets=MISPLACED)
        with d.client() as c:
            self.assertEqual(hil.drone_by_name(c.ok("status"), "cf4")["role"], "absent")
            c.ok("subscribe", events=["link"])
            p = d.ctl("scan", check=False, timeout=scaled(30.0))
            hil.log("flockctl scan:\n" + p.stdout)
            self.assertEqual(p.returncode, 3, p.stdout + p.stderr)
            self.assertRegex(p.stdout, r"cf4 +radio://1/85/2M/E7E7E7E704 +elsewhere +no answer "
                                       r"at 85/2M, but its address answers at "
                                       r"radio://1/60/2M/E7E7E7E704")
            self.assertRegex(p.stdout, r"radio://\d/33/1M/E7E7E7E7E7")  # whichever dongle heard it
            self.assertIn("5 found, 1 elsewhere, 0 silent, 0 not scanned; 1 unconfigured", p.stdout)
            r = c.ok("scan_result")
            check_result(self, r)
            # The found drones' links stayed up while the dongles swept.
            c.wait_event(lambda e: False, 0.3)  # collects what came meanwhile
            lost = [e["drone"] for e in c.events if e.get("kind") == "link" and
                    e.get("to") == "lost" and e.get("drone") != "cf4"]
            self.assertEqual(lost, [])

            t = c.ok("takeoff")
            hil.log("takeoff: " + t["message"])
            s = d.wait_state("hovering", scaled(8.0), c)
            self.assertEqual(hil.drone_by_name(s, "cf4")["role"], "absent")  # never answered
            for name in ("cf1", "cf2", "cf3", "cf5", "cf6"):
                self.assertEqual(hil.drone_by_name(s, name)["role"], "member")
            refused = d.ctl("scan", check=False)
            self.assertNotEqual(refused.returncode, 0)
            self.assertIn("drones are in the air", refused.stderr)
            self.assertEqual(c.ok("status")["state"], "hovering")


class FlockdScanTest(hil.HilTestCase):
    def run_scan(self, sets, json_output):
        argv = [hil.FLOCKD, "--scan", "-c", CONFIG, "-q"]
        for s in sets:
            argv += ["--set", s]
        if json_output:
            argv.append("--json")
        return subprocess.run(argv, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                              timeout=scaled(60.0))

    def test_without_a_daemon(self):
        p = self.run_scan(MISPLACED, True)
        self.assertEqual(p.returncode, 3, p.stderr)
        check_result(self, json.loads(p.stdout))
        p = self.run_scan([], False)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assertIn("6 found, 0 elsewhere, 0 silent, 0 not scanned; 0 unconfigured", p.stdout)

    def test_with_a_crazyradio_pa(self):
        # Radio 1 a PA: its 2M scan steps by two channels (main.c), so cf4 on the odd
        # channel 61 needs the driver's second pass; the PA alone sends 250K and reaches
        # channels above 100, so a stranger at 110/250K is found and nothing is left
        # unscanned.
        p = self.run_scan(["radios[1].mock_dongle=crazyradio_pa",
                           'simulation.listen_at={cf4: "radio://1/61/2M/E7E7E7E704"}',
                           'simulation.unconfigured=["radio://1/110/250K/E7E7E7E7E7"]',
                           "mission.connect_timeout_s=1"], True)
        self.assertEqual(p.returncode, 3, p.stderr)
        r = json.loads(p.stdout)
        cf4 = [d for d in r["drones"] if d["drone"] == "cf4"][0]
        self.assertEqual(cf4["verdict"], "elsewhere")
        self.assertEqual([e["uri"] for e in cf4["elsewhere"]], ["radio://1/61/2M/E7E7E7E704"])
        self.assertEqual([(u["channel"], u["rate"]) for u in r["unconfigured"]], [(110, "250K")])
        self.assertEqual(r["not_scanned"], [])
        self.assertEqual([(d["kind"], d["inline"]) for d in r["dongles"]],
                         [("crazyradio2", True), ("crazyradio_pa", False), ("crazyradio2", True)])
        self.assertEqual(r["summary"]["found"], 5)


if __name__ == "__main__":
    hil.main()
