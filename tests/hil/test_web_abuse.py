#!/usr/bin/env python3
"""HIL: the live view's web server under abuse (docs/live-view.md), no browser.

One flockd on the mock radio (configs/web.yaml: six drones on two dongles, the web server on
an ephemeral loopback port), flying. A stdlib WebSocket client (RFC 6455: the handshake with
Sec-WebSocket-Key and its accept hash, masked client frames) does, in turn:

  - a client that never reads: connects with a tiny receive buffer, sends the handshake and
    never calls recv, for 10+ s; the server must drop it in the end (status web.clients
    goes down, and its TCP connection is closed), and it must delay nobody meanwhile;
  - 50 clients at once: each gets the hello and then frames, newer than the moment all 50
    were in; then they leave (half with the close handshake, half by a reset);
  - the protocol over /ws: not JSON (bad_request), a command without the token
    (forbidden, and nothing happens), `status` with the token (answered as the socket does);
    the 64 KiB limit at its edge: 65536 bytes answered, 65537 closed with 1009;
  - malformed frames, each on its own connection: an unmasked client frame, reserved
    opcodes, RSV bits, a text frame of invalid UTF-8, a fragmented control frame, an
    oversized control frame, a continuation with nothing to continue: the server closes
    with 1002 (1007 for the UTF-8), or drops the TCP connection;
  - malformed upgrade requests: no Sec-WebSocket-Key, a wrong Sec-WebSocket-Version,
    garbage bytes, a 100 kB header, a path other than / and /ws: never a 101, an HTTP 4xx or
    a closed connection, quickly;
  - a 16 MB message, as one frame and as 64 KB fragments: closed (1009, or the connection
    dropped) quickly, and the server's peak RSS does not grow by the message.

From the baseline on (in flight, before the abuse), a well-behaved control-socket client
asks `status` every 50 ms (each answer within 200 ms), flockd stays up, and at the end: no
tick later than the 0.5 s floor every HIL test holds (docs/testing.md: the firmware's
setpoint watchdog), the stream kept at least half its rate, a fresh client still gets
frames, and VmRSS is within a small bound of before.

Every threshold is stretched by FLOCKD_HIL_SLOW.
"""

import base64
import hashlib
import json
import mmap
import os
import re
import select
import signal
import socket
import struct
import time

import hil
from hil import scaled

CONFIG = hil.config_path("web.yaml")
DRONES = ["cf1", "cf2", "cf3", "cf4", "cf5", "cf6"]
OBSTACLES = ["pillar", "table"]
GUID = b"258EAFA5-E914-47DA-95CA-C5AB0DC85B11"

# Close codes (RFC 6455 7.4.1).
PROTOCOL_ERROR = 1002
INVALID_PAYLOAD = 1007
TOO_BIG = 1009

MIB = 1 << 20


# --- a stdlib WebSocket client ----------------------------------------------------------------


class WsClosed(Exception):
    """The server closed: `code` from its close frame, or None (EOF or reset, no frame)."""

    def __init__(self, code, reason="", how="close frame"):
        super().__init__("%s (code %s %r)" % (how, code, reason))
        self.code = code
        self.reason = reason
        self.how = how


class WsTimeout(Exception):
    pass


def accept_for(key):
    return base64.b64encode(hashlib.sha1(key.encode() + GUID).digest()).decode()


def frame_header(opcode, length, key=None, fin=True, rsv=0):
    """A frame's header; `key` (4 bytes) masks it, None: unmasked. rsv: the three RSV bits
    as a number 0..7 (RSV1 = 4)."""
    head = bytes([(0x80 if fin else 0) | (rsv & 7) << 4 | (opcode & 0x0F)])
    mbit = 0x80 if key is not None else 0
    if length < 126:
        head += bytes([mbit | length])
    elif length < 1 << 16:
        head += bytes([mbit | 126]) + struct.pack("!H", length)
    else:
        head += bytes([mbit | 127]) + struct.pack("!Q", length)
    return head + (key or b"")


def encode_frame(opcode, payload=b"", fin=True, rsv=0, mask=True):
    """One whole frame, masked (as a client must) unless mask is False."""
    key = os.urandom(4) if mask else None
    head = frame_header(opcode, len(payload), key, fin, rsv)
    return head + (mask_bytes(payload, key) if mask else payload)


def mask_bytes(payload, key, offset=0):
    if not payload:
        return b""
    k = (key * (len(payload) // 4 + 2))[offset % 4:offset % 4 + len(payload)]
    return (int.from_bytes(payload, "big") ^ int.from_bytes(k, "big")).to_bytes(len(payload), "big")


class Ws:
    """One TCP connection to the web server, speaking HTTP/1.1 and then RFC 6455."""

    def __init__(self, port, timeout=5.0, rcvbuf=None):
        self.port = port
        self.timeout = timeout
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if rcvbuf:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.settimeout(timeout)
        self.buf = b""
        self.hello = None
        try:
            self.sock.connect(("127.0.0.1", port))
        except BaseException:
            self.sock.close()
            raise

    def close(self, abort=False):
        try:
            if abort:  # a reset, not a FIN
                self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            self.sock.close()
        except OSError:
            pass

    def send_raw(self, data):
        self.sock.sendall(data)

    # --- HTTP ---

    def request_bytes(self, path="/ws", key="default", version="13", extra=(), upgrade=True):
        if key == "default":
            key = base64.b64encode(os.urandom(16)).decode()
        self.key = key
        lines = ["GET %s HTTP/1.1" % path, "Host: 127.0.0.1:%d" % self.port]
        if upgrade:
            lines += ["Upgrade: websocket", "Connection: Upgrade"]
            if key is not None:
                lines.append("Sec-WebSocket-Key: " + key)
            if version is not None:
                lines.append("Sec-WebSocket-Version: " + version)
        lines += list(extra)
        return ("\r\n".join(lines) + "\r\n\r\n").encode()

    def read_response(self, timeout=None):
        """(status, headers dict lower-cased, body bytes read so far); status None when the
        server closed the connection without a response."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while b"\r\n\r\n" not in self.buf:
            if len(self.buf) > 65536:
                raise AssertionError("an HTTP response head over 64 KiB")
            chunk = self._recv(deadline)
            if not chunk:
                if not self.buf:
                    return None, {}, b""
                break
            self.buf += chunk
        head, _, rest = self.buf.partition(b"\r\n\r\n")
        self.buf = rest
        lines = head.decode("latin-1").split("\r\n")
        m = re.match(r"HTTP/1\.[01] (\d{3})", lines[0])
        if not m:
            raise AssertionError("not an HTTP response: %r" % head[:200])
        headers = {}
        for line in lines[1:]:
            k, _, v = line.partition(":")
            headers[k.strip().lower()] = v.strip()
        return int(m.group(1)), headers, rest

    def handshake(self, path="/ws"):
        """The upgrade; asserts 101 with the right accept, then reads the hello."""
        self.send_raw(self.request_bytes(path))
        status, headers, _ = self.read_response()
        if status != 101:
            raise AssertionError("upgrade answered %s %s" % (status, headers))
        if headers.get("upgrade", "").lower() != "websocket" or \
                "upgrade" not in headers.get("connection", "").lower():
            raise AssertionError("101 without Upgrade/Connection: %s" % headers)
        if headers.get("sec-websocket-accept") != accept_for(self.key):
            raise AssertionError("Sec-WebSocket-Accept %r, expected %r" %
                                 (headers.get("sec-websocket-accept"), accept_for(self.key)))
        self.hello = self.recv_json()
        if self.hello.get("type") != "hello":
            raise AssertionError("first message is not the hello: %s" % str(self.hello)[:300])
        return self.hello

    # --- frames ---

    def _recv(self, deadline):
        left = deadline - time.monotonic()
        if left <= 0:
            raise WsTimeout("nothing from the server in time")
        self.sock.settimeout(left)
        try:
            return self.sock.recv(1 << 18)
        except socket.timeout:
            raise WsTimeout("nothing from the server in time") from None
        except (ConnectionResetError, BrokenPipeError):
            return b""

    def parse_frame(self):
        """The next whole frame in what was read so far, (fin, rsv, opcode, payload), taken
        off the buffer; None while it is incomplete. Never reads."""
        buf = self.buf
        if len(buf) < 2:
            return None
        b0, b1 = buf[0], buf[1]
        if b1 & 0x80:
            raise AssertionError("the server masked a frame (RFC 6455 5.1 forbids it)")
        n, pos = b1 & 0x7F, 2
        if n == 126:
            if len(buf) < 4:
                return None
            n, pos = struct.unpack("!H", buf[2:4])[0], 4
        elif n == 127:
            if len(buf) < 10:
                return None
            n, pos = struct.unpack("!Q", buf[2:10])[0], 10
        if n > 64 * MIB:
            raise AssertionError("a %d-byte frame from the server" % n)
        if len(buf) < pos + n:
            return None
        self.buf = buf[pos + n:]
        return bool(b0 & 0x80), (b0 >> 4) & 7, b0 & 0x0F, buf[pos:pos + n]

    def recv_frame(self, timeout=None):
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while True:
            f = self.parse_frame()
            if f is not None:
                return f
            chunk = self._recv(deadline)
            if not chunk:
                raise WsClosed(None, how="connection closed without a close frame")
            self.buf += chunk

    def send_frame(self, opcode, payload=b"", **kw):
        self.send_raw(encode_frame(opcode, payload, **kw))

    def recv_message(self, timeout=None):
        """(opcode, payload) of the next data message; pings answered; a close frame raises
        WsClosed with its code."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        parts, first = [], None
        while True:
            fin, rsv, op, payload = self.recv_frame(max(0.001, deadline - time.monotonic()))
            if rsv:
                raise AssertionError("the server set RSV bits %d (no extension)" % rsv)
            if op == 0x8:
                code = struct.unpack("!H", payload[:2])[0] if len(payload) >= 2 else None
                raise WsClosed(code, payload[2:].decode(errors="replace"))
            if op == 0x9:
                self.send_frame(0xA, payload)
                continue
            if op == 0xA:
                continue
            if op in (0x1, 0x2):
                first = op
                parts = [payload]
            elif op == 0x0:
                parts.append(payload)
            else:
                raise AssertionError("opcode %d from the server" % op)
            if fin:
                return first, b"".join(parts)

    def recv_json(self, timeout=None):
        op, payload = self.recv_message(timeout)
        if op != 0x1:
            raise AssertionError("a binary message from the server: %r" % payload[:100])
        return json.loads(payload.decode("utf-8"))

    def next_of(self, kind, timeout=None, newer_than=None):
        """The next message of `type` kind (frames: with t > newer_than if given)."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while True:
            m = self.recv_json(max(0.001, deadline - time.monotonic()))
            if m.get("type") == kind and (newer_than is None or m.get("t", -1) > newer_than):
                return m

    def send_json(self, obj):
        self.send_frame(0x1, json.dumps(obj).encode())

    def reply_to(self, rid, timeout=None):
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while True:
            m = self.recv_json(max(0.001, deadline - time.monotonic()))
            if m.get("type") == "reply" and m.get("id") == rid:
                return m

    def wait_closed(self, timeout):
        """Reads (dropping data) until the server closes: ('close', code) for a close frame
        (answered, then waits for the TCP close), ('eof', None) for a dropped connection;
        raises WsTimeout if it is still open after timeout."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                self.recv_message(max(0.001, deadline - time.monotonic()))
            except WsClosed as e:
                if e.code is None:
                    return "eof", None
                try:  # the closing handshake: echo, then the server closes the TCP connection
                    self.send_frame(0x8, struct.pack("!H", e.code))
                except OSError:
                    pass
                self.tcp_closed_after_close = self.wait_eof(deadline)
                return "close", e.code

    def wait_eof(self, deadline):
        while time.monotonic() < deadline:
            try:
                if not self._recv(deadline):
                    return True
            except WsTimeout:
                return False
        return False


# --- the server's process -------------------------------------------------------------------


def proc_status(pid, field):
    """A kB field of /proc/<pid>/status (VmRSS, VmHWM), in bytes."""
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) * 1024
    raise AssertionError("no %s in /proc/%d/status" % (field, pid))


def reset_peak_rss(pid):
    """Resets VmHWM to the current RSS (clear_refs 5, Linux 4.0+); False if not permitted."""
    try:
        with open("/proc/%d/clear_refs" % pid, "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def built_with_asan(path):
    try:
        with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as m:
            return m.find(b"__asan_init") >= 0
    except (OSError, ValueError):
        return False


ASAN = built_with_asan(hil.FLOCKD)
# Under AddressSanitizer every free goes to a quarantine (256 MB by default) before reuse, so
# RSS grows with whatever the flight allocates, leak or no leak. This test's daemon gets a
# small one: use-after-free is still caught on the most recent 8 MB of frees.
ASAN_QUARANTINE_MB = 8

# VmRSS after all the abuse, against before it (both in flight, after a first web client has
# come and gone, so that the server's one-time allocations are in the baseline). What may
# stay: glibc keeps freed heap for reuse rather than returning it, so the high-water mark of
# the 50-client phase can stay resident: per connection Beast's read buffer (messages are at
# most 64 KiB) and the queued frames (bounded, a few KiB each for 6 drones), 50 x ~100 KiB
# = ~5 MB at the very worst. 10 MB covers that twice over, and is still well under what a
# single buffered 16 MB message, or a queue that grew for the never-reading client, would
# leave. Under ASan: plus the quarantine and the shadow memory and redzones (about x1.5).
RSS_BOUND = (10 * MIB) if not ASAN else int((10 + ASAN_QUARANTINE_MB) * MIB * 1.5)
# The peak RSS while a 16 MB message comes in, against the RSS before it: a server that
# buffered the message would add 16 MB (more under ASan).
PEAK_BOUND = (6 * MIB) if not ASAN else (10 * MIB)


class WebAbuseTest(hil.HilTestCase):
    def setUp(self):
        super().setUp()
        if ASAN:
            opts = os.environ.get("ASAN_OPTIONS", "")
            os.environ["ASAN_OPTIONS"] = (opts + ":" if opts else "") + \
                "quarantine_size_mb=%d" % ASAN_QUARANTINE_MB
        self.d = self.started(CONFIG)
        s = self.d.status()
        self.assertIn("web", s, "status has no `web` (is the web server built in?)")
        m = re.fullmatch(r"127\.0\.0\.1:(\d+)", str(s["web"].get("listen")))
        self.assertTrue(m, "status web.listen: %s" % s["web"])
        self.port = int(m.group(1))
        self.assertNotEqual(self.port, 0, "web.listen is the configured :0, not the bound port")
        with open(s["web"]["token_file"]) as f:
            self.token = f.read().strip()
        self.assertRegex(self.token, r"^[0-9a-f]{32}$")
        self.probe = None

    def start_probe(self):
        """From the baseline on (the take-off before it is no part of the abuse)."""
        self.probe = hil.StatusProbe(self.d.socket)
        self.probe.start()
        self.addCleanup(self.probe.finish)

    # --- helpers ---

    def phase(self, name):
        hil.log("phase: " + name)
        if self.probe:
            self.probe.phase = name

    def web_clients(self):
        return self.d.status()["web"]["clients"]

    def wait_clients(self, predicate, timeout, what):
        s = self.d.wait_for(lambda st: predicate(st["web"]["clients"]), timeout, what,
                            period=0.05)
        return s["web"]["clients"]

    def ws(self, **kw):
        ws = Ws(self.port, timeout=scaled(3.0), **kw)
        self.addCleanup(ws.close)
        return ws

    def opened(self):
        ws = self.ws()
        ws.handshake()
        return ws

    def check_hello(self, h):
        self.assertEqual((h.get("type"), h.get("mode"), h.get("server"), h.get("commands")),
                         ("hello", "live", "flockd", True), str(h)[:500])
        self.assertEqual(h.get("rate_hz"), 10, str(h)[:500])
        scene = h["scene"]
        self.assertEqual([dr["name"] for dr in scene["drones"]], DRONES)
        self.assertEqual([dr["radio"] for dr in scene["drones"]], [0, 0, 0, 1, 1, 1])
        self.assertEqual([o["name"] for o in scene["arena"]["obstacles"]], OBSTACLES)
        self.assertLessEqual(len(scene["vc_path"]), 400)

    def check_frame(self, f):
        self.assertEqual(f["type"], "frame")
        self.assertEqual([dr["name"] for dr in f["drones"]], DRONES, str(f)[:500])
        for dr in f["drones"]:
            for k in ("p", "ref", "role", "link", "radio"):
                self.assertIn(k, dr, str(dr))

    def fresh_client_gets_frames(self, what):
        with_status = self.d.status()["t"]
        ws = self.opened()
        self.check_hello(ws.hello)
        f1 = ws.next_of("frame", scaled(2.0), newer_than=with_status)
        f2 = ws.next_of("frame", scaled(2.0), newer_than=f1["t"])
        self.check_frame(f2)
        ws.close()
        hil.log("%s: a fresh client got frames t = %.2f, %.2f" % (what, f1["t"], f2["t"]))

    # --- the phases ---

    def start_never_reader(self):
        self.phase("a client that never reads")
        before = self.web_clients()
        # The smallest receive buffer the kernel allows: the server's writes fill it (and its
        # own send buffer) within seconds, then they stall.
        ws = self.ws(rcvbuf=1024)
        ws.send_raw(ws.request_bytes())
        self.wait_clients(lambda n: n == before + 1, scaled(3.0), "the never-reader counted")
        return ws, time.monotonic()

    def fifty_clients(self):
        self.phase("50 clients")
        before = self.web_clients()
        clients = []
        for _ in range(50):
            clients.append(self.opened())
        for ws in clients:
            self.check_hello(ws.hello)
        s = self.d.status()
        self.assertEqual(s["web"]["clients"], before + 50, json.dumps(s["web"]))
        t_all = s["t"]
        got = []
        for i, ws in enumerate(clients):
            try:
                f1 = ws.next_of("frame", scaled(3.0), newer_than=t_all)
                f2 = ws.next_of("frame", scaled(3.0), newer_than=f1["t"])
            except (WsTimeout, WsClosed) as e:
                self.fail("client %d of 50: no frame after t = %.2f: %s" % (i, t_all, e))
            self.check_frame(f2)
            got.append(f2["t"])
        hil.log("50 clients: each got frames newer than t = %.2f (up to %.2f)" %
                (t_all, max(got)))
        for i, ws in enumerate(clients):
            if i % 2:
                ws.close(abort=True)
            else:
                ws.send_frame(0x8, struct.pack("!H", 1000))
                kind, code = ws.wait_closed(scaled(3.0))
                self.assertEqual((kind, code), ("close", 1000), "the closing handshake")
                ws.close()
        self.wait_clients(lambda n: n == before, scaled(5.0), "the 50 clients gone")

    def protocol_messages(self):
        self.phase("messages over /ws")
        ws = self.opened()
        ws.send_frame(0x1, b"not json")
        m = ws.next_of("reply", scaled(2.0))
        self.assertEqual((m["ok"], m["error"]["code"]), (False, "bad_request"), m)
        ws.send_json({"id": 7, "cmd": 5})
        m = ws.reply_to(7, scaled(2.0))
        self.assertEqual((m["ok"], m["error"]["code"]), (False, "bad_request"), m)
        for req in ({"id": 8, "cmd": "land"}, {"id": 9, "cmd": "land", "token": "0" * 32},
                    {"id": 10, "cmd": "land", "token": self.token.upper() + "0"}):
            ws.send_json(req)
            m = ws.reply_to(req["id"], scaled(2.0))
            self.assertEqual((m["ok"], m["error"]["code"]), (False, "forbidden"),
                             "%s: %s" % (req, m))
        ws.send_json({"id": 11, "cmd": "status", "token": self.token})
        m = ws.reply_to(11, scaled(2.0))
        self.assertTrue(m["ok"], m)
        self.assertEqual(m["result"]["state"], "flying", str(m)[:300])
        self.assertEqual(self.d.status()["state"], "flying", "a refused land changed the state")
        # The 64 KiB limit, at its edge: a message of exactly 65536 bytes is answered ...
        head = b'{"id":12,"cmd":"land","pad":"'
        edge = head + b"x" * (65536 - len(head) - 2) + b'"}'
        self.assertEqual(len(edge), 65536)
        ws.send_frame(0x1, edge)
        m = ws.reply_to(12, scaled(2.0))
        self.assertEqual(m["error"]["code"], "forbidden", m)
        ws.close()
        # ... one byte more closes the connection with 1009.
        ws = self.opened()
        ws.send_frame(0x1, edge[:-2] + b'x"}')
        kind, code = ws.wait_closed(scaled(3.0))
        self.assertIn((kind, code), (("close", TOO_BIG), ("eof", None)), "a 65537-byte message")
        ws.close()

    def malformed_frames(self):
        self.phase("malformed frames")
        big = b"x" * 200
        cases = [
            ("an unmasked client frame", encode_frame(0x1, b'{"cmd":"status"}', mask=False),
             (PROTOCOL_ERROR,)),
            ("reserved opcode 3", encode_frame(0x3, b"abc"), (PROTOCOL_ERROR,)),
            ("reserved control opcode 0xB", encode_frame(0xB, b""), (PROTOCOL_ERROR,)),
            ("RSV1 without an extension", encode_frame(0x1, b"{}", rsv=4), (PROTOCOL_ERROR,)),
            ("RSV2 and RSV3", encode_frame(0x1, b"{}", rsv=3), (PROTOCOL_ERROR,)),
            ("a text frame of invalid UTF-8", encode_frame(0x1, b'{"cmd":"\xff\xfe\xc3"}'),
             (INVALID_PAYLOAD,)),
            ("a fragmented ping", encode_frame(0x9, b"ab", fin=False) +
             encode_frame(0x0, b"cd"), (PROTOCOL_ERROR,)),
            ("a 200-byte ping", encode_frame(0x9, big), (PROTOCOL_ERROR,)),
            ("a continuation with no message", encode_frame(0x0, b"{}"), (PROTOCOL_ERROR,)),
        ]
        for name, data, codes in cases:
            ws = self.opened()
            t0 = time.monotonic()
            ws.send_raw(data)
            try:
                kind, code = ws.wait_closed(scaled(3.0))
            except WsTimeout:
                self.fail("%s: the server kept the connection open %.1f s" %
                          (name, scaled(3.0)))
            took = time.monotonic() - t0
            hil.log("%s: %s %s after %.0f ms" % (name, kind, code or "", took * 1000))
            if kind == "close":
                self.assertIn(code, codes, "%s: close code %s" % (name, code))
                self.assertTrue(ws.tcp_closed_after_close,
                                "%s: the TCP connection stayed open after the close" % name)
            ws.close()
        self.fresh_client_gets_frames("after the malformed frames")

    def malformed_upgrades(self):
        self.phase("malformed upgrades")
        pad = "X-Pad: " + "a" * 100_000
        cases = [
            ("no Sec-WebSocket-Key", dict(key=None)),
            ("Sec-WebSocket-Version 8", dict(version="8")),
            ("Sec-WebSocket-Version 14", dict(version="14")),
            ("a 100 kB header", dict(extra=[pad])),
            ("an upgrade at /other", dict(path="/other")),
            ("an upgrade at /ws/../etc", dict(path="/ws/../etc/passwd")),
            ("garbage", None),
        ]
        for name, kw in cases:
            ws = self.ws()
            t0 = time.monotonic()
            data = (os.urandom(64) + b"\r\n\r\n\x00\xff" * 10) if kw is None else \
                ws.request_bytes(**kw)
            try:
                ws.send_raw(data)
            except (BrokenPipeError, ConnectionResetError):
                pass  # closed before it took it all (the 100 kB header): fine
            try:
                status, headers, _ = ws.read_response(scaled(3.0))
            except WsTimeout:
                self.fail("%s: no answer and not closed within %.1f s" % (name, scaled(3.0)))
            took = time.monotonic() - t0
            hil.log("%s: %s after %.0f ms" % (name, status or "closed", took * 1000))
            self.assertNotEqual(status, 101, "%s: upgraded: %s" % (name, headers))
            if status is not None:
                self.assertTrue(400 <= status < 500, "%s: HTTP %s" % (name, status))
                if kw and kw.get("version"):
                    # RFC 6455 4.4: the versions the server speaks
                    self.assertIn(status, (400, 426), name)
                    if status == 426:
                        self.assertEqual(headers.get("sec-websocket-version"), "13", headers)
                if kw and kw.get("path") == "/other":
                    self.assertEqual(status, 404, name)
            ws.close()
        # Plain HTTP: the page at /, a 404 elsewhere.
        ws = self.ws()
        ws.send_raw(ws.request_bytes("/", upgrade=False, extra=["Connection: close"]))
        status, headers, _ = ws.read_response(scaled(3.0))
        self.assertEqual(status, 200, "GET /: %s %s" % (status, headers))
        self.assertIn("text/html", headers.get("content-type", ""), headers)
        ws.close()
        ws = self.ws()
        ws.send_raw(ws.request_bytes("/nothing-here", upgrade=False, extra=["Connection: close"]))
        status, headers, _ = ws.read_response(scaled(3.0))
        self.assertEqual(status, 404, "GET /nothing-here: %s %s" % (status, headers))
        ws.close()
        self.fresh_client_gets_frames("after the malformed upgrades")

    def huge_message(self, fragmented):
        name = "a 16 MB message" + (" in 64 KB fragments" if fragmented else " in one frame")
        self.phase(name)
        total = 16 * MIB
        chunk = b'{"cmd":"status","pad":"' + b"x" * (64 * 1024 - 24)
        ws = self.opened()
        pid = self.d.pid
        peak_reset = reset_peak_rss(pid)
        rss0 = proc_status(pid, "VmRSS")
        hwm0 = proc_status(pid, "VmHWM")
        t0 = time.monotonic()
        if fragmented:
            pending = encode_frame(0x1, chunk, fin=False)
        else:
            key = os.urandom(4)  # the header announces 16 MB; the payload follows in chunks
            pending = frame_header(0x1, total, key)
        sent_payload = 0
        closed = None
        deadline = t0 + scaled(5.0)
        ws.sock.setblocking(False)
        try:
            while closed is None and time.monotonic() < deadline:
                r, w, _ = select.select([ws.sock], [ws.sock] if pending or sent_payload < total
                                        else [], [], 0.05)
                if r:
                    try:
                        data = ws.sock.recv(1 << 18)
                    except (ConnectionResetError, BrokenPipeError):
                        data = b""
                    except BlockingIOError:
                        data = None
                    if data == b"":
                        closed = ("eof", None)
                        break
                    if data:
                        ws.buf += data
                        closed = self._close_in_buffer(ws)
                        if closed:
                            break
                if w:
                    if not pending and sent_payload < total:
                        n = min(len(chunk), total - sent_payload)
                        if fragmented:
                            pending = encode_frame(0x0, chunk[:n], fin=sent_payload + n >= total)
                        else:
                            pending = mask_bytes(chunk[:n], key, sent_payload)
                        sent_payload += n
                    try:
                        k = ws.sock.send(pending)
                        pending = pending[k:]
                    except BlockingIOError:
                        pass
                    except (BrokenPipeError, ConnectionResetError):
                        closed = ("eof", None)
                        break
        finally:
            ws.sock.setblocking(True)
        took = time.monotonic() - t0
        rss1 = proc_status(pid, "VmRSS")
        hwm1 = proc_status(pid, "VmHWM")
        hil.log("%s: %s %s after %.0f ms, %.1f MB of payload handed to the kernel; server RSS "
                "%.1f -> %.1f MB, peak %.1f -> %.1f MB (peak reset: %s)" %
                (name, *(closed or ("still open", "")), took * 1000, sent_payload / MIB,
                 rss0 / MIB, rss1 / MIB, hwm0 / MIB, hwm1 / MIB, peak_reset))
        self.assertIsNotNone(closed, "%s: still open after %.1f s (%.1f MB sent)" %
                             (name, scaled(5.0), sent_payload / MIB))
        if closed[0] == "close":
            self.assertEqual(closed[1], TOO_BIG, "%s: close code" % name)
        self.assertLess(took, scaled(2.0), "%s: closed only after %.1f s" % (name, took))
        base = rss0 if peak_reset else max(rss0, hwm0)
        self.assertLess(hwm1 - base, PEAK_BOUND,
                        "%s: the server's peak RSS grew by %.1f MB" % (name, (hwm1 - base) / MIB))
        ws.close()

    @staticmethod
    def _close_in_buffer(ws):
        """A close frame among the bytes read so far: ('close', code); data frames dropped."""
        while True:
            f = ws.parse_frame()
            if f is None:
                return None
            if f[2] == 0x8:
                payload = f[3]
                return "close", struct.unpack("!H", payload[:2])[0] if len(payload) >= 2 else None

    def never_reader_dropped(self, ws, since):
        self.phase("the never-reader dropped")
        # It has not read for 10 s at least ...
        wait = since + 10.0 - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        # ... and the server drops it: no web client left but it (everyone else has left).
        self.wait_clients(lambda n: n == 0, scaled(20.0),
                          "the never-reading client dropped (web.clients 0)")
        hil.log("never-reader dropped %.1f s after it connected" % (time.monotonic() - since))
        # Its TCP connection is closed, not kept: what was queued, then EOF (or a reset).
        ws.buf = b""
        self.assertTrue(ws.wait_eof(time.monotonic() + scaled(5.0)),
                        "the server forgot the never-reader but kept its connection open")

    def test_web_abuse(self):
        d = self.d
        self.fly_to(d, "flying")
        # A first client comes and goes before the baseline (one-time allocations).
        self.fresh_client_gets_frames("warm-up")
        self.wait_clients(lambda n: n == 0, scaled(3.0), "no web client")
        time.sleep(0.5)
        rss_before = proc_status(d.pid, "VmRSS")
        stream_before = d.status()["stream"]
        t_before = time.monotonic()
        hil.log("baseline: VmRSS %.1f MB, %s" % (rss_before / MIB, json.dumps(stream_before)))
        self.start_probe()

        never, since = self.start_never_reader()
        self.fifty_clients()
        self.protocol_messages()
        self.malformed_frames()
        self.malformed_upgrades()
        self.huge_message(fragmented=False)
        self.huge_message(fragmented=True)
        self.never_reader_dropped(never, since)
        never.close()
        self.fresh_client_gets_frames("after all the abuse")
        self.wait_clients(lambda n: n == 0, scaled(3.0), "no web client")

        self.phase("the end")
        s = d.status()
        self.assertTrue(d.running(), "flockd exited" + d.tail())
        self.assertIn(s["state"], ("flying", "holding"), s["state"])
        for dr in s["drones"]:
            self.assertEqual((dr["role"], dr["link"]), ("member", "ok"), json.dumps(dr))
        time.sleep(1.0)  # what the last connections freed
        rss_after = proc_status(d.pid, "VmRSS")
        stream = d.status()["stream"]
        elapsed = time.monotonic() - t_before
        ran = stream["ticks"] - stream_before["ticks"]
        hil.log("after %.1f s of abuse: VmRSS %.1f -> %.1f MB (bound +%.0f MB%s); %d ticks ran "
                "of %d due, lateness %s" %
                (elapsed, rss_before / MIB, rss_after / MIB, RSS_BOUND / MIB,
                 ", ASan" if ASAN else "", ran, int(elapsed * stream["rate_hz"]),
                 json.dumps(stream["lateness_ms"])))
        self.assertLess(rss_after - rss_before, RSS_BOUND,
                        "VmRSS grew by %.1f MB" % ((rss_after - rss_before) / MIB))
        # The floor every HIL test holds (docs/testing.md, test_socket_abuse.py): no tick
        # held up anywhere near the firmware's 0.5 s setpoint watchdog.
        self.assertLess(stream["lateness_ms"]["max"], 500.0, json.dumps(stream))
        self.assertGreaterEqual(ran, 0.5 * elapsed * stream["rate_hz"] - 5,
                                "ticks skipped: %s" % json.dumps(stream))
        self.probe.finish()
        self.assertIsNone(self.probe.error, self.probe.error)
        hil.log("control socket: %d status replies, slowest %.1f ms (phase %s)" %
                (self.probe.count, self.probe.worst * 1000, self.probe.worst_at))
        self.assertGreater(self.probe.count, 40)
        self.assertLess(self.probe.worst, scaled(0.2), "status took %.1f ms in phase %s" %
                        (self.probe.worst * 1000, self.probe.worst_at))
        d.ctl("estop")
        d.signal(signal.SIGTERM)
        self.assertExit(d, 0, scaled(5.0), "SIGTERM after the abuse")


if __name__ == "__main__":
    hil.main()
