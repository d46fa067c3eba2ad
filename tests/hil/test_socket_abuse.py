#!/usr/bin/env python3
"""HIL 5: the control socket under abuse, with a well-behaved client watching.

One flockd with control.max_clients 4. All along, a well-behaved client asks `status` every
50 ms; every answer must come within 200 ms. In turn:

  - bad lines (garbage bytes, invalid JSON, an array, no cmd, wrong types, an unknown
    command, ...): each gets its error reply (bad_request, unknown_command, ...) with the
    right id, and the same connection keeps working;
  - a line over the 64 KiB limit (200 KB without a newline, and 70 KB with one): the reply
    line_too_long, then that client is disconnected; the others are not;
  - a 5th client: the error line too_many_clients instead of the hello, then closed; a slot
    freed is usable again;
  - during a flight, a client that subscribes and never reads while it keeps sending
    requests (so its output grows past the 1 MiB bound): disconnected, the flight goes on;
  - no tick is held up anywhere near the firmware's 0.5 s setpoint watchdog (the lateness
    figures themselves are the benchmark's, docs/performance.md, not a test's);
  - `estop` on its own connection while another client floods requests: the reply (state
    emergency) within 100 ms.

Every threshold is stretched by FLOCKD_HIL_SLOW.
"""

import json
import signal
import socket
import threading
import time

import hil
from hil import scaled

CONFIG = hil.config_path("flight3.yaml")
MAX_CLIENTS = 4


def drain_until_closed(sock, timeout):
    """Reads (and drops) until the peer closes; True if it did within timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        sock.settimeout(max(0.01, deadline - time.monotonic()))
        try:
            if not sock.recv(1 << 20):
                return True
        except (ConnectionResetError, BrokenPipeError):
            return True
        except socket.timeout:
            return False
    return False


class SocketAbuseTest(hil.HilTestCase):
    def setUp(self):
        super().setUp()
        # FLOCKD_HIL_PRIORITY > 0 runs flockd under SCHED_FIFO (as the service may).
        self.d = self.started(CONFIG, sets=["control.max_clients=%d" % MAX_CLIENTS,
                                            "stream.priority=%d" % hil.PRIORITY])
        self.probe = hil.StatusProbe(self.d.socket)
        self.probe.start()
        self.addCleanup(self.probe.finish)

    def phase(self, name):
        hil.log("phase: " + name)
        self.probe.phase = name

    def expect_error(self, c, line, code, rid=None):
        c.send_raw(line)
        m = c.read_message()
        while m.get("type") == "event":
            m = c.read_message()
        self.assertEqual(m.get("type"), "reply", m)
        self.assertFalse(m["ok"], "%r: %s" % (line, m))
        self.assertEqual(m["error"]["code"], code, "%r: %s" % (line, m))
        self.assertEqual(m["id"], rid, "%r: %s" % (line, m))
        self.assertTrue(m["error"]["message"])
        # The connection still works.
        self.assertIn("state", c.ok("status"))
        return m

    def check_bad_requests(self):
        self.phase("bad requests")
        with self.d.client() as c:
            h = c.hello
            self.assertEqual((h["type"], h["server"], h["proto"]["major"], h["pid"]),
                             ("hello", "flockd", 1, self.d.pid), h)
            self.assertIsInstance(h["client"], int)
            e = self.expect_error(c, b"\x00\xff\xfe garbage \x01\n", "bad_request")
            self.assertIn("invalid JSON", e["error"]["message"])
            self.expect_error(c, b'{"id": 1, "cmd": "status",\n', "bad_request")
            self.expect_error(c, b"not json at all\n", "bad_request")
            e = self.expect_error(c, b'[{"cmd": "status"}]\n', "bad_request")
            self.assertIn("object", e["error"]["message"])
            self.expect_error(c, b'"status"\n', "bad_request")
            self.expect_error(c, b'{"id": 2}\n', "bad_request", 2)
            self.expect_error(c, b'{"id": 3, "cmd": 5}\n', "bad_request", 3)
            self.expect_error(c, b'{"id": 4, "cmd": null}\n', "bad_request", 4)
            self.expect_error(c, b'{"id": {"x": 1}, "cmd": "status"}\n', "bad_request", None)
            self.expect_error(c, b'{"id": 5, "cmd": "attach", "drone": 5}\n', "bad_request", 5)
            self.expect_error(c, b'{"id": 6, "cmd": "attach"}\n', "bad_request", 6)
            self.expect_error(c, b'{"id": 7, "cmd": "land", "drone": ["cf1"]}\n', "bad_request", 7)
            self.expect_error(c, b'{"id": 8, "cmd": "sim.fault", "drone": "cf1", '
                                 b'"fault": "loss", "value": "high"}\n', "bad_request", 8)
            self.expect_error(c, b'{"id": 9, "cmd": "sim.fault", "radio": "0", '
                                 b'"fault": "unplug"}\n', "bad_request", 9)
            self.expect_error(c, b'{"id": 10, "cmd": "subscribe", "events": "state"}\n',
                              "bad_request", 10)
            self.expect_error(c, b'{"id": 11, "cmd": "formation", "shape": 3}\n',
                              "bad_request", 11)
            self.expect_error(c, b'{"id": "x", "cmd": "launch_missiles"}\n', "unknown_command",
                              "x")
            self.expect_error(c, b'{"id": 12, "cmd": "land", "drone": "nobody"}\n', "not_found",
                              12)
            self.expect_error(c, b'{"id": 13, "cmd": "sim.fault", "radio": 7, '
                                 b'"fault": "unplug"}\n', "not_found", 13)
            self.expect_error(c, b'{"id": 14, "cmd": "go"}\n', "invalid_state", 14)
            # CRLF, blank lines and several requests in one write are fine.
            c.send_raw(b'\n  \r\n{"id": 20, "cmd": "status"}\r\n{"id": 21, "cmd": "metrics"}\n')
            self.assertTrue(c.reply_to(20)["ok"])
            self.assertTrue(c.reply_to(21)["ok"])
            # A request split across writes is one request.
            c.send_raw(b'{"id": 22, "cm')
            time.sleep(0.05)
            c.send_raw(b'd": "status"}\n')
            self.assertTrue(c.reply_to(22)["ok"])

    def check_long_lines(self):
        self.phase("line too long")
        with self.d.client() as other:
            for payload in (b"a" * 200_000, b'{"cmd": "status", "pad": "' + b"x" * 70_000 +
                            b'"}\n'):
                c = self.d.client()
                try:
                    try:
                        c.sock.settimeout(scaled(5.0))
                        c.sock.sendall(payload)
                    except (BrokenPipeError, ConnectionResetError):
                        pass  # closed before it took everything: fine
                    m = c.read_message(scaled(3.0))
                    self.assertEqual(m["type"], "reply", m)
                    self.assertFalse(m["ok"])
                    self.assertEqual(m["error"]["code"], "line_too_long", m)
                    self.assertIsNone(m["id"])
                    with self.assertRaises(hil.ConnectionClosed):
                        c.read_message(scaled(3.0))
                finally:
                    c.close()
                self.assertIn("state", other.ok("status"))

    def check_max_clients(self):
        self.phase("max clients")
        # The probe holds one connection; fill the other three.
        extra = []
        try:
            deadline = time.monotonic() + scaled(3.0)
            while len(extra) < MAX_CLIENTS - 1:
                c = hil.Client(self.d.socket, timeout=scaled(2.0))
                if c.hello.get("type") == "hello":
                    extra.append(c)
                else:  # a slot of an earlier client not freed yet
                    c.close()
                    self.assertLess(time.monotonic(), deadline, "cannot fill the clients")
                    time.sleep(0.05)
            for c in extra:
                self.assertIn("state", c.ok("status"))
            with hil.Client(self.d.socket, timeout=scaled(2.0)) as refused:
                self.assertEqual(refused.hello["type"], "error", refused.hello)
                self.assertEqual(refused.hello["error"]["code"], "too_many_clients")
                with self.assertRaises(hil.ConnectionClosed):
                    refused.read_message(scaled(2.0))
            p = self.d.ctl("status", check=False)
            self.assertEqual(p.returncode, 2, "flockctl with no room: %s" % p.stderr)
            self.assertIn("too_many_clients", p.stderr)
            for c in extra:  # unaffected
                self.assertIn("state", c.ok("status"))
        finally:
            for c in extra:
                c.close()
        # A freed slot is usable again.
        deadline = time.monotonic() + scaled(3.0)
        while True:
            with hil.Client(self.d.socket, timeout=scaled(2.0)) as c:
                if c.hello.get("type") == "hello":
                    self.assertIn("state", c.ok("status"))
                    break
            self.assertLess(time.monotonic(), deadline, "slots not freed after the clients left")
            time.sleep(0.05)

    def check_slow_subscriber(self):
        self.phase("slow subscriber")
        slow = hil.Client(self.d.socket, timeout=scaled(2.0))
        try:
            self.assertTrue(slow.ok("subscribe")["subscribed"])
            self.d.ctl("takeoff")  # events start to flow
            self.d.wait_state("hovering", scaled(6.0))
            self.d.ctl("assemble")
            # Never reads again; keeps asking for status (~1.5 KB per reply), in small
            # batches so that the loop is never busy for long, until it is dropped.
            batch = b'{"cmd":"status"}\n' * 40
            sent = 0
            dropped = False
            slow.sock.settimeout(scaled(2.0))
            deadline = time.monotonic() + scaled(10.0)
            while sent < 4000 and time.monotonic() < deadline:
                try:
                    slow.sock.sendall(batch)
                except (BrokenPipeError, ConnectionResetError):
                    dropped = True
                    break
                except socket.timeout:
                    break  # the daemon stopped reading: it has dropped us
                sent += 40
                time.sleep(0.02)
            hil.log("slow client: %d requests sent, send failed: %s" % (sent, dropped))
            self.assertTrue(drain_until_closed(slow.sock, scaled(5.0)),
                            "the slow client was not disconnected%s" % self.d.tail())
            self.assertIn("is not reading its output", self.d.stderr())
        finally:
            slow.close()
        self.d.wait_state("holding", scaled(8.0))
        self.d.ctl("go")
        self.d.wait_state("flying", scaled(2.0))

    def check_lateness(self):
        self.phase("lateness")
        # After a few seconds of flight, so that the first ticks (late while the radios
        # start, on a busy machine) are well under 1 % of the ticks counted.
        self.d.wait_for(lambda st: st["stream"]["ticks"] >= 800, scaled(8.0), "800 ticks")
        s = self.d.status()
        p99 = s["stream"]["lateness_ms"]["p99"]
        hil.log("tick lateness: %s, %d late of %d ticks" %
                (json.dumps(s["stream"]["lateness_ms"]), s["stream"]["late_ticks"],
                 s["stream"]["ticks"]))
        note = ""
        if "SCHED_FIFO not permitted" in self.d.stderr():
            note = " (flockd ran without SCHED_FIFO: not permitted here)"
            hil.log("warning: " + note)
        # Functional, not a speed floor: abuse must never starve the stream for as long as
        # the firmware's 0.5 s watchdog, which would level the drones.
        self.assertLess(s["stream"]["lateness_ms"]["max"], 500.0,
                        "a tick %.1f ms late (p99 %.2f ms)%s: %s" %
                        (s["stream"]["lateness_ms"]["max"], p99, note, json.dumps(s["stream"])))

    def check_estop_under_flood(self):
        self.phase("estop under flood")
        self.assertEqual(self.d.status()["state"], "flying")
        estop = hil.Client(self.d.socket, timeout=scaled(2.0))
        flood = hil.Client(self.d.socket, timeout=scaled(2.0))
        stop = threading.Event()
        counts = {"sent": 0, "read": 0, "eof": False}

        # Flood: as fast as the socket takes them, unknown commands (a short error reply
        # each, through the daemon's command handler) with a status every 10th line. The
        # sender stays at most WINDOW requests ahead of the replies read, so that the
        # flooder is not itself dropped as a slow reader.
        window = 3000
        batch = (b'{"cmd":"flood"}\n' * 9 + b'{"cmd":"status"}\n') * 10
        lock = threading.Condition()

        def sender():
            try:
                while not stop.is_set():
                    with lock:
                        while counts["sent"] - counts["read"] > window and not stop.is_set():
                            lock.wait(0.05)
                    flood.sock.sendall(batch)
                    counts["sent"] += 100
            except OSError:
                pass

        def reader():
            try:
                while not stop.is_set():
                    chunk = flood.sock.recv(1 << 20)
                    if not chunk:
                        counts["eof"] = not stop.is_set()
                        break
                    with lock:
                        counts["read"] += chunk.count(b"\n")
                        lock.notify_all()
            except OSError:
                pass

        threads = [threading.Thread(target=sender, daemon=True),
                   threading.Thread(target=reader, daemon=True)]
        try:
            before = self.d.status(estop)["stream"]
            t_before = time.monotonic()
            for t in threads:
                t.start()
            deadline = time.monotonic() + scaled(5.0)
            while counts["read"] < 2000 and time.monotonic() < deadline:
                time.sleep(0.01)
            self.assertGreaterEqual(counts["read"], 2000, "the flood did not get going")
            time.sleep(0.5)  # flooding for a while
            t0 = time.monotonic()
            r = estop.request("estop", timeout=scaled(2.0))
            took = time.monotonic() - t0
            hil.log("estop answered in %.1f ms during a flood (%d requests sent, %d replies "
                    "read)" % (took * 1000, counts["sent"], counts["read"]))
            self.assertTrue(r["ok"], r)
            self.assertEqual(r["result"]["state"], "emergency", r)
            self.assertLess(took, scaled(0.1), "estop took %.1f ms" % (took * 1000))
            s = self.d.status(estop)
            self.assertEqual(s["state"], "emergency")
            for dr in s["drones"]:
                self.assertEqual(dr["role"], "estopped")
            self.assertFalse(counts["eof"], "the flooding client was dropped")
        finally:
            stop.set()
            try:
                flood.sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            for t in threads:
                t.join(timeout=scaled(5.0))
            flood.close()
        after = self.d.status(estop)["stream"]
        elapsed = time.monotonic() - t_before
        estop.close()
        ran = after["ticks"] - before["ticks"]
        late = after["late_ticks"] - before["late_ticks"]
        hil.log("during the flood (%.2f s): %d ticks ran (%d due), %d more than a period late; "
                "lateness now %s" % (elapsed, ran, int(elapsed * 100), late,
                                     json.dumps(after["lateness_ms"])))
        # The stream went on through the flood (the loop yields every 32 lines of a client),
        # and no tick waited anywhere near the firmware's 0.5 s watchdog.
        self.assertGreaterEqual(ran, 0.5 * elapsed * 100 - 5, "ticks skipped in the flood")
        self.assertLess(after["lateness_ms"]["max"], 500.0, json.dumps(after))

    def test_socket_abuse(self):
        self.check_bad_requests()
        self.check_long_lines()
        self.check_max_clients()
        self.check_slow_subscriber()
        self.check_lateness()
        self.check_estop_under_flood()
        self.probe.finish()
        self.assertIsNone(self.probe.error, self.probe.error)
        hil.log("well-behaved client: %d status replies, slowest %.1f ms (phase %s)" %
                (self.probe.count, self.probe.worst * 1000, self.probe.worst_at))
        self.assertGreater(self.probe.count, 20)
        self.assertLess(self.probe.worst, scaled(0.2),
                        "status took %.1f ms in phase %s" % (self.probe.worst * 1000,
                                                             self.probe.worst_at))
        self.assertTrue(self.d.running(), "flockd exited" + self.d.tail())
        self.d.signal(signal.SIGTERM)
        self.assertExit(self.d, 0, scaled(3.0), "SIGTERM after an emergency stop")


if __name__ == "__main__":
    hil.main()
