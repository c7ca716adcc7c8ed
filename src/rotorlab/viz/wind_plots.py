"""The figure of ``rotorlab wind``: a Dryden time history and its Welch spectra."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rotorlab.environment.wind import DrydenParams, dryden_psd

FloatArray = NDArray[np.float64]


def plot_samples(samples: FloatArray, h: float, p: DrydenParams, path: str) -> None:
    """Time history and Welch spectra against the forming filters (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.signal import welch

    fig, axes = plt.subplots(2, 1, figsize=(9, 7))
    t = np.arange(samples.shape[0]) * h
    n_show = min(samples.shape[0], round(60.0 / h))
    for i, ax in enumerate("uvw"):
        axes[0].plot(t[:n_show], samples[:n_show, i], lw=0.8, label=f"{ax}")
        f, pxx = welch(samples[:, i], fs=1.0 / h, nperseg=min(8192, samples.shape[0]))
        w = 2 * np.pi * f[1:]
        axes[1].loglog(w, pxx[1:] / (2 * np.pi), lw=0.8, color=f"C{i}", label=f"{ax} (Welch)")
        axes[1].loglog(w, dryden_psd(i, p, w), "--", color=f"C{i}", lw=1.0)
    axes[0].set_xlabel("time [s]")
    axes[0].set_ylabel("wind [m/s]")
    axes[0].legend()
    axes[1].set_xlabel("ω [rad/s]")
    axes[1].set_ylabel("PSD [(m/s)² s/rad] (dashed: forming filter)")
    axes[1].legend(fontsize=8)
    axes[1].grid(alpha=0.3, which="both")
    fig.suptitle(f"Dryden turbulence ({p.form}), σ = {[round(s, 3) for s in p.sigma_m_s]} m/s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
