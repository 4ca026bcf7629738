"""The thesis' published results, as printed, for the comparisons and the tests.

- :data:`THESIS_TABLE_8_3`: the controller comparison of ch. 8.7 (Table 8.3), which
  ``acrov compare`` prints beside our runs;
- :data:`THESIS_EXTENDED_L1_MARGINS` and :data:`THESIS_TABLE_6_1_NOMINAL`: the margins of the
  extended L1 example of ch. 6.4 (Tables 6.1-6.5);
- :data:`THESIS_APPENDIX_C_L1_CONDITION`: the L1 sufficient condition of App. C;
- :data:`THESIS_TABLE_8_1_NASF_GAINS`: the NASF gains of Table 8.1.

Numbers are stored as printed (or converted to SI units where a model says so); how close
ours must come is the tests' business.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

from pydantic import BaseModel, ConfigDict

__all__ = [
    "ThesisEntry",
    "THESIS_TABLE_8_3",
    "thesis_scenario",
    "PublishedMargins",
    "THESIS_EXTENDED_L1_MARGINS",
    "THESIS_TABLE_6_1_NOMINAL",
    "THESIS_APPENDIX_C_L1_CONDITION",
    "THESIS_TABLE_8_1_NASF_GAINS",
]


# --- Table 8.3: the controller comparison ------------------------------------------------------

class ThesisEntry(BaseModel):
    """One controller in one scenario of the thesis' Table 8.3, in SI units; None where blank.

    Recovery times are as printed (small impact first, then the large one); ``surfaced``
    is True where the table says "surfaces" instead of a depth overshoot.
    """

    model_config = ConfigDict(frozen=True)

    depth_settling_time_s: float | None = None
    pitch_settling_time_s: float | None = None
    depth_ss_max_error_m: float | None = None
    pitch_ss_max_error_rad: float | None = None
    depth_ss_rmse_m: float | None = None
    pitch_ss_rmse_rad: float | None = None
    rms_force_n: float | None = None
    input_noise_n: float | None = None
    depth_recovery_s: tuple[float, ...] = ()
    pitch_recovery_s: tuple[float, ...] = ()
    depth_max_overshoot_m: float | None = None
    pitch_max_overshoot_rad: float | None = None
    surfaced: bool | None = None


def _entry(settle: tuple[float, float], max_err: tuple[float, float], rmse: tuple[float, float], rms_force: float,
           noise: float | None = None) -> ThesisEntry:
    """A nominal or buoyancy entry from the table's units (s, cm / deg, N)."""
    return ThesisEntry(
        depth_settling_time_s=settle[0], pitch_settling_time_s=settle[1],
        depth_ss_max_error_m=max_err[0] / 100.0, pitch_ss_max_error_rad=math.radians(max_err[1]),
        depth_ss_rmse_m=rmse[0] / 100.0, pitch_ss_rmse_rad=math.radians(rmse[1]),
        rms_force_n=rms_force, input_noise_n=noise,
    )


def _impact_entry(depth_rec: tuple[float, ...], pitch_rec: tuple[float, ...], overshoot_cm: float | None,
                  pitch_overshoot_deg: float) -> ThesisEntry:
    """An impacts entry from the table's units (s, cm, deg); no overshoot means "surfaces"."""
    return ThesisEntry(
        depth_recovery_s=depth_rec, pitch_recovery_s=pitch_rec,
        depth_max_overshoot_m=None if overshoot_cm is None else overshoot_cm / 100.0,
        pitch_max_overshoot_rad=math.radians(pitch_overshoot_deg), surfaced=overshoot_cm is None,
    )


#: The thesis' Table 8.3: scenario -> controller -> entry.
THESIS_TABLE_8_3: dict[str, dict[str, ThesisEntry]] = {
    "nominal": {
        "pid": _entry((30, 5), (3.36, 2), (0.9, 0.4), 1.28, 0.4),
        "nasf": _entry((25, 7), (4.2, 3), (1.22, 0.81), 1.26, 0.1),
        "l1": _entry((28, 5), (9.2, 2.7), (2.7, 1), 1.24, 0.05),
        "l1_ext_pid": _entry((23, 5), (3.8, 3.8), (1.1, 1), 1.22, 0.2),
    },
    "buoyancy": {
        "pid": _entry((35, 5), (2.3, 2.8), (1.1, 0.57), 1.61),
        "nasf": _entry((35, 7), (6, 2.7), (1.54, 0.62), 1.45),
        "l1": _entry((35, 5), (9.2, 2.8), (2.8, 1.1), 1.51),
        "l1_ext_pid": _entry((23, 5), (3.9, 3.2), (1.2, 1.1), 1.5),
    },
    "impacts": {
        "pid": _impact_entry((10, 40), (5, 10), None, 40),
        "nasf": _impact_entry((8, 10), (4,), 15, 15),
        "l1": _impact_entry((4, 10), (4,), 12, 15),
        "l1_ext_pid": _impact_entry((5, 15), (5, 10), None, 35),
    },
}


def thesis_scenario(scenario: str) -> str | None:
    """The Table 8.3 scenario a scenario flies: its own name, or the part after a plant prefix.

    ``nominal`` -> ``nominal``; ``pool-nominal`` -> ``nominal`` (the thesis' experiment on the
    ``pool`` plant); a scenario the table does not have (``dam-scan``) -> None.
    """
    if scenario in THESIS_TABLE_8_3:
        return scenario
    for key in THESIS_TABLE_8_3:
        if scenario.endswith("-" + key):
            return key
    return None


# --- ch. 6.4: margins of the extended L1 example -----------------------------------------------

@dataclass(frozen=True, slots=True)
class PublishedMargins:
    """One published case of the extended L1 example: its design and the printed margins.

    Tables 6.2-6.5 print the phase margin to the degree and the gain margin to 0.1 dB
    (truncated, it seems: 7.96 dB reads 7.9); Table 6.1 prints 99.8 deg.
    """

    source: str
    gamma: float
    filter_pole_rad_s: float
    kp: float
    ki: float
    kd: float
    gain_margin_db: float
    phase_margin_deg: float


def _case(source: str, gamma: float, kp: float, ki: float, kd: float, gm_db: float, pm_deg: float) -> PublishedMargins:
    """A case of ch. 6.4, whose filter C(s) = a/(s+a) always has a = 1 rad/s."""
    return PublishedMargins(source, gamma, 1.0, kp, ki, kd, gm_db, pm_deg)


#: Every published case of ch. 6.4 (Tables 6.1-6.5), the PID-extended loop's margins.
THESIS_EXTENDED_L1_MARGINS: tuple[PublishedMargins, ...] = (
    _case("Table 6.1", 1e5, 3.0, 0.5, 0.2, 7.9, 99.8),
    _case("Table 6.2 KP 3", 1e5, 3.0, 0.5, 0.2, 7.9, 100.0),
    _case("Table 6.2 KP 15", 1e5, 15.0, 0.5, 0.2, 8.0, 101.0),
    _case("Table 6.2 KP 30", 1e5, 30.0, 0.5, 0.2, 8.1, 101.0),
    _case("Table 6.3 KI 0.5", 1e5, 3.0, 0.5, 0.2, 7.9, 100.0),
    _case("Table 6.3 KI 2.5", 1e5, 3.0, 2.5, 0.2, 7.9, 92.0),
    _case("Table 6.3 KI 5", 1e5, 3.0, 5.0, 0.2, 7.9, 84.0),
    _case("Table 6.4 KD 0.1", 1e5, 3.0, 0.5, 0.1, 6.9, 94.0),
    _case("Table 6.4 KD 0.2", 1e5, 3.0, 0.5, 0.2, 7.9, 100.0),
    _case("Table 6.4 KD 0.3", 1e5, 3.0, 0.5, 0.3, 9.1, 106.0),
    _case("Table 6.5 Gamma 5000", 5000.0, 15.0, 2.5, 0.2, 8.9, 101.0),
    _case("Table 6.5 Gamma 10000", 1e4, 15.0, 2.5, 0.2, 8.4, 101.0),
    _case("Table 6.5 Gamma 100000", 1e5, 15.0, 2.5, 0.2, 8.0, 101.0),
)

#: Table 6.1's nominal L1 loop (no PID extension), Gamma 1e5, a = 1: (gain margin [dB], phase margin [deg]).
THESIS_TABLE_6_1_NOMINAL: tuple[float, float] = (6.0, 90.0)


# --- App. C: the L1 sufficient condition -------------------------------------------------------

#: App. C's L1 condition of its design, printed to four decimals: field of our result -> value.
THESIS_APPENDIX_C_L1_CONDITION: Mapping[str, float] = MappingProxyType({
    "g_l1_norm": 0.0175,
    "bound": 0.0186,
    "rho_in": 0.2042,
    "rho_r": 3.2042,
    "L_rho_r": 25.7802,
})


# --- Table 8.1: the NASF gains -----------------------------------------------------------------

#: Table 8.1's NASF as printed: y_A = c0 e + c1 e_dot (eq. 4.11), gains per axis (depth, pitch).
THESIS_TABLE_8_1_NASF_GAINS: Mapping[str, float | tuple[float, ...]] = MappingProxyType({
    "c0": 0.3,
    "c1": 0.1,
    "kp": (1.0, 0.4),
    "ki": (0.042, 2.0),
    "kd": (1.0, 0.6),
})
