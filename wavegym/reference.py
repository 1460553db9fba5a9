"""Reference data of the Kobe University wave-basin experiment.

Source: Trimulyono, Hashimoto & Kawamura, "Experimental Validation of SPH for
Wave Generation and Propagation in Large Wave Tank" (the project's reference
paper).  Everything here is in SI units (m, s); the paper's millimetres are
converted on loading.

* :data:`KOBE` - the tank geometry, gauge positions and the test matrix;
* :func:`load_table5` - the paper's Table 5 (steady amplitude at the gauge:
  experiment, the paper's SPH, the paper's Biesel column).
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
from importlib import resources

from .probes import ELEVATION, PRESSURE, Probe

#: the paper's Table 3 numerics as a ``--numerics`` argument (the "paper" preset of wavegym.numerics)
PAPER_NUMERICS = "preset=paper"


@dataclass(frozen=True)
class KobeTank:
    """The Kobe University wave basin and the paper's test matrix.

    x is measured from the piston's rest face, z up from the bottom.  The box
    obstacle of the h = 0.6 m case is centred on the gauge (the paper reports
    the elevation "at the center of box"), so its upstream face is at
    ``obstacle_x0 = obstacle_center_x - obstacle_length / 2``.
    """

    length: float = 60.0
    width: float = 6.0
    max_depth: float = 1.5
    gauge_x: float = 24.6            # wave probe, from the piston at rest
    pressure_x: float = 24.6         # pressure sensor, same distance
    pressure_z: float = 0.0          # on the tank bottom
    periods: tuple[float, ...] = (1.95, 1.15)
    amplitudes: tuple[float, ...] = (0.0165, 0.0330, 0.0505)  # piston amplitude A = S/2
    depths: tuple[float, ...] = (1.1, 0.75, 0.4)
    obstacle_length: float = 0.5
    obstacle_height: float = 0.4
    obstacle_width: float = 5.25
    obstacle_center_x: float = 24.6
    obstacle_depth: float = 0.6      # still-water depth of the obstacle case
    obstacle_period: float = 1.15
    obstacle_amplitude: float = 0.0505
    paper_dp: float = 0.003          # the paper's particle size
    paper_duration: float = 45.0     # simulated time after settling (s)
    paper_settling: float = 5.0      # settling before the piston starts (s)

    @property
    def obstacle_x0(self) -> float:
        return self.obstacle_center_x - 0.5 * self.obstacle_length

    def cases(self) -> list[tuple[float, float, float]]:
        """The 18 regular-wave cases as (T, A, h), in the order of Table 5."""
        return [(T, A, h) for T in self.periods for A in self.amplitudes for h in self.depths]

    def probes(self) -> tuple[Probe, Probe]:
        """The gauge ("gauge", elevation) and the bottom pressure sensor ("pressure")."""
        return (
            Probe("gauge", ELEVATION, self.gauge_x),
            Probe("pressure", PRESSURE, self.pressure_x, self.pressure_z),
        )


KOBE = KobeTank()


@dataclass(frozen=True)
class Table5Row:
    """One row of the paper's Table 5, amplitudes in m (mean H/2 in the steady state)."""

    period: float                 # T (s)
    amplitude: float              # piston amplitude A (m)
    depth: float                  # h (m)
    h_over_lambda: float          # the paper's Table 2
    exp_amplitude: float          # measured (m)
    paper_sph_amplitude: float    # DualSPHysics, dp = 3 mm (m)
    paper_sph_error_pct: float
    paper_biesel_amplitude: float  # the paper's Biesel column (m)
    paper_biesel_error_pct: float

    @property
    def T(self) -> float:
        return self.period

    @property
    def A(self) -> float:
        return self.amplitude

    @property
    def h(self) -> float:
        return self.depth


_MM = 1e-3


def load_table5() -> list[Table5Row]:
    """The 18 rows of Table 5 shipped as ``wavegym/data/kobe_table5.csv``."""
    text = resources.files("wavegym").joinpath("data/kobe_table5.csv").read_text(encoding="utf-8")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    rows = []
    for rec in csv.DictReader(lines):
        rows.append(
            Table5Row(
                period=float(rec["T_s"]),
                amplitude=float(rec["A_mm"]) * _MM,
                depth=float(rec["h_m"]),
                h_over_lambda=float(rec["h_over_lambda"]),
                exp_amplitude=float(rec["exp_mm"]) * _MM,
                paper_sph_amplitude=float(rec["sph_mm"]) * _MM,
                paper_sph_error_pct=float(rec["sph_err_pct"]),
                paper_biesel_amplitude=float(rec["biesel_mm"]) * _MM,
                paper_biesel_error_pct=float(rec["biesel_err_pct"]),
            )
        )
    return rows


def table5_row(T: float, A: float, h: float, tol: float = 1e-6) -> Table5Row:
    """The Table 5 row of period T (s), piston amplitude A (m) and depth h (m)."""
    for row in load_table5():
        if abs(row.period - T) < tol and abs(row.amplitude - A) < tol and abs(row.depth - h) < tol:
            return row
    raise KeyError(f"no Table 5 row for T={T}, A={A}, h={h}")
