"""Cusick drape coefficient of every library fabric, and the DC-vs-bending-length trend (Feng set).

Prints one line per fabric (DC %, nodes, bending length, runtime) and the Spearman rank
correlation of DC with the mean bending length over the Feng et al. 2022 entries (fixed shear).
Run: .venv/bin/python bench/bench_lab_cusick.py [mesh size m, default 0.015] [name filter]
"""

from __future__ import annotations

import sys
import time

import numpy as np
from scipy.stats import spearmanr

from efabric.lab.cusick import cusick_test
from efabric.lab.library import library


def main() -> None:
    h = float(sys.argv[1]) if len(sys.argv) > 1 else 0.015
    pattern = sys.argv[2] if len(sys.argv) > 2 else ""
    feng_c, feng_dc = [], []
    print(f"mesh size {h} m")
    print(f"{'fabric':28s} {'DC %':>6s} {'nodes':>5s} {'c (cm)':>6s} {'conv':>5s} {'time s':>6s}")
    for name, fabric in library().items():
        if pattern not in name:
            continue
        c = float(np.sqrt(fabric.bending_length("warp") * fabric.bending_length("weft")))
        t0 = time.perf_counter()
        r = cusick_test(fabric.material(), h=h)
        dt = time.perf_counter() - t0
        print(f"{name:28s} {r.drape_coefficient:6.1f} {r.nodes:5d} {100 * c:6.2f} "
              f"{str(r.static_converged):>5s} {dt:6.1f}", flush=True)
        if fabric.category == "feng2022":
            feng_c.append(c)
            feng_dc.append(r.drape_coefficient)
    if len(feng_c) >= 3:
        rho = spearmanr(feng_c, feng_dc).statistic
        print(f"Feng fabrics: {len(feng_c)}, Spearman(DC, c) = {rho:.3f}, DC range "
              f"{min(feng_dc):.1f}-{max(feng_dc):.1f} %")


if __name__ == "__main__":
    main()
