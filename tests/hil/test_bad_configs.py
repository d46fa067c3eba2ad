#!/usr/bin/env python3
"""HIL 6: configs with a mistake are refused before anything opens.

Every class of config error, each in its own file under configs/bad/: `--check-config`
exits 78 and names `file:line:col: key: reason` on stderr; a plain start exits 78 too,
with the same error, without creating the control socket (and, for a real-radio config,
without touching USB). A bad `--set` value names the `--set` argument instead of a file.
"""

import os
import re
import subprocess

import hil
from hil import scaled

BAD = os.path.join(hil.CONFIGS, "bad")

# file, line, column, key, a fragment of the reason
CASES = [
    ("syntax_error.yaml", 10, 1, None, "end of sequence flow not found"),
    ("unknown_key.yaml", 8, 3, "trajectory.max_sped", 'unknown key (did you mean "max_speed"?)'),
    ("wrong_type.yaml", 8, 14, "trajectory.max_speed", 'expected a number, got "fast"'),
    ("out_of_range.yaml", 3, 12, "stream.rate_hz", "must be in (0, 1000], got 2000"),
    ("duplicate_name.yaml", 6, 13, "drones[1].name", 'duplicate name "cf1"'),
    ("bad_uri.yaml", 6, 23, "drones[1].uri", "channel 200 out of range 0..125"),
    ("infeasible_formation.yaml", 9, 1, "formation", "infeasible for 3 drones"),
    ("script_fault_real_radio.yaml", 14, 14, "mission.script[1].drone",
     "simulated faults need the mock radio"),
]


class BadConfigTest(hil.HilTestCase):
    def run_flockd(self, argv, timeout):
        try:
            return subprocess.run([hil.FLOCKD] + argv, stdin=subprocess.DEVNULL,
                                  capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired as e:
            # subprocess.run has killed it.
            self.fail("flockd %s still running after %.1f s: it did not refuse the config\n%s" %
                      (" ".join(argv), timeout, e.stderr))

    def check_error(self, p, prefix, line, col, key, reason):
        self.assertEqual(p.returncode, hil.EX_CONFIG, "exit status\nstderr:\n" + p.stderr)
        first = p.stderr.splitlines()[0] if p.stderr else ""
        where = "%s:%d:%d: " % (prefix, line, col)
        self.assertTrue(first.startswith(where), "expected %r..., got:\n%s" % (where, p.stderr))
        rest = first[len(where):]
        if key is not None:
            self.assertTrue(rest.startswith(key + ": "), "key %s: %s" % (key, first))
        self.assertIn(reason, rest)
        self.assertRegex(p.stderr, r"flockd: 1 error in ")

    def test_each_error_class_exits_78_with_its_position(self):
        for name, line, col, key, reason in CASES:
            path = os.path.join(BAD, name)
            with self.subTest(config=name, mode="--check-config"):
                p = self.run_flockd(["--config", path, "--check-config"], scaled(10.0))
                self.check_error(p, path, line, col, key, reason)
                self.assertEqual(p.stdout, "")
            with self.subTest(config=name, mode="start"):
                sock = os.path.join(self.tmp, name + ".sock")
                p = self.run_flockd(["--config", path, "--set", "control.socket=" + sock],
                                    scaled(10.0))
                self.check_error(p, path, line, col, key, reason)
                self.assertFalse(os.path.exists(sock), "%s: the socket was created" % name)
                self.assertNotIn("listening", p.stderr)

    def test_bad_set_names_the_argument(self):
        sock = os.path.join(self.tmp, "set.sock")
        for extra in ([], ["--check-config"]):
            with self.subTest(args=extra):
                p = self.run_flockd(["--config", hil.config_path("flight3.yaml"),
                                     "--set", "control.socket=" + sock,
                                     "--set", "trajectory.max_speed=fast"] + extra,
                                    scaled(10.0))
                self.check_error(p, "--set trajectory.max_speed=fast", 1, 1,
                                 "trajectory.max_speed", 'expected a number, got "fast"')
                self.assertFalse(os.path.exists(sock))

    def test_several_errors_are_listed_at_once(self):
        # Two mistakes through --set on a good file: both reported, in one run.
        p = self.run_flockd(["--config", hil.config_path("flight3.yaml"),
                             "--set", "stream.rate_hz=5000", "--set", "mission.min_drones=9",
                             "--check-config"], scaled(10.0))
        self.assertEqual(p.returncode, hil.EX_CONFIG, p.stderr)
        errors = [l for l in p.stderr.splitlines() if re.match(r"^--set .+:1:1: ", l)]
        self.assertEqual(len(errors), 2, p.stderr)
        self.assertIn("stream.rate_hz", p.stderr)
        self.assertIn("mission.min_drones", p.stderr)
        self.assertIn("flockd: 2 errors in", p.stderr)

    def test_good_configs_pass(self):
        for name in ("flight3.yaml", "flight4_two_radios.yaml", "scripted.yaml"):
            with self.subTest(config=name):
                p = self.run_flockd(["--config", hil.config_path(name), "--check-config"],
                                    scaled(10.0))
                self.assertEqual(p.returncode, 0, p.stderr)
                self.assertIn(": ok (", p.stdout)


if __name__ == "__main__":
    hil.main()
