"""The figure of ``rotorlab validity``: linear vs nonlinear divergence against the offset."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rotorlab.experiments.validity import ValidityRow


def validity_figure(
    rows: list[ValidityRow], traces: dict[str, Any], out: Path, *, title: str
) -> Path:
    """Write ``validity.png``: divergence vs offset (with O(offset²)) and the x traces."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    offs = np.array([r.offset for r in rows])
    div = np.array([max(r.max_divergence_m, 1e-16) for r in rows])
    a1.loglog(offs, div, "o-", label="nonlinear vs linear")
    a1.loglog(offs, div[0] * (offs / offs[0]) ** 2, "k--", lw=0.8, label="O(offset²)")
    a1.set_xlabel(f"initial offset [{rows[0].unit}]")
    a1.set_ylabel("max position divergence [m]")
    a1.grid(alpha=0.3, which="both")
    a1.legend()
    t = traces["time"]
    for i, run_ in enumerate(traces["runs"]):
        a2.plot(t, run_["p_nonlinear"][:, 0], color=f"C{i}", lw=1.2, label=f"{run_['size']:g}")
        a2.plot(t, run_["p_linear"][:, 0], color=f"C{i}", lw=0.8, ls="--")
    a2.set_xlabel("time [s]")
    a2.set_ylabel("x [m] (solid nonlinear, dashed linear)")
    a2.grid(alpha=0.3)
    a2.legend(title="offset", fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out / "validity.png", dpi=110)
    plt.close(fig)
    return out / "validity.png"
