"""Shared helpers of the hardware-in-the-loop (HIL) tests.

The HIL tests run the real `flockd` binary on the mock radio in real time, with its control
socket in a temp dir, and drive it through the socket (raw JSON lines, `Client`) and through
the real `flockctl` (`Daemon.ctl`). Standard library only.

Environment (set by tests/hil/CMakeLists.txt; set them yourself to run a script by hand):

  FLOCKD_EXE      the flockd binary (default: flockd on PATH)
  FLOCKCTL_EXE    the flockctl binary (default: flockctl on PATH)
  FLOCKD_HIL_SLOW unset, empty or 0: timing thresholds as written; 1 (or yes/true/on): every
                  threshold times 3 (a sanitizer build); a number above 1: times that number.
                  Unset, FLOCKD_HIL_SLOW_DEFAULT (CMake sets it to 1 under FLOCKD_SANITIZE).
  FLOCKD_HIL_PRIORITY  stream.priority (SCHED_FIFO) of the socket-abuse test's daemon;
                  default 0: normal scheduling
  FLOCKD_HIL_KEEP 1: keep each test's temp dir (config, logs, report) instead of removing it

Every wait is bounded: `wait_for` polls with a deadline, every socket has a timeout, every
process is killed (SIGKILL) in the test's cleanup if it is still running, and dies with the
test process if that is killed (PR_SET_PDEATHSIG).
"""

import ctypes
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIGS = os.path.join(HERE, "configs")

FLOCKD = os.environ.get("FLOCKD_EXE") or shutil.which("flockd") or "flockd"
FLOCKCTL = os.environ.get("FLOCKCTL_EXE") or shutil.which("flockctl") or "flockctl"

EX_USAGE = 64
EX_UNAVAILABLE = 69
EX_CONFIG = 78


_PR_SET_PDEATHSIG = 1


def _die_with_parent():
    """In the child before exec: SIGKILL when the test process dies (e.g. ctest's timeout
    kills it), so that no flockd outlives its test."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def _slow_factor():
    raw = os.environ.get("FLOCKD_HIL_SLOW")
    if raw is None:  # CMake's default for this build (1 under FLOCKD_SANITIZE)
        raw = os.environ.get("FLOCKD_HIL_SLOW_DEFAULT", "")
    raw = raw.strip().lower()
    if raw in ("", "0", "no", "false", "off"):
        return 1.0
    if raw in ("1", "yes", "true", "on"):
        return 3.0
    try:
        return max(1.0, float(raw))
    except ValueError:
        return 3.0


SLOW = _slow_factor()
PRIORITY = int(os.environ.get("FLOCKD_HIL_PRIORITY", "0") or 0)


def scaled(seconds):
    """A timing threshold or deadline, stretched by FLOCKD_HIL_SLOW."""
    return seconds * SLOW


def config_path(name):
    return os.path.join(CONFIGS, name)


def log(message):
    """Progress on stderr (ctest shows it with --output-on-failure or -V)."""
    sys.stderr.write("[hil %.3f] %s\n" % (time.monotonic() % 1000, message))
    sys.stderr.flush()


# --- the JSON-lines client -------------------------------------------------------------------


class ConnectionClosed(Exception):
    pass


class Client:
    """One control connection: reads the hello, sends requests, matches replies by id.

    Events that arrive while waiting for a reply are kept in `events`. Every read has a
    deadline (`timeout` seconds by default); a timeout raises socket.timeout.
    """

    def __init__(self, path, timeout=5.0, read_hello=True):
        self.path = path
        self.timeout = timeout
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.buf = b""
        self.events = []
        self.next_id = 1
        try:
            self.sock.settimeout(timeout)
            self.sock.connect(path)
            self.hello = self.read_message() if read_hello else None
        except BaseException:
            self.sock.close()
            raise

    def close(self):
        try:
            self.sock.close()
        except OSError:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def send_raw(self, data):
        if isinstance(data, str):
            data = data.encode()
        self.sock.sendall(data)

    def send(self, obj):
        self.send_raw(json.dumps(obj) + "\n")

    def read_line(self, timeout=None):
        """The next line (bytes, without the newline). ConnectionClosed at EOF."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while b"\n" not in self.buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise socket.timeout("no complete line from flockd within %.2f s" %
                                     (self.timeout if timeout is None else timeout))
            self.sock.settimeout(left)
            try:
                chunk = self.sock.recv(65536)
            except ConnectionResetError:
                chunk = b""
            if not chunk:
                raise ConnectionClosed("flockd closed the connection")
            self.buf += chunk
        line, self.buf = self.buf.split(b"\n", 1)
        return line

    def read_message(self, timeout=None):
        while True:
            line = self.read_line(timeout).strip()
            if line:
                return json.loads(line)

    def request(self, cmd=None, timeout=None, **fields):
        """Sends {"id": n, "cmd": cmd, ...fields} and returns its reply (events are kept)."""
        rid = self.next_id
        self.next_id += 1
        req = {"id": rid}
        if cmd is not None:
            req["cmd"] = cmd
        req.update(fields)
        self.send(req)
        return self.reply_to(rid, timeout)

    def reply_to(self, rid, timeout=None):
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while True:
            m = self.read_message(max(0.001, deadline - time.monotonic()))
            if m.get("type") == "event":
                self.events.append(m)
            elif m.get("type") == "reply" and m.get("id") == rid:
                return m

    def ok(self, cmd, timeout=None, **fields):
        """request(), asserting ok; returns the result."""
        r = self.request(cmd, timeout=timeout, **fields)
        if not r.get("ok"):
            raise AssertionError("%s failed: %s" % (cmd, json.dumps(r)))
        return r["result"]

    def wait_event(self, predicate, timeout):
        """The first event (kept or new) that satisfies predicate, within timeout s."""
        for e in self.events:
            if predicate(e):
                return e
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            try:
                m = self.read_message(left)
            except socket.timeout:
                return None
            if m.get("type") == "event":
                self.events.append(m)
                if predicate(m):
                    return m


class StatusProbe(threading.Thread):
    """A well-behaved control-socket client on a thread: status every 50 ms, the slowest
    answer kept (and in which `phase` the test said it was), the last status kept."""

    def __init__(self, path):
        super().__init__(daemon=True)
        self.client = Client(path, timeout=scaled(2.0))
        self.stop = threading.Event()
        self.worst = 0.0
        self.worst_at = ""
        self.count = 0
        self.error = None
        self.phase = "start"
        self.last = None

    def run(self):
        try:
            while not self.stop.is_set():
                t = time.monotonic()
                self.last = self.client.ok("status")
                took = time.monotonic() - t
                self.count += 1
                if took > self.worst:
                    self.worst, self.worst_at = took, self.phase
                self.stop.wait(0.05)
        except Exception as e:  # noqa: BLE001 - reported by the test
            self.error = "%s: %r (phase %s)" % (type(e).__name__, e, self.phase)

    def finish(self):
        self.stop.set()
        self.join(timeout=scaled(5.0))
        self.client.close()


def min_separation(recording):
    """The closest any two drones were, on the recorded truth (px, py, pz), at any time."""
    by_t = {}
    with open(recording) as f:
        header = f.readline().strip().split(",")
        col = {k: i for i, k in enumerate(header)}
        for line in f:
            v = line.rstrip("\n").split(",")
            if v[col["who"]] == "vc" or not v[col["px"]]:
                continue
            by_t.setdefault(v[col["t"]], {})[v[col["who"]]] = tuple(
                float(v[col[k]]) for k in ("px", "py", "pz"))
    best = (float("inf"), None, None)
    for t, at in by_t.items():
        names = sorted(at)
        for i in range(len(names)):
            for j in range(i + 1, len(names)):
                d = math.dist(at[names[i]], at[names[j]])
                if d < best[0]:
                    best = (d, t, (names[i], names[j]))
    return best


def link_is(drone, health):
    """The drone's link health in status is `health` (ok, degraded, lost)."""
    return drone.get("link") == health


def drone_by_name(status, name):
    for d in status.get("drones") or []:
        if d.get("name") == name:
            return d
    raise AssertionError("no drone %s in status: %s" % (name, json.dumps(status)))


def radio_by_id(status, rid):
    for r in status.get("radios") or []:
        if r.get("id") == rid:
            return r
    raise AssertionError("no radio %s in status: %s" % (rid, json.dumps(status)))


# --- the daemon ----------------------------------------------------------------------------


def short_tempdir(prefix):
    """A temp dir whose control.sock path fits a UNIX socket address (107 bytes)."""
    base = tempfile.gettempdir()
    if len(base) > 60:
        base = "/tmp"
    return tempfile.mkdtemp(prefix=prefix, dir=base)


class Daemon:
    """One flockd process with its own temp dir (socket, stdout, stderr, report)."""

    def __init__(self, tmp, config, sets=(), args=(), name="flockd", socket_path=None,
                 report=False):
        self.tmp = tmp
        self.config = config
        self.name = name
        self.socket = socket_path or os.path.join(tmp, name + ".sock")
        self.report_path = os.path.join(tmp, name + "-report.json")
        self.stdout_path = os.path.join(tmp, name + ".stdout")
        self.stderr_path = os.path.join(tmp, name + ".stderr")
        self.argv = [FLOCKD, "--config", config, "--set", "control.socket=" + self.socket]
        for s in sets:
            self.argv += ["--set", s]
        self.argv += list(args)
        if report:
            self.argv += ["--report", self.report_path]
        self.proc = None
        self.returncode = None
        self.started_at = None

    def start(self):
        log("start: " + " ".join(self.argv))
        self._out = open(self.stdout_path, "wb")
        self._err = open(self.stderr_path, "wb")
        self.started_at = time.monotonic()
        self.proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=self._out,
                                     stderr=self._err, close_fds=True,
                                     preexec_fn=_die_with_parent)
        return self

    @property
    def pid(self):
        return self.proc.pid

    def running(self):
        return self.proc is not None and self.proc.poll() is None

    def signal(self, signo):
        if self.running():
            os.kill(self.proc.pid, signo)

    def wait(self, timeout):
        """The exit status, or None if still running after timeout s."""
        try:
            self.returncode = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None
        return self.returncode

    def kill(self):
        """SIGKILL if still running; idempotent. Never leaves the process behind."""
        if self.proc is None:
            return
        if self.proc.poll() is None:
            log("kill -9 %d (%s still running)" % (self.proc.pid, self.name))
            self.proc.kill()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        self.returncode = self.proc.returncode
        for f in (getattr(self, "_out", None), getattr(self, "_err", None)):
            if f:
                f.close()

    def stderr(self):
        try:
            with open(self.stderr_path, "rb") as f:
                return f.read().decode(errors="replace")
        except OSError:
            return ""

    def stdout(self):
        try:
            with open(self.stdout_path, "rb") as f:
                return f.read().decode(errors="replace")
        except OSError:
            return ""

    def tail(self, lines=40):
        text = self.stderr().splitlines()
        return "\n--- %s stderr (last %d of %d lines) ---\n%s\n---" % (
            self.name, min(lines, len(text)), len(text), "\n".join(text[-lines:]))

    def report(self):
        with open(self.report_path) as f:
            return json.load(f)

    # --- the socket ---

    def wait_socket(self, timeout=None):
        """Waits until the socket answers with a hello; fails if flockd exits first."""
        timeout = scaled(10.0) if timeout is None else timeout
        deadline = time.monotonic() + timeout
        last = None
        while time.monotonic() < deadline:
            if not self.running():
                raise AssertionError("flockd exited with %s before its socket was up%s" %
                                     (self.proc.returncode, self.tail()))
            if os.path.exists(self.socket):
                try:
                    with Client(self.socket, timeout=2.0) as c:
                        if c.hello and c.hello.get("type") == "hello":
                            return c.hello
                except (OSError, ConnectionClosed, ValueError) as e:
                    last = e
            time.sleep(0.02)
        raise AssertionError("flockd's socket %s not up within %.1f s (%s)%s" %
                             (self.socket, timeout, last, self.tail()))

    def client(self, timeout=5.0):
        return Client(self.socket, timeout=timeout)

    def status(self, client=None):
        if client is not None:
            return client.ok("status")
        with self.client() as c:
            return c.ok("status")

    def wait_for(self, predicate, timeout, what, client=None, period=0.02):
        """Polls status until predicate(status) holds; returns that status. Bounded."""
        own = client is None
        c = self.client() if own else client
        try:
            deadline = time.monotonic() + timeout
            s = None
            while True:
                if not self.running():
                    raise AssertionError("flockd exited (%s) while waiting for %s%s" %
                                         (self.proc.returncode, what, self.tail()))
                s = c.ok("status")
                if predicate(s):
                    return s
                if time.monotonic() >= deadline:
                    raise AssertionError(
                        "timed out after %.1f s waiting for %s; last status: state %s\n%s%s" %
                        (timeout, what, s.get("state"), json.dumps(s)[:3000], self.tail()))
                time.sleep(period)
        finally:
            if own:
                c.close()

    def wait_state(self, state, timeout, client=None):
        states = (state,) if isinstance(state, str) else tuple(state)
        return self.wait_for(lambda s: s.get("state") in states, timeout,
                             "state " + "/".join(states), client)

    # --- flockctl ---

    def ctl(self, *args, json_output=False, timeout=None, check=True):
        """Runs flockctl --socket SOCKET [--json] ARGS; returns the CompletedProcess."""
        argv = [FLOCKCTL, "--socket", self.socket]
        if json_output:
            argv.append("--json")
        argv += list(args)
        timeout = scaled(10.0) if timeout is None else timeout
        p = subprocess.run(argv, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                           timeout=timeout)
        if check and p.returncode != 0:
            raise AssertionError("%s exited %d\nstdout: %s\nstderr: %s%s" %
                                 (" ".join(argv), p.returncode, p.stdout, p.stderr, self.tail()))
        return p

    def ctl_json(self, *args, **kw):
        p = self.ctl(*args, json_output=True, **kw)
        return json.loads(p.stdout)


# --- the test case base ----------------------------------------------------------------------


class HilTestCase(unittest.TestCase):
    """A temp dir per test, daemons killed in cleanup, their stderr printed on failure."""

    maxDiff = None

    def setUp(self):
        self.tmp = short_tempdir("flockd-hil-")
        self.daemons = []
        self.procs = []
        self.t0 = time.monotonic()
        log("%s: temp dir %s" % (self.id(), self.tmp))
        if os.environ.get("FLOCKD_HIL_KEEP") != "1":
            self.addCleanup(shutil.rmtree, self.tmp, True)
        self.addCleanup(self._kill_all)

    def _kill_all(self):
        for p in self.procs:
            if p.poll() is None:
                p.kill()
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    pass
        for d in self.daemons:
            d.kill()
        # Their logs, for run() to print on failure: the temp dir goes next.
        self._dumped = [d.tail(80) for d in self.daemons if d.proc is not None]

    def run(self, result=None):
        if result is None:
            result = self.defaultTestResult()
        before = len(result.failures) + len(result.errors)
        super().run(result)
        if len(result.failures) + len(result.errors) > before:
            # The daemons' logs, gone with the temp dir otherwise (kept in memory by kill()).
            for d in getattr(self, "_dumped", []):
                sys.stderr.write(d)
            sys.stderr.flush()
        log("%s: %.1f s" % (self.id(), time.monotonic() - getattr(self, "t0", time.monotonic())))
        return result

    def daemon(self, config, sets=(), args=(), name="flockd", start=True, socket_path=None,
               report=False):
        d = Daemon(self.tmp, config, sets, args, name, socket_path, report)
        self.daemons.append(d)
        if start:
            d.start()
        return d

    def popen(self, argv, **kw):
        """A helper process (e.g. flockctl watch), killed in cleanup if still running."""
        p = subprocess.Popen(argv, preexec_fn=_die_with_parent, **kw)
        self.procs.append(p)
        return p

    def started(self, config, sets=(), args=(), ready_timeout=None, report=False):
        """A daemon started and in state ready (every drone answered)."""
        d = self.daemon(config, sets, args, report=report)
        d.wait_socket()
        d.wait_state("ready", scaled(8.0) if ready_timeout is None else ready_timeout)
        return d

    def fly_to(self, d, state, client=None):
        """From ready: takeoff, assemble, go as far as `state` (hovering, holding, flying)."""
        c = client
        d.ctl("takeoff")
        d.wait_state("hovering", scaled(6.0), c)
        if state == "hovering":
            return
        d.ctl("assemble")
        d.wait_state("holding", scaled(8.0), c)
        if state == "holding":
            return
        d.ctl("go")
        d.wait_state("flying", scaled(2.0), c)

    def assertExit(self, d, expected, timeout, what=""):
        code = d.wait(timeout)
        if code is None:
            self.fail("flockd still running %.1f s after %s%s" % (timeout, what, d.tail()))
        if isinstance(expected, int):
            expected = (expected,)
        if code not in expected:
            self.fail("flockd exited %s after %s, expected %s%s" % (code, what, expected, d.tail()))
        return code


def main():
    """unittest.main with verbose output; a script may name test classes or methods."""
    unittest.main(verbosity=2)
