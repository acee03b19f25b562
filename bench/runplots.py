"""Plots of an evolution run: fitness curves, CIAO plot, master tournament (matplotlib, PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

TOURNAMENT_GEN = 1_000_000  # tournament contest seeds use generation numbers from here on


def _figure():  # noqa: ANN202 - matplotlib figure
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_plots(run_dir: Path, out: Path, *, points: int = 20, workers: int | None = None,
                tournament: bool = True) -> list[Path]:
    """fitness.png always; with `tournament`, ciao.png and master.png from re-run contests.

    The tournament samples up to `points` generations evenly and plays the best predator of
    each against the best prey of each (points^2 contests, in parallel, seeds derived from
    the run seed and the two generations). CIAO: current individual (row) against ancestral
    opponents (columns, earlier generations). Master tournament: each generation's best
    against the best of every sampled generation, averaged.
    """
    from sim.evolve.executors import LocalExecutor, envelopes_json
    from sim.evolve.ga import contest_seed
    from sim.evolve.run import stored_config
    from sim.evolve.store import RunStore, StoreError

    store = RunStore(run_dir)
    try:
        cfg, envs = stored_config(store)
        rows = store.summaries()
        if not rows:
            raise StoreError(f"{store.path}: no finished generation to plot")
        gens = np.array([g for g, _, _ in rows])
        best = {s: np.array([r[1]["best"][s] for r in rows]) for s in ("predator", "prey")}
        mean = {s: np.array([r[1]["mean"][s] for r in rows]) for s in ("predator", "prey")}
        sample = np.unique(np.linspace(0, len(rows) - 1, min(points, len(rows))).round().astype(int))
        champions = [(int(gens[i]), store.genome_xml(int(gens[i]), "predator", rows[i][1]["best_idx"]["predator"]),
                      store.genome_xml(int(gens[i]), "prey", rows[i][1]["best_idx"]["prey"])) for i in sample]
    finally:
        store.close()
    plt = _figure()
    files = []
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for s, colour in (("predator", "tab:red"), ("prey", "tab:blue")):
        ax.plot(gens, best[s], color=colour, label=f"{s} best")
        ax.plot(gens, mean[s], color=colour, alpha=0.45, linestyle="--", label=f"{s} mean")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness")
    ax.set_title(f"{run_dir.name}: fitness per generation")
    ax.legend()
    fig.tight_layout()
    path = out / "fitness.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    files.append(path)
    if not tournament:
        return files
    n = len(champions)
    from sim.genome.xmlio import parse_genome

    preds = [parse_genome(c[1]) for c in champions]
    preys = [parse_genome(c[2]) for c in champions]
    tasks = [(preds[i], preys[j], contest_seed(cfg.seed, TOURNAMENT_GEN + i, j)) for i in range(n) for j in range(n)]
    ex = LocalExecutor(cfg.contest, envelopes_json(envs), workers)
    try:
        outcomes = ex.run(tasks)
    finally:
        ex.close()
    pred = np.array([o[3] for o in outcomes]).reshape(n, n)  # predator of gen i vs prey of gen j
    prey = np.array([o[4] for o in outcomes]).reshape(n, n)
    labels = [str(c[0]) for c in champions]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    for ax, matrix, title in ((axes[0], pred, "predator of generation (row) vs ancestral prey"),
                              (axes[1], prey.T, "prey of generation (row) vs ancestral predators")):
        masked = np.ma.masked_where(np.triu(np.ones((n, n), bool)), matrix)  # current vs earlier opponents
        im = ax.imshow(masked, cmap="viridis", origin="lower")
        ax.set_title(title, fontsize=9)
        ax.set_xticks(range(n), labels, rotation=90, fontsize=7)
        ax.set_yticks(range(n), labels, fontsize=7)
        ax.set_xlabel("opponent's generation")
        ax.set_ylabel("generation")
        fig.colorbar(im, ax=ax, shrink=0.8, label="fitness")
    fig.suptitle("CIAO: current individual vs ancestral opponents")
    fig.tight_layout()
    path = out / "ciao.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    files.append(path)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    xs = [c[0] for c in champions]
    ax.plot(xs, pred.mean(1), "o-", color="tab:red", label="best predator vs all sampled prey")
    ax.plot(xs, prey.mean(0), "o-", color="tab:blue", label="best prey vs all sampled predators")
    ax.set_xlabel("generation")
    ax.set_ylabel("mean fitness in the tournament")
    ax.set_title("master tournament")
    ax.legend()
    fig.tight_layout()
    path = out / "master.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    files.append(path)
    return files
