"""The figures of `antiswing paper`: damping maps (Figs. 6, 8), rule table, maneuvers (Figs. 13-15)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

from antiswing.control.fuzzy import LABELS  # noqa: E402

DPI = 80


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def damping_map_figure(dmap, paper_point, path: Path, title: str) -> Path:
    """ζ over (τdel/T, Kdel); unstable points blank; our maximum and the paper's marked."""
    fig, ax = plt.subplots(figsize=(6.0, 4.2))
    zeta = np.ma.masked_invalid(np.clip(dmap.zeta, 0.0, None))
    mesh = ax.pcolormesh(dmap.tau_del, dmap.k_del, zeta, shading="auto", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="damping ratio ζ (dominant pair)")
    best, k_best, tau_best = dmap.maximum()
    ax.plot(tau_best, k_best, "w*", ms=12, label=f"max ζ = {best:.3f} (this code)")
    ax.plot(paper_point[1], paper_point[0], "rx", ms=10, mew=2,
            label=f"paper: Kdel = {paper_point[0]:g}, τ/T = {paper_point[1]:g}")
    ax.set_xlabel("τdel / T")
    ax.set_ylabel("Kdel")
    ax.set_title(title + " (blank: unstable)")
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)


def rule_table_figure(table, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.axis("off")
    cells = [[f"{LABELS[k]} ({table.degree[i, j]:.2f})" for j, k in enumerate(row)]
             for i, row in enumerate(table.labels)]
    tab = ax.table(cellText=cells, rowLabels=[f"φ {lab}" for lab in LABELS],
                   colLabels=[f"φ' {lab}" for lab in LABELS], loc="center", cellLoc="center")
    tab.auto_set_font_size(False)
    tab.set_fontsize(7)
    tab.scale(1.0, 1.3)
    colors = plt.get_cmap("coolwarm")
    for (i, j), cell in tab.get_celld().items():
        if i > 0 and j >= 0:
            cell.set_facecolor(colors((table.labels[i - 1, j]) / 6.0 * 0.8 + 0.1))
    ax.set_title("Generated fuzzy rules (rows φ, columns φ' = dφ/dτ; label and degree)", fontsize=9)
    return _save(fig, path)


STYLES = {"fuzzy+fc": ("-", "fuzzy with friction compensation"),
          "fuzzy": ("--", "fuzzy without friction compensation"),
          "delay+fc": ("-.", "delay with friction compensation")}


def maneuver_figure(name: str, results, path: Path) -> Path:
    """Trolley, rotation, in-plane and out-of-plane swing of each run plus the reference."""
    fig, axes = plt.subplots(2, 2, figsize=(8.0, 5.6), sharex=True)
    panels = [("x", 100.0, "x [cm]", "x_ref"), ("gamma", np.degrees(1.0), "γ [deg]", "gamma_ref"),
              ("phi", np.degrees(1.0), "φ in-plane [deg]", None),
              ("theta", np.degrees(1.0), "θ out-of-plane [deg]", None)]
    for ax, (column, scale, label, ref) in zip(axes.flat, panels):
        for result in results:
            style, legend = STYLES.get(result.controller, ("-", result.controller))
            ax.plot(result.columns["t"], result.columns[column] * scale, style, lw=1.2,
                    label=legend)
        if ref:
            first = results[0].columns
            ax.plot(first["t"], first[ref] * scale, ":", color="k", lw=1.2, label="reference")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"{name} maneuver on the simulated crane (paper friction 40, 42)", fontsize=10)
    return _save(fig, path)


def tuning_figure(curves: dict, path: Path) -> Path:
    """In-plane swing of the untuned and tuned fuzzy controllers on the linear model."""
    fig, ax = plt.subplots(figsize=(6.0, 3.2))
    for label, (tau, phi) in curves.items():
        ax.plot(tau, np.degrees(phi), label=label)
    ax.set_xlabel("τ = t / T")
    ax.set_ylabel("φ [deg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Fuzzy tuning: transfer of 0.83 L on the linear model", fontsize=9)
    return _save(fig, path)
