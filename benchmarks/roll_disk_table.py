"""App. A.5's table, ours beside the thesis': every roll-disk scenario's ranges, and Fig. A.6.

Runs the six ``scenarios/roll-disk-*.toml`` (scenario 4 with and without the gyroscopic
torques), prints a markdown table of roll, pitch and yaw ranges, motor torques and speeds
(the one in ``docs/roll-disk.md``), and writes Fig. A.6 (roll for each disk) to
``runs/roll-disk/roll-by-disk.png``.

Run: ``.venv/bin/python benchmarks/roll_disk_table.py`` (about 10 s of CPU).
"""

from __future__ import annotations

import math
from pathlib import Path

from acrov_core.roll_disk import load_roll_disk_scenario, roll_disk_scenario_names, run_roll_disk_scenario
from acrov_core.roll_disk.figures import plot_roll_by_disk

THESIS = {  # App. A.5's text: roll and pitch ranges [deg]
    ("roll-disk-1", False): ("-4 .. +4.5", "-0.6 .. +0.6"),
    ("roll-disk-2", False): ("-1.7 .. +2.5", "-1.2 .. +1.3"),
    ("roll-disk-3", False): ("as in 2", "close to 0"),
    ("roll-disk-4-small", False): ("4 p-p", ""),
    ("roll-disk-4-small", True): ("4 p-p (shifted)", ""),
    ("roll-disk-4-big", False): ("-0.3 .. +0.3", ""),
    ("roll-disk-4-big", True): ("-1.8 .. +1.2", ""),
}


def _deg(a: dict[str, float]) -> str:
    return f"{math.degrees(a['min_rad']):+.3f} .. {math.degrees(a['max_rad']):+.3f}"


def main() -> None:
    order = ["roll-disk-1", "roll-disk-2", "roll-disk-3", "roll-disk-4-small", "roll-disk-4-medium", "roll-disk-4-big"]
    assert set(order) == set(roll_disk_scenario_names())
    print("| scenario | gyro | roll [deg] ours | thesis | pitch [deg] ours | thesis | yaw [deg] ours "
          "| motors 1-2 torque [mN m], top speed [rad/s] | motors 3-4 | disk top speed [rad/s], short of torque |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    by_disk = []
    for name in order:
        for run in run_roll_disk_scenario(load_roll_disk_scenario(name)):
            s = run.summary()
            m1, m3 = s["motors"][0], s["motors"][2]
            roll_t, pitch_t = THESIS.get((name, run.gyroscopic), ("", ""))
            print(f"| {name} | {'on' if run.gyroscopic else 'off'} | {_deg(s['roll'])} | {roll_t} | {_deg(s['pitch'])} "
                  f"| {pitch_t} | {_deg(s['yaw'])} "
                  f"| {1e3 * m1['torque_min_nm']:+.2f} .. {1e3 * m1['torque_max_nm']:+.2f}, {m1['speed_max_radps']:.0f} "
                  f"| {1e3 * m3['torque_min_nm']:+.2f} .. {1e3 * m3['torque_max_nm']:+.2f}, {m3['speed_max_radps']:.0f} "
                  f"| {s['disk']['speed_max_radps']:.0f}, {100 * s['disk']['saturation_fraction']:.1f} % |")
            if name.startswith("roll-disk-4") and not run.gyroscopic:
                by_disk.append(run)
    out = Path("runs") / "roll-disk"
    out.mkdir(parents=True, exist_ok=True)
    print(f"\nwrote {plot_roll_by_disk(by_disk, out / 'roll-by-disk.png', title='scenario 4: roll by disk (Fig. A.6)')}")


if __name__ == "__main__":
    main()
