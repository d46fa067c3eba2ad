#!/usr/bin/env python3
"""HIL 11: the arena. The real flockd on the mock radio, its plan and its flight checked
against the room it flies in.

ArenaTooSmallTest: the demo's loop in a room too small for it (configs/arena_small.yaml):
`--check-config` and `--dry-run` exit 1 and name the first reference outside (drone, phase,
time, point, wall); flown (`--exit-when-done`), the assembly is refused with the same
reason, what flies lands, and flockd exits non-zero: the script did not finish.

ArenaPillarTest: a reshape that must bend around a pillar (configs/arena_pillar.yaml):
flown to the end, exit 0; the reshape is not the direct blend (that would cross the
pillar's margin) but one stretched in time; recomputed from the recording, every pair is
at least d_min apart and no reference comes within the pillar's radius plus the margin, no
measured position within its radius plus half the margin (the part the tracking may use:
a drone deeper than that would be landed as having left the arena).
"""

import csv
import json
import math
import os
import subprocess

import hil
from hil import scaled

SMALL = hil.config_path("arena_small.yaml")
PILLAR = hil.config_path("arena_pillar.yaml")

# configs/arena_pillar.yaml
PILLAR_AT, PILLAR_RADIUS, MARGIN, D_MIN = (4.0, 0.45), 0.05, 0.3, 0.5
# The recording keeps 4 decimals.
RECORDING_ROUNDING = 1e-3


def run_flockd(test, argv, timeout):
    try:
        return subprocess.run([hil.FLOCKD] + argv, stdin=subprocess.DEVNULL, capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        test.fail("flockd %s still running after %.1f s\n%s" % (" ".join(argv), timeout, e.stderr))


class ArenaTooSmallTest(hil.HilTestCase):
    # The loop's east side runs along x = 6 - 0.3 less the triangle's reach: the first
    # reference past x = 5.7 is cf2's, in the flight along the trajectory.
    REASON = "past the wall x = 6 (margin 0.3 m)"

    def test_check_config_and_dry_run_name_the_first_reference_outside(self):
        p = run_flockd(self, ["--config", SMALL, "--check-config"], scaled(20.0))
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertIn("the arena: [-2, -2, 0] to [6, 7.5, 3], margin 0.3 m", p.stdout)
        self.assertRegex(p.stderr, r"flockd: the plan leaves the arena: cf\d in fly at t = "
                         r"[0-9.]+ s at \([-0-9., ]+\): [0-9.]+ m " + r"past the wall x = 6")
        p = run_flockd(self, ["--config", SMALL, "--dry-run"], scaled(20.0))
        self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
        self.assertIn("feasible: no: leaves the arena: ", p.stdout)
        self.assertIn(self.REASON, p.stdout)

    def test_flown_the_assembly_is_refused_with_the_reason(self):
        d = self.daemon(SMALL, args=["--exit-when-done"], report=True)
        code = self.assertExit(d, range(1, 256), scaled(30.0), "a refused assembly")
        r = d.report()
        # (the report's `completed` means landed without an emergency stop; the exit status
        # says that the script did not finish)
        self.assertEqual(r["final_state"], "landed")
        refused = [e for e in r["events"] if e["kind"] == "arena_refused"]
        self.assertEqual(len(refused), 1, json.dumps(r["events"][-10:]))
        self.assertIn(self.REASON, refused[0]["detail"])
        self.assertIn("outside_arena", d.stderr())
        states = [e["to"] for e in r["events"] if e["kind"] == "state"]
        self.assertNotIn("flying", states)
        hil.log("arena too small: exit %d, refused: %s" % (code, refused[0]["detail"]))


class ArenaPillarTest(hil.HilTestCase):
    def test_a_reshape_bends_around_the_pillar(self):
        rec = os.path.join(self.tmp, "flight.csv")
        d = self.daemon(PILLAR, args=["--exit-when-done"], report=True,
                        sets=["recording.path=" + rec])
        self.assertExit(d, 0, scaled(60.0), "the pillar flight")
        r = d.report()
        self.assertTrue(r["completed"], json.dumps(r["final_state"]))
        started = [e for e in r["events"] if e["kind"] == "reshape_started" and
                   e["detail"].startswith("formation")]
        self.assertEqual(len(started), 1, json.dumps(r["events"]))
        # Not the direct blend: that one crosses the pillar's margin.
        self.assertIn("lengthened", started[0]["detail"])
        self.assertFalse([e for e in r["events"] if e["kind"] in ("arena_refused", "left_arena")])

        ticks = {}
        with open(rec, newline="") as f:
            for row in csv.DictReader(f):
                if row["who"] == "vc":
                    continue
                ticks.setdefault(row["t"], []).append(row)
        closest_ref = closest_pos = math.inf
        closest_pair = math.inf
        airborne_ticks = 0
        for rows in ticks.values():
            flying = []
            for row in rows:
                ref = tuple(float(row[k]) for k in ("x", "y", "z"))
                if not row["px"]:
                    continue
                pos = tuple(float(row[k]) for k in ("px", "py", "pz"))
                if pos[2] < 0.05:
                    continue  # on the floor
                flying.append(pos)
                for p, which in ((ref, "ref"), (pos, "pos")):
                    gap = math.hypot(p[0] - PILLAR_AT[0], p[1] - PILLAR_AT[1]) - PILLAR_RADIUS
                    if which == "ref":
                        closest_ref = min(closest_ref, gap)
                    else:
                        closest_pos = min(closest_pos, gap)
            airborne_ticks += bool(flying)
            for i in range(len(flying)):
                for j in range(i + 1, len(flying)):
                    closest_pair = min(closest_pair, math.dist(flying[i], flying[j]))
        self.assertGreater(airborne_ticks, 1000)
        hil.log("pillar: closest reference %.3f m, position %.3f m beyond its radius; closest "
                "pair %.3f m" % (closest_ref, closest_pos, closest_pair))
        self.assertGreaterEqual(closest_pair, D_MIN)
        self.assertGreaterEqual(closest_ref, MARGIN - RECORDING_ROUNDING)
        self.assertGreaterEqual(closest_pos, MARGIN / 2)


if __name__ == "__main__":
    hil.main()
