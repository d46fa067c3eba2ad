#!/usr/bin/env python3
"""HIL: three dongles, a drone killed on each in turn, in one flight.

Six drones, two per mock dongle. In `flying`, the *second* drone of dongle 2, then of
dongle 1, then of dongle 0 goes dead (`flockctl sim fault NAME dead`), each a couple of
seconds after the other. After each, only that drone is lost and detached; every other
drone keeps its link ok, stays a member and keeps >= 90 % of the stream rate (from the
report's per-link acked setpoints). The three survivors land; on SIGTERM flockd puts the
stop setpoint on the air: the capture's last data packet to every survivor is an acked
stop setpoint (port 7 channel 0, type 0, decoded here from the CRTP header byte).
"""

import json
import signal
import time

import hil
from hil import scaled

CONFIG = hil.config_path("flight6_three_radios.yaml")
VICTIMS = (("cf6", 2), ("cf4", 1), ("cf2", 0))


def header(tx):
    b = bytes.fromhex(tx)
    return (b[0] >> 4, b[0] & 3, b[1:]) if b else (None, None, b"")


def carries_data(tx):
    port, _, _ = header(tx)
    return tx != "FF" and port != 15


class ThreeDonglesTest(hil.HilTestCase):
    def test_a_fault_on_each_dongle(self):
        capture = self.tmp + "/capture.jsonl"
        d = self.started(CONFIG, report=True, args=["--capture", capture])
        self.fly_to(d, "flying")
        time.sleep(1.0)
        lost = set()
        with d.client() as c:
            for name, radio in VICTIMS:
                d.ctl("sim", "fault", name, "dead")
                lost.add(name)

                def settled(s):
                    return all((hil.drone_by_name(s, n)["role"] == "lost") == (n in lost)
                               for n in ("cf1", "cf2", "cf3", "cf4", "cf5", "cf6"))

                s = d.wait_for(settled, scaled(2.0), name + " lost, nobody else", c, period=0.01)
                self.assertEqual(hil.drone_by_name(s, name)["radio"], radio)
                for dr in s["drones"]:
                    if dr["name"] in lost:
                        self.assertTrue(hil.link_is(dr, "lost"), json.dumps(dr))
                        self.assertFalse(dr["attached"], json.dumps(dr))
                    else:
                        self.assertTrue(hil.link_is(dr, "ok"), json.dumps(dr))
                        self.assertEqual(dr["role"], "member", json.dumps(dr))
                self.assertEqual(s["state"], "flying")
                hil.log("%s (radio %d) lost; the other %d fly on" % (name, radio, 6 - len(lost)))
                time.sleep(1.5)
            self.assertEqual(c.ok("status")["formation"]["slots"], 3)
            d.wait_state("holding", scaled(15.0), c)
            c.ok("land")
            d.wait_state("landed", scaled(10.0), c)
        d.signal(signal.SIGTERM)
        self.assertExit(d, 0, scaled(3.0), "SIGTERM on the ground")
        r = d.report()
        self.assertEqual(sorted(rs["drone"] for rs in r["reshapes"]), ["cf2", "cf4", "cf6"])
        lost_events = [e["drone"] for e in r["events"] if e["kind"] == "lost"]
        self.assertEqual(sorted(lost_events), ["cf2", "cf4", "cf6"])
        survivors = ["cf1", "cf3", "cf5"]
        self.assertEqual(sorted(r["final_stop"]["acked"]), survivors, json.dumps(r["final_stop"]))
        rate = r["stream"]["rate_hz"]
        # The stream rate the survivors got while the others were lost: from the capture.
        lines = [json.loads(l) for l in open(capture)]
        t_first_fault = min(e["t"] for e in r["events"] if e["kind"] == "fault")
        t_landing = min(e["t"] for e in r["events"]
                        if e["kind"] == "state" and e["to"] == "landing")
        window = t_landing - t_first_fault
        self.assertGreater(window, 3.0)
        for name in survivors:
            sp = [l for l in lines if l.get("link") == name and l["acked"] and
                  header(l["tx"])[0] == 7 and t_first_fault <= l["t"] < t_landing]
            got = len(sp) / window
            hil.log("%s: %.1f acked setpoints/s while others were lost" % (name, got))
            self.assertGreaterEqual(got, 0.9 * rate, name)
            data = [l for l in lines if l.get("link") == name and carries_data(l["tx"])]
            port, channel, payload = header(data[-1]["tx"])
            self.assertEqual((port, channel, payload), (7, 0, b"\x00"), json.dumps(data[-1]))
            self.assertTrue(data[-1]["acked"])
        ms = r["metrics"]["min_separation"]
        hil.log("closest pair: %.3f m (%s, t = %.2f s), d_min %.2f m"
                % (ms["distance"], "-".join(ms["pair"]), ms["t"], r["d_min"]))
        self.assertGreaterEqual(ms["distance"], r["d_min"], json.dumps(ms))


if __name__ == "__main__":
    hil.main()
