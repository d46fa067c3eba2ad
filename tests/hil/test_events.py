#!/usr/bin/env python3
"""HIL 8: the events a subscriber receives, against docs/control-protocol.md ("Events").

One flight (takeoff, assemble, go; cf3 dead in flight; estop), followed by three
subscribers: every event, only link and detach, and only reshape. Then:

  test_events_arrive_in_order: the events of the flight arrive, in order, with `t` never
    going back; a filtered subscriber gets exactly the kinds it asked for.
  test_events_have_documented_fields: each kind has the fields the protocol documents.
"""

import json
import shutil
import signal
import time
import unittest

import hil
from hil import scaled

CONFIG = hil.config_path("flight3.yaml")


class DocumentedEventsTest(unittest.TestCase):
    maxDiff = None

    @classmethod
    def setUpClass(cls):
        cls.tmp = hil.short_tempdir("flockd-hil-")
        d = cls.d = hil.Daemon(cls.tmp, CONFIG)
        try:
            d.start()
            d.wait_socket()
            d.wait_state("ready", scaled(8.0))
            clients = []
            for kinds in (None, ["link", "detach"], ["reshape_started", "reshape_completed"]):
                c = d.client(timeout=scaled(2.0))
                clients.append(c)
                r = c.ok("subscribe", events=kinds) if kinds else c.ok("subscribe")
                assert r["subscribed"], r
            d.ctl("takeoff")
            d.wait_state("hovering", scaled(6.0))
            d.ctl("assemble")
            d.wait_state("holding", scaled(8.0))
            d.ctl("go")
            d.wait_state("flying", scaled(2.0))
            time.sleep(1.0)
            d.ctl("sim", "fault", "cf3", "dead")
            d.wait_for(lambda s: s["formation"]["slots"] == 2 and not s["formation"]["reshaping"],
                       scaled(5.0), "the reshape after cf3's loss")
            d.ctl("estop")
            d.wait_state("emergency", scaled(1.0))
            cls.events = []
            for c in clients:
                c.wait_event(lambda e: False, scaled(0.5))  # drain what is in flight
                cls.events.append([e for e in c.events if e.get("type") == "event"])
                c.close()
            d.signal(signal.SIGTERM)
            if d.wait(scaled(5.0)) != 0:
                raise AssertionError("flockd exit %s after SIGTERM%s" % (d.returncode, d.tail()))
        except BaseException:
            sys_err = d.tail(80)
            d.kill()
            shutil.rmtree(cls.tmp, True)
            hil.log(sys_err)
            raise

    @classmethod
    def tearDownClass(cls):
        cls.d.kill()
        shutil.rmtree(cls.tmp, True)

    def test_events_arrive_in_order(self):
        every, link_detach, _ = self.events
        for e in every:
            self.assertEqual(e["type"], "event")
            self.assertIsInstance(e["t"], (int, float))
            self.assertIsInstance(e["kind"], str)
        ts = [e["t"] for e in every]
        self.assertEqual(ts, sorted(ts), "t goes back")
        states = [e["to"] for e in every if e["kind"] == "state"]
        self.assertEqual(states, ["taking_off", "hovering", "assembling", "holding", "flying",
                                  "emergency"])
        kinds = [(e["kind"], e.get("drone")) for e in every]
        order = [("fault", "cf3"), ("link", "cf3"), ("detach", "cf3"), ("estop", None)]
        positions = [kinds.index(k) for k in order]
        self.assertEqual(positions, sorted(positions), json.dumps(every, indent=1))
        links = [(e["from"], e["to"]) for e in every if e["kind"] == "link"]
        self.assertEqual(links, [("ok", "degraded"), ("degraded", "lost")])
        # The filtered subscriber: exactly the link and detach events, in the same order.
        self.assertEqual(link_detach, [e for e in every if e["kind"] in ("link", "detach")])

    # Was a bug: the doc described kinds and fields the daemon did not send; the doc now
    # lists what it sends, and this checks it.
    def test_events_have_documented_fields(self):
        every, _, reshape_only = self.events
        documented = {
            "state": ("from", "to"),
            "link": ("drone", "from", "to", "reason"),
            "lost": ("drone", "detail"),
            "detach": ("drone", "detail"),
            "reshape_started": ("detail", "duration"),
            "reshape_completed": ("detail", "duration"),
            "fault": ("fault",),
        }
        problems = []
        for e in every:
            for field in documented.get(e["kind"], ()):
                if field not in e:
                    problems.append("%s event without %r: %s" % (e["kind"], field,
                                                                  json.dumps(e)))
        phases = [e["kind"] for e in reshape_only]
        if phases[-2:] != ["reshape_started", "reshape_completed"] or any(
                k not in ("reshape_started", "reshape_completed") for k in phases):
            problems.append("subscribed to reshape, got %s" % json.dumps(reshape_only))
        self.assertEqual(problems, [], "\n".join(problems))


if __name__ == "__main__":
    hil.main()
