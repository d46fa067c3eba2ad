#!/usr/bin/env python3
"""HIL 11: firmware parameters (docs/configuration.md, "Firmware parameters"), in real time.

configs/params.yaml: four drones on two dongles with firmware_params at the top level, in a
drone type and on one drone. `flockd --exit-when-done --report FILE`:

  test_params_written_read_back_and_flown: every drone's parameters are written and read
    back at connect (the report lists them: type, value written, value read back, where
    the setting came from), the Mellinger default is among them, and the flight completes.
  test_unknown_param_refuses_that_drone_only: cf3 (third in the list, on the second dongle)
    asks for a parameter its TOC does not have: it is refused with the reason, the other
    three fly the script and land, and the run still exits 0.
  test_check_config_names_the_mellinger_default: --check-config says what each drone gets.

Expected values are worked out by hand: 0.001, 0.45 and 0.03 are not floats, so what is
written and read back is the nearest float32 (0x3A83126F, 0x3EE66666, 0x3CF5C28F).
"""

import json
import subprocess

import hil
from hil import scaled

CONFIG = hil.config_path("params.yaml")

F32_0_001 = 0.0010000000474974513
F32_0_45 = 0.44999998807907104
F32_0_03 = 0.029999999329447746


def param(name, value, source, type_, on_air):
    return {"name": name, "value": value, "source": source, "type": type_,
            "written": on_air, "read_back": on_air, "verified": True}


STD_DEV = param("locSrv.extPosStdDev", 0.001, "all", "float32", F32_0_001)
MELLINGER = param("stabilizer.controller", 2, "full_state_default", "uint8", 2)


class FirmwareParamsTest(hil.HilTestCase):
    def fly(self, sets=()):
        d = self.daemon(CONFIG, args=["--exit-when-done"], report=True, sets=sets)
        self.assertExit(d, 0, scaled(60.0), "the script's end")
        return d, d.report()

    def test_params_written_read_back_and_flown(self):
        d, r = self.fly()
        self.assertTrue(r["completed"], r["final_state"])
        expected = {
            "cf1": [STD_DEV, MELLINGER],
            "cf2": [STD_DEV, param("ctrlMel.kp_xy", 0.5, "type", "float32", 0.5), MELLINGER],
            "cf3": [STD_DEV, MELLINGER],
            "cf4": [STD_DEV, param("ctrlMel.kp_xy", 0.45, "drone", "float32", F32_0_45),
                    param("ctrlMel.mass", 0.03, "drone", "float32", F32_0_03), MELLINGER],
        }
        fp = {p["drone"]: p for p in r["firmware_params"]}
        self.assertEqual(sorted(fp), ["cf1", "cf2", "cf3", "cf4"])
        for name, params in expected.items():
            self.assertEqual(fp[name], {"drone": name, "state": "verified", "params": params,
                                        "warnings": [], "refusal": None},
                             json.dumps(fp[name], indent=1))
        kinds = [e["kind"] for e in r["events"]]
        self.assertNotIn("refused", kinds)
        self.assertNotIn("controller_warning", kinds)
        self.assertEqual(kinds.count("landed"), 4)
        self.assertIn("cf4: firmware params written and read back: locSrv.extPosStdDev = 0.001, "
                      "ctrlMel.kp_xy = 0.45, ctrlMel.mass = 0.03, stabilizer.controller = 2",
                      d.stderr())

    def test_unknown_param_refuses_that_drone_only(self):
        d, r = self.fly(sets=["drones[2].firmware_params={ctrlMel.kp_xyz: 0.5}"])
        reason = "firmware_params: the drone's param TOC has no ctrlMel.kp_xyz (18 parameters)"
        self.assertTrue(r["completed"], r["final_state"])
        fp = {p["drone"]: p for p in r["firmware_params"]}
        self.assertEqual(fp["cf3"]["state"], "refused")
        self.assertEqual(fp["cf3"]["refusal"], reason)
        for name in ("cf1", "cf2", "cf4"):
            self.assertEqual(fp[name]["state"], "verified", json.dumps(fp[name]))
        refused = [e for e in r["events"] if e["kind"] == "refused"]
        self.assertEqual(refused, [{"t": refused[0]["t"], "kind": "refused", "drone": "cf3",
                                    "detail": reason + "; left out"}])
        landed = sorted(e["drone"] for e in r["events"] if e["kind"] == "landed")
        self.assertEqual(landed, ["cf1", "cf2", "cf4"])
        ready = [e for e in r["events"] if e["kind"] == "state" and e["to"] == "ready"]
        self.assertEqual(ready[0]["detail"], "3 of 4 drones answer (1 refused)")
        self.assertIn("cf3: refused: " + reason, d.stderr())

    def test_check_config_names_the_mellinger_default(self):
        p = subprocess.run([hil.FLOCKD, "--config", CONFIG, "--check-config"],
                           capture_output=True, text=True, timeout=scaled(10.0))
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("cf1: locSrv.extPosStdDev = 0.001 (all), stabilizer.controller = 2 "
                      "(Mellinger: the default for full_state setpoints)\n", p.stdout)
        self.assertIn("cf4: locSrv.extPosStdDev = 0.001 (all), ctrlMel.kp_xy = 0.45 (drone), "
                      "ctrlMel.mass = 0.03 (drone), stabilizer.controller = 2 (Mellinger: the "
                      "default for full_state setpoints)\n", p.stdout)


if __name__ == "__main__":
    hil.main()
