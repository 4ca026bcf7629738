"""``acrov run roll-disk-N``: a roll-disk scenario's runs, their JSON summary and figures.

Parsing stays in :mod:`acrov_core.cli.run`; this prints. A scenario with one gyroscopic
setting prints one JSON object; scenario 4's two settings print a JSON array of two.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import UserError
from .figures import write_run_figures
from .runner import run_roll_disk_scenario
from .scenario import load_roll_disk_scenario

__all__ = ["run_roll_disk_cli"]


def run_roll_disk_cli(scenario: str, *, json_out: bool, out_dir: str, duration_s: float | None = None,
                      controller: str | None = None, plant: str | None = None, seed: int | None = None) -> int:
    """Run a roll-disk scenario, write its figures under ``out_dir``, print its summary.

    ``controller``, ``plant`` and ``seed`` are the AC-ROV's options: given, they are refused
    (the scenario names its own controller and vehicle, and its simulation has no noise).
    """
    for flag, value in (("--controller", controller), ("--plant", plant), ("--seed", seed)):
        if value is not None:
            raise UserError(f"{flag}: a roll-disk scenario flies its own vehicle and controller (its [controller] "
                            "and [vehicle] tables) with no sensor noise; drop the option")
    if duration_s is not None and not 0.0 < duration_s <= 3600.0:
        raise UserError(f"--duration: must be in (0, 3600] s, got {duration_s:g}")
    sc = load_roll_disk_scenario(scenario)
    runs = run_roll_disk_scenario(sc, duration_s=duration_s)
    out = Path(out_dir) / sc.name
    written = write_run_figures(runs, out)
    summaries = [r.summary() for r in runs]
    (out / "summary.json").write_text(json.dumps(summaries if len(summaries) > 1 else summaries[0], indent=2,
                                                 allow_nan=False) + "\n")
    if json_out:
        sys.stdout.write(json.dumps(summaries if len(summaries) > 1 else summaries[0], allow_nan=False) + "\n")
        return 0
    for s in summaries:
        deg = 180.0 / 3.141592653589793
        print(f"{s['scenario']} ({s['disk_size']} disk, gyroscopic torques {'on' if s['gyroscopic'] else 'off'})")
        for axis in ("roll", "pitch", "yaw"):
            a = s[axis]
            print(f"  {axis:5s} {a['min_rad'] * deg:+8.3f} .. {a['max_rad'] * deg:+8.3f} deg "
                  f"(peak to peak {a['peak_to_peak_rad'] * deg:.3f} deg)")
        for i, m in enumerate(s["motors"], start=1):
            print(f"  motor {i}: torque {m['torque_min_nm'] * 1e3:+.2f} .. {m['torque_max_nm'] * 1e3:+.2f} mN m, "
                  f"top speed {m['speed_max_radps']:.0f} rad/s")
        d = s["disk"]
        print(f"  disk: top speed {d['speed_max_radps']:.0f} rad/s, short of torque {100 * d['saturation_fraction']:.1f} %"
              " of the periods")
    print(f"wrote {', '.join(str(p) for p in written)}, {out / 'summary.json'}")
    return 0
