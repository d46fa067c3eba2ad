#!/usr/bin/env python3
"""HIL: motion capture (positioning.source: external) through the mock mocap at the wire.

The real flockd receives every simulated drone's truth from the mock mocap over the plain
UDP input on loopback (100 Hz, 1 mm, 5 ms), and puts each dongle's own drones' positions on
its air as packed broadcasts; the simulated Crazyflies' Kalman filters fuse them.

MocapFlightTest: five drones on two dongles (configs/mocap.yaml); the mocap loses cf4 (radio
1, not first on it) for 1 s in flight; over the plain input, and again over NatNet (the mock
mocap a NatNet server, flockd its client). Checked on what flockd wrote and what went on the air,
recomputed here: only cf4 is detached (its tracking lost) and landed, the others reshape;
no two drones (landed ones included) came closer than d_min, from the recorded truth; each
dongle's broadcasts carry only its own drones' ids, at the mocap's rate; the mocap-to-radio
latency p99 is within 10 ms; the members fly within 20 % of the same flight on onboard
positioning.

MocapDownTest: the whole mocap goes down for 1 s in flight: every drone's tracking is lost,
each is landed where it is, the flight ends on the ground without an emergency stop.

UntrackedTakeoffTest: with the mocap down, `takeoff` is refused (code untracked) naming the
drones, and flockd exits with the script failed.

MalformedFloodTest: in real time, 10 000 malformed datagrams a second at the pose input for
3 s of flight: each is counted and dropped, the mock mocap's frames still get through, the
drones stay tracked, and no tick comes anywhere near the setpoint watchdog (functional; what
a datagram costs is benchmarked, docs/performance.md).
"""

import json
import math
import os
import socket
import struct
import threading
import time

import hil
from hil import scaled

CONFIG = hil.config_path("mocap.yaml")
NAMES = ("cf1", "cf2", "cf3", "cf4", "cf5")
RADIO_OF = {"cf1": 0, "cf2": 0, "cf3": 0, "cf4": 1, "cf5": 1}


def member_errors(report, names):
    return {d["name"]: d["reference_error"]["mean"] for d in report["metrics"]["drones"]
            if d["name"] in names and d.get("reference_error")}


def packed_ids(tx):
    """The drone ids in a packed-positions broadcast (port 6, channel 2; 7 bytes an item)."""
    b = bytes.fromhex(tx)
    if not b or b[0] >> 4 != 6 or b[0] & 3 != 2:
        return None
    items = b[1:]
    return [items[k] for k in range(0, len(items) - len(items) % 7, 7)]


class MocapFlightTest(hil.HilTestCase):
    def test_a_drone_occluded_for_a_second(self):
        self.occluded_flight([])

    def test_a_drone_occluded_for_a_second_over_natnet(self):
        # The same through NatNet: the mock mocap a NatNet 4.1 server on loopback, flockd its
        # client (connect, model definitions, unicast after its keep-alive).
        self.occluded_flight(["positioning.mocap.protocol=natnet"])

    def test_a_drone_occluded_for_a_second_over_qualisys(self):
        # The same through Qualisys RT: the mock mocap a QTM RT server on loopback (TCP
        # commands, 6D with residuals streamed over UDP), flockd its client.
        self.occluded_flight(["positioning.mocap.protocol=qualisys"])

    def test_a_drone_occluded_for_a_second_single_marker(self):
        # The same with one unlabelled marker a drone (the plain input's markers, shuffled
        # every frame): flockd keeps the identities; cf4's marker vanishes.
        self.occluded_flight(["positioning.mocap.tracking=single_marker"])

    def test_single_markers_over_natnet_and_qualisys(self):
        # Unlabelled points as the real servers send them: NatNet's labeled-marker list (model
        # 0, flagged unlabelled; the same points again in its deprecated other-markers list,
        # which must not count twice) and QTM's 3D without labels. The occlusion flight
        # only: its accuracy against onboard is the plain single-marker test's.
        for protocol in ("natnet", "qualisys"):
            with self.subTest(protocol=protocol):
                self.occluded_flight(["positioning.mocap.protocol=" + protocol,
                                      "positioning.mocap.tracking=single_marker"],
                                     compare=False, name="flockd-" + protocol)

    def test_qualisys_streaming_on_its_tcp_connection(self):
        d = self.daemon(CONFIG, sets=["positioning.mocap.protocol=qualisys",
                                      "positioning.mocap.stream=tcp",
                                      "mission.script=[takeoff, assemble, go, land]"],
                        args=["--exit-when-done"], report=True)
        self.assertExit(d, 0, scaled(60.0), "the qualisys tcp flight")
        r = d.report()
        self.assertTrue(r["completed"], r["final_state"])
        self.assertEqual([e for e in r["events"] if e["kind"] == "tracking"], [])
        m = r["mocap"]["source"]
        self.assertEqual(m["protocol"], "qualisys")
        self.assertGreater(m["datagrams"], 1500)
        self.assertEqual(m["malformed"], 0)

    def test_unicast_poses_each_on_its_own_link(self):
        # delivery: unicast: each drone's position goes on its own link, acked, as cflib's
        # send_extpos; no packed broadcast at all. Each drone's first positions are its own
        # pad's (a pose on the wrong link would fly a drone on another's position).
        capture = os.path.join(self.tmp, "capture.jsonl")
        d = self.daemon(CONFIG, sets=["positioning.mocap.delivery=unicast",
                                      "mission.script=[takeoff, assemble, go, land]"],
                        args=["--exit-when-done", "--capture", capture], report=True)
        self.assertExit(d, 0, scaled(60.0), "the unicast flight")
        r = d.report()
        self.assertTrue(r["completed"], r["final_state"])
        self.assertEqual([e for e in r["events"] if e["kind"] == "tracking"], [])
        self.assertEqual(r["mocap"]["delivery"], "unicast")
        self.assertEqual(r["mocap"]["broadcasts"], 0)
        pads = {"cf1": (1.2, 0.0), "cf2": (0.37, 1.14), "cf3": (-0.97, 0.71),
                "cf4": (-0.97, -0.71), "cf5": (0.37, -1.14)}
        sent = {n: [] for n in NAMES}
        with open(capture) as f:
            for line in f:
                c = json.loads(line)
                b = bytes.fromhex(c["tx"])
                if c.get("link") == "broadcast" and b and b[0] >> 4 == 6:
                    self.fail("a pose broadcast with delivery unicast: %s" % line)
                # Port 6, channel 0: the external position, three floats.
                if c.get("link") in sent and len(b) == 13 and b[0] >> 4 == 6 and b[0] & 3 == 0:
                    sent[c["link"]].append((c["t"], c["acked"],
                                            struct.unpack("<3f", b[1:13])))
        for name, got in sent.items():
            self.assertGreater(len(got), 0, name)
            span = got[-1][0] - got[0][0]
            acked = sum(1 for g in got if g[1])
            hil.log("unicast: %s: %d positions sent, %d acked, over %.1f s" %
                    (name, len(got), acked, span))
            self.assertGreater(acked / span, 90.0, name)  # the mocap's 100 Hz, nearly all
            x, y, z = got[0][2]
            self.assertLess(math.hypot(x - pads[name][0], y - pads[name][1]), 0.05, name)
            self.assertLess(abs(z), 0.05, name)

    def occluded_flight(self, protocol, compare=True, name="flockd"):
        capture = os.path.join(self.tmp, name + "-capture.jsonl")
        recording = os.path.join(self.tmp, name + "-recording.csv")
        d = self.daemon(CONFIG, sets=["recording.path=" + recording] + protocol,
                        args=["--exit-when-done", "--capture", capture], report=True, name=name)
        self.assertExit(d, 0, scaled(60.0), "the mocap flight")
        r = d.report()
        self.assertTrue(r["completed"], r["final_state"])
        self.assertEqual(r["positioning"], "external")

        # Only cf4 lost its tracking, was detached and landed; the others reshaped.
        lost = [e["drone"] for e in r["events"] if e["kind"] == "tracking" and e["to"] == "lost"]
        self.assertEqual(lost, ["cf4"])
        detached = [e["drone"] for e in r["events"] if e["kind"] == "detach"]
        self.assertEqual(detached, ["cf4"])
        links_lost = [e for e in r["events"] if e["kind"] == "link" and e["to"] == "lost"]
        self.assertEqual(links_lost, [])
        self.assertEqual([rs["drone"] for rs in r["reshapes"]], ["cf4"])
        landed = [e["drone"] for e in r["events"] if e["kind"] == "landed"]
        self.assertIn("cf4", landed)
        fault_t = [e["t"] for e in r["events"] if e["kind"] == "fault"][0]
        lost_t = [e["t"] for e in r["events"] if e["kind"] == "tracking"][0]
        # lost_after_ms 500: detected half a second after the occlusion began.
        self.assertAlmostEqual(lost_t - fault_t, 0.5, delta=0.02)

        # No two drones closer than d_min, every drone counted, from the truth.
        sep, t, pair = hil.min_separation(recording)
        hil.log("mocap flight: closest pair %s %.3f m at t = %s" % (pair, sep, t))
        self.assertGreaterEqual(sep, r["d_min"], "%s at t = %s" % (pair, t))

        # On the air: each dongle carries its own drones' positions only, at the mocap's rate.
        ids = {0: set(), 1: set()}
        count = {0: 0, 1: 0}
        first, last = None, None
        with open(capture) as f:
            for line in f:
                c = json.loads(line)
                if c.get("link") != "broadcast":
                    continue
                got = packed_ids(c["tx"])
                if got is None:
                    continue
                ids[c["radio"]].update(got)
                count[c["radio"]] += 1
                first = c["t"] if first is None else first
                last = c["t"]
        self.assertEqual(ids[0], {1, 2, 3})
        self.assertEqual(ids[1], {4, 5})
        for radio in (0, 1):
            rate = count[radio] / (last - first)
            hil.log("mocap flight: radio %d: %.1f pose broadcasts a second" % (radio, rate))
            self.assertGreater(rate, 95.0)
            self.assertLess(rate, 105.0)

        m = r["mocap"]
        hil.log("mocap flight: latency %s" % json.dumps(m["latency"]))
        want = "plain"
        for s in protocol:
            if s.startswith("positioning.mocap.protocol="):
                want = s.split("=")[1]
        if "positioning.mocap.tracking=single_marker" in protocol:
            markers = r["mocap"]["markers"]
            hil.log("mocap flight: single marker %s" % json.dumps(markers))
            self.assertEqual(r["mocap"]["tracking"], "single_marker")
            self.assertEqual(markers["stray"], 0)
            self.assertGreater(markers["assigned"], 5 * 1500)
        self.assertEqual(m["source"]["protocol"], want)
        self.assertGreater(m["source"]["datagrams"], 1500)
        self.assertLessEqual(m["latency"]["p99_ms"], 10.0)
        if want == "qualisys":
            # QTM's stream says nothing of its latency, and flockd invents none: from arrival.
            self.assertLess(m["latency"]["p50_ms"], 1.0)
        self.assertEqual(m["source"]["malformed"], 0)
        cf4 = [x for x in m["drones"] if x["drone"] == "cf4"][0]
        self.assertGreater(cf4["untracked"], 90)  # a second of frames at 100 Hz said so
        if not compare:
            return

        # Accuracy: the same flight without the fault, on the mocap and on onboard positioning
        # (2 mm at 100 Hz, no latency): the mocap's within 20 %.
        plain = "mission.script=[takeoff, assemble, go, land]"
        runs = {}
        for tag, sets in (("external", [plain] + protocol),
                          ("onboard", [plain, "positioning={source: onboard}"])):
            f = self.daemon(CONFIG, sets=sets, args=["--exit-when-done"], report=True,
                            name="flockd-" + tag)
            self.assertExit(f, 0, scaled(60.0), "the %s flight" % tag)
            runs[tag] = member_errors(f.report(), set(NAMES))
        ext, onb = runs["external"], runs["onboard"]
        e, o = sum(ext.values()) / len(ext), sum(onb.values()) / len(onb)
        hil.log("mocap flight: reference error external %.4f m, onboard %.4f m (%+.0f %%)" %
                (e, o, 100.0 * (e - o) / o))
        self.assertLessEqual(e, 1.2 * o)


class MocapDownTest(hil.HilTestCase):
    def test_the_whole_mocap_down_for_a_second(self):
        script = ("mission.script=[takeoff, assemble, go, "
                  "{do: fault, after_s: 3.0, fault: mocap_down, value: 1.0}, land]")
        d = self.daemon(CONFIG, sets=[script], args=["--exit-when-done"], report=True)
        self.assertExit(d, (0, 1), scaled(60.0), "mocap down")
        r = d.report()
        lost = sorted(e["drone"] for e in r["events"]
                      if e["kind"] == "tracking" and e["to"] == "lost")
        self.assertEqual(lost, sorted(NAMES))
        self.assertEqual(r["final_state"], "landed", json.dumps(r["events"][-10:]))
        self.assertEqual([e for e in r["events"] if e["kind"] == "estop"], [])
        for name in NAMES:
            self.assertIn(name, [e["drone"] for e in r["events"] if e["kind"] == "landed"])


class UntrackedTakeoffTest(hil.HilTestCase):
    def test_takeoff_refused_without_poses(self):
        script = ("mission.script=[{do: fault, fault: mocap_down, value: 30}, "
                  "{do: takeoff, after_s: 0.5}]")
        d = self.daemon(CONFIG, sets=[script], args=["--exit-when-done"], report=True)
        self.assertExit(d, 1, scaled(30.0), "takeoff without poses")
        r = d.report()
        self.assertEqual(r["final_state"], "ready")
        out = d.tail(200)
        self.assertIn("untracked", out)
        self.assertIn("no fresh pose from the mocap for cf1", out)


class MalformedFloodTest(hil.HilTestCase):
    def test_ten_thousand_bad_datagrams_a_second(self):
        d = self.started(CONFIG, sets=["simulation.realtime=true", "mission.script=[]"],
                         report=True)
        self.fly_to(d, "flying")
        with d.client() as c:
            before = c.ok("status")["mocap"]
            endpoint = before["source"]["endpoint"]
            host, port = endpoint.rsplit(":", 1)
            sent = [0]
            stop = threading.Event()

            def flood():
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                junk = (b"nope", b"{\"bodies\": 3}", b"FLKP\x02" + bytes(20))
                t0 = time.monotonic()
                while not stop.is_set() and time.monotonic() - t0 < 3.0:
                    for _ in range(100):  # 10 000 a second: 100 every 10 ms
                        s.sendto(junk[sent[0] % 3], (host, int(port)))
                        sent[0] += 1
                    time.sleep(max(0.0, t0 + sent[0] / 10000.0 - time.monotonic()))
                s.close()

            th = threading.Thread(target=flood)
            th.start()
            th.join()
            stop.set()
            time.sleep(0.2)
            s = c.ok("status")
            src = s["mocap"]["source"]
            hil.log("flood: sent %d, the source counted %d malformed (%s)" %
                    (sent[0], src["malformed"], json.dumps(src["malformed_by_kind"])))
            self.assertGreaterEqual(sent[0], 29000)
            # Loopback may drop what the socket's buffer cannot hold; nothing is taken.
            self.assertGreater(src["malformed"], 0.9 * sent[0])
            self.assertLessEqual(src["malformed"], sent[0])
            # The good frames went on: 100 Hz for the 3 s and more.
            self.assertGreater(s["mocap"]["frames"] - before["frames"], 250)
            for dr in s["mocap"]["drones"]:
                self.assertEqual(dr["tracking"], "tracked", json.dumps(dr))
            self.assertEqual(s["state"], "flying")
            c.ok("land")
            d.wait_state("landed", scaled(15.0), c)
        d.signal(15)
        self.assertExit(d, 0, scaled(5.0), "SIGTERM")
        r = d.report()
        lost = [e for e in r["events"] if e["kind"] == "tracking" and e["to"] == "lost"]
        self.assertEqual(lost, [])
        late = r["stream"]["lateness_ms"]
        hil.log("flood: tick lateness %s" % json.dumps(late))
        self.assertLess(late["max"], scaled(100.0))


if __name__ == "__main__":
    hil.main()
