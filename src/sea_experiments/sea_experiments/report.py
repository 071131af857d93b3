"""Run folders: one per experiment run, with the bag, a JSON summary, PNG plots
(matplotlib Agg) and a short markdown report.

    runs/<name>_<UTC stamp>/
        bag/                  rosbag2 bag (mcap) + bag.counts.json
        summary.json          every number of the run (machine-readable)
        bode_<case>.png       measured Z(jw) vs the analysis library's Z(jw), magnitude+phase
        stability_<i>.png     classified grid with the analysis bounds overlaid
        energy_<case>.png     observed port energy (and the passivity controller's work)
        energy_map_<i>.png    observed port energy of a map's least/most stable points
        report.md             what ran, the figures, where the files are
"""

from __future__ import annotations

import io
import json
import math
import re
import threading
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from sea_vsic_ros.analysis import (check_passivity, impedance, layout_delay,
                                   sampled_impedance_freqresp)
from sea_vsic_ros.core.energy_observer import EnergyObserver


def run_folder(root: str | Path, name: str) -> Path:
    stamp = time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())
    path = Path(root) / f'{name}_{stamp}'
    i = 1
    while path.exists():
        path = Path(root) / f'{name}_{stamp}_{i}'
        i += 1
    path.mkdir(parents=True)
    return path


def _slug(s: str) -> str:
    return re.sub(r'[^a-z0-9]+', '_', s.lower()).strip('_') or 'case'


def _plt():
    # lazy: matplotlib loads only when a figure is drawn
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt   # lazy: as above, after the backend is chosen
    return plt


def warm_up() -> threading.Thread:
    """Start loading matplotlib (Agg, pyplot) and drawing one throwaway figure in a
    thread of its own, and return the thread: about a second of imports, font loading
    and first drawing that an experiment process can spend while it only waits for a
    run. Join it before the first plot: pyplot is not thread-safe, so nothing of it
    runs in two threads at once."""
    def work():
        plt = _plt()
        fig, ax = plt.subplots(figsize=(2, 2))
        sc = ax.scatter([1.0, 10.0], [1.0, 10.0], c=[0.9, 1.0], cmap='viridis_r')
        ax.loglog([1.0, 10.0], [1.0, 10.0], 'C0-', label='warm-up')
        fig.colorbar(sc, ax=[ax])
        ax.legend(fontsize=8)
        ax.set_title('warm-up', fontsize=9)
        fig.savefig(io.BytesIO(), format='png', dpi=20)
        plt.close(fig)
    thread = threading.Thread(target=work, name='plot-warm-up', daemon=True)
    thread.start()
    return thread


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return f if math.isfinite(f) else None
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, complex):
        return {'re': o.real, 'im': o.imag}
    return o


#: the layout whose delay the guard judges, per backend: over ROS the controller runs in
#: its own process and cannot tell which plant answers it ('any'); the batch simulator
#: stands for the composed cycle
GUARD_LAYOUT = {'ros': 'any', 'batch': 'composed'}


def guard_summary(cfg, layout: str) -> dict:
    """The guard's view of the set under test, as the guard computes it (the analysis
    library's ``check_passivity`` with the config's model at the layout's delay, with the
    sampled shortage): its verdict and margin, the sampled shortage of passivity
    ``-min Re Z1`` [Nms/rad] and the declared dissipation it is compared with."""
    d = layout_delay(layout)
    res = check_passivity(cfg, model=cfg.passivity_model, delay_samples=d,
                          with_shortage=True)
    return {'model': cfg.passivity_model, 'mode': cfg.passivity_guard,
            'rate_hz': cfg.loop.rate_hz, 'layout': layout, 'delay_samples': d,
            'passive': bool(res.passive), 'margin': float(res.margin),
            'violated': res.violated,
            'shortage_nms_per_rad': None if res.shortage is None else float(res.shortage),
            'shortage_frequency_rad_s': res.shortage_frequency,
            'dissipation_nms_per_rad': float(cfg.passivity_dissipation)}


def guard_line(label: str, g: dict) -> str:
    """One markdown line of :func:`guard_summary`: margin and shortage side by side."""
    short = ('undefined (discrete loop unstable)' if g['shortage_nms_per_rad'] is None
             else f'{g["shortage_nms_per_rad"]:.4g} Nms/rad')
    return (f'- {label}: guard ({g["model"]} model, {g["mode"]}) '
            f'{"admits" if g["passive"] else "refuses"} the set, margin {g["margin"]:.4g}; '
            f'sampled shortage of passivity {short} at {g["rate_hz"]:g} Hz, delay '
            f'{g["delay_samples"]} ({g["layout"]}); declared dissipation '
            f'{g["dissipation_nms_per_rad"]:.4g} Nms/rad')


def write_summary(folder: Path, summary: dict) -> Path:
    p = Path(folder) / 'summary.json'
    p.write_text(json.dumps(_jsonable(summary), indent=2))
    return p


def plot_bode(folder: Path, result, title: str = '') -> Path:
    """Measured points (with fit quality) vs the sampled and continuous model curves."""
    plt = _plt()
    w = np.asarray(result.omega)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    wd = np.geomspace(w.min() / 1.5, w.max() * 1.5, 300)
    cfg = getattr(result, 'cfg', None)
    if cfg is not None:
        zs = sampled_impedance_freqresp(cfg, wd, cfg.loop.period, 0)
        zc = impedance(cfg).freqresp(wd)
        ax1.loglog(wd, np.abs(zs), 'C0-', label=f'analysis Z1(jw), sampled {cfg.loop.rate_hz:g} Hz')
        ax1.loglog(wd, np.abs(zc), 'C1--', label='analysis Z(jw), continuous')
        ax2.semilogx(wd, np.degrees(np.angle(zs)), 'C0-')
        ax2.semilogx(wd, np.degrees(np.angle(zc)), 'C1--')
    sc = ax1.scatter(w, np.abs(result.measured), c=result.quality, cmap='viridis_r', vmin=0.9,
                     vmax=1.0, zorder=3, label='measured tau_s / w_e')
    ax2.scatter(w, np.degrees(np.angle(result.measured)), c=result.quality, cmap='viridis_r',
                vmin=0.9, vmax=1.0, zorder=3)
    fig.colorbar(sc, ax=[ax1, ax2], label='fit quality min R^2')
    ax1.set_ylabel('|Z| [Nms/rad]')
    ax2.set_ylabel('phase [deg]')
    ax2.set_xlabel('w [rad/s]')
    e = result.error_sampled
    ax1.set_title(f'{title} {result.label}\nmean |Z| error {e.mean_magnitude_error_pct:.2f} %, '
                  f'max phase error {e.max_abs_phase_error_deg:.2f} deg, '
                  f'NRMSE {result.nrmse_pct:.1f} %', fontsize=9)
    ax1.legend(fontsize=8)
    ax1.grid(True, which='both', alpha=0.3)
    ax2.grid(True, which='both', alpha=0.3)
    p = Path(folder) / f'bode_{_slug(result.label)}.png'
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def plot_stability_map(folder: Path, x_name: str, y_name: str, x_values, y_values,
                       stable: np.ndarray, theory_x, theory_lo, theory_hi, title: str,
                       index: int = 0, boundaries=None) -> Path:
    """'o' coupled stability observed, '*' not observed (thesis notation), bounds as lines."""
    plt = _plt()
    X, Y = np.meshgrid(np.asarray(x_values, float), np.asarray(y_values, float), indexing='ij')
    s = np.asarray(stable, bool)
    fig, ax = plt.subplots(figsize=(6.5, 5))
    ax.plot(X[s], Y[s], 'o', mfc='none', mec='C2', label='coupled stability observed')
    ax.plot(X[~s], Y[~s], '*', color='C3', label='coupled stability not observed')
    tx = np.asarray(theory_x, float)
    for arr, lab, st in ((theory_hi, 'analysis upper bound', 'k-'),
                         (theory_lo, 'analysis lower bound', 'k--')):
        a = np.asarray(arr, float)
        if np.any(np.isfinite(a)):
            ax.plot(tx, a, st, label=lab)
    if boundaries:
        bx = [b.x for b in boundaries if b.upper is not None]
        by = [b.upper for b in boundaries if b.upper is not None]
        if bx:
            ax.plot(bx, by, 's:', color='C0', ms=4, label='experimental boundary')
    ax.set_xlabel(x_name)
    ax.set_ylabel(y_name)
    pad = 0.15 * (np.ptp(Y) or 1.0)
    ax.set_ylim(Y.min() - pad, Y.max() + pad)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc='best')
    ax.grid(True, alpha=0.3)
    p = Path(folder) / f'stability_{index}.png'
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


# -- run-time monitor: the energy at the human port ---------------------------------------

def energy_trace(tau_s, th_e, initial_energy: float = 0.0) -> np.ndarray:
    """The observer's E[k] (core.energy_observer.EnergyObserver, the one implementation) over
    recorded measured tau_s, th_e."""
    obs = EnergyObserver(initial_energy)
    e = np.empty(len(th_e))
    for k, (ts, te) in enumerate(zip(np.asarray(tau_s).tolist(), np.asarray(th_e).tolist())):
        obs.update(ts, te, k)
        e[k] = obs.energy
    return e


def plot_energy(folder: Path, t, energy, pc_conductance=None, pc_energy=None,
                title: str = '', name: str = 'energy.png', energy_true=None) -> Path:
    """Observed energy E (J) over time; with the passivity controller, its conductance
    beta (rad/(s Nm)) and dissipated energy E_pc below; ``energy_true`` = the simulator's
    energy balance of the environment, for comparison."""
    plt = _plt()
    two = pc_conductance is not None
    fig, axes = plt.subplots(2 if two else 1, 1, figsize=(7, 5.5 if two else 3.5),
                             sharex=True, squeeze=False)
    ax = axes[0, 0]
    t = np.asarray(t, float)
    ax.plot(t, np.asarray(energy, float) * 1e3, 'C0', lw=1, label='observer E')
    if energy_true is not None:
        ax.plot(t, np.asarray(energy_true, float) * 1e3, 'k:', lw=1,
                label='energy that left the environment (simulator)')
    ax.axhline(0.0, color='0.5', lw=0.5)
    ax.set_ylabel('energy [mJ]')
    ax.legend(fontsize=8, loc='best')
    ax.grid(True, alpha=0.3)
    ax.set_title(title, fontsize=9)
    if two:
        ax2 = axes[1, 0]
        ax2.plot(t, np.asarray(pc_conductance, float), 'C3', lw=0.7)
        ax2.set_ylabel('PC conductance beta\n[rad/(s Nm)]', color='C3')
        ax2.grid(True, alpha=0.3)
        if pc_energy is not None:      # commanded dissipation, on its own scale
            ax3 = ax2.twinx()
            ax3.plot(t, np.asarray(pc_energy, float) * 1e3, 'k--', lw=1)
            ax3.set_ylabel('PC commanded E_pc [mJ]')
    axes[-1, 0].set_xlabel('t [s]')
    fig.tight_layout()
    p = Path(folder) / name
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def plot_map_energy(folder: Path, traces, x_name: str, y_name: str, title: str = '',
                    name: str = 'energy_map.png') -> Path:
    """Observed energy E after the impact of a coupled-stability map's representative
    points (``coupled.energy_traces``): one axis per x column, its least and most
    stable y. Symmetric-log energy axis: a growing trial reaches many decades above a
    decaying one, and a negative E (generation at the port) must stay visible."""
    plt = _plt()
    cols = list(dict.fromkeys(tr['i'] for tr in traces))
    fig, axes = plt.subplots(len(cols), 1, figsize=(7, 2.6 * len(cols) + 0.6), sharex=True,
                             squeeze=False)
    for ax, i in zip(axes[:, 0], cols):
        for tr in (tr for tr in traces if tr['i'] == i):
            ax.plot(tr['t'], np.asarray(tr['energy'], float) * 1e3,
                    'C3' if tr['verdict'] != 'stable' else 'C0', lw=1,
                    label=f"{y_name} = {tr['y']:g}: {tr['verdict']} ({tr['reason']}), "
                          f"{tr['environment']}")
        x = next(tr['x'] for tr in traces if tr['i'] == i)
        ax.set_yscale('symlog', linthresh=1e-3)
        ax.axhline(0.0, color='0.5', lw=0.5)
        ax.set_ylabel('observer E [mJ]')
        ax.set_title(f'{x_name} = {x:g}', fontsize=9)
        ax.legend(fontsize=7, loc='best')
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel('t after the impact [s]')
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    p = Path(folder) / name
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def write_markdown(folder: Path, title: str, sections: Sequence[tuple[str, str]],
                   images: Sequence[Path] = ()) -> Path:
    lines = [f'# {title}', '']
    for head, body in sections:
        lines += [f'## {head}', '', body.rstrip(), '']
    if images:
        lines += ['## Plots', '']
        lines += [f'![{Path(i).stem}]({Path(i).name if Path(i).is_absolute() else Path(i)})'
                  for i in images]
        lines.append('')
    p = Path(folder) / 'report.md'
    p.write_text('\n'.join(lines))
    return p


# -- boundary search (sea_experiments.runs.boundary) ---------------------------------------

def _g(v, nd=4):
    return 'n/a' if v is None or (isinstance(v, float) and not math.isfinite(v)) else f'{v:.{nd}g}'


def search_lines(search, spec) -> list[str]:
    """One line per (series, side, environment series): mean / max boundary error."""
    cs = spec.coupled_stability
    out = []
    for r in search.summary():
        ser = f'series {r["series_value"]:g}, ' if cs.series else ''
        out.append(f'- search {ser}{r["side"]} ({r["label"]} environments, '
                   f'{"/".join(r["models"])} theory, {"/".join(f"{h:g}" for h in r["rates_hz"])}'
                   f' Hz): mean boundary error {_g(r["mean_error_pct"], 3)} %, max '
                   f'{_g(r["max_error_pct"], 3)} % over {r["found"]}/{r["columns"]} column(s)'
                   f'; thesis reported {_g(spec.coupled_stability.search.thesis_error_pct, 3)} %')
    out.append(f'- search time {search.seconds:.1f} s')
    return out


def _threshold(col, spec) -> str:
    """The search criterion's decay threshold of a column: the file's, or the one
    ``boundary.tune_criteria`` set from the predicted growth rates (with its windows)."""
    tuned = [c for c in (col.criteria or []) if c]
    if not tuned:
        return _g(spec.coupled_stability.search.min_decay_rate, 2)
    crit = tuned[0][0]
    wins = '/'.join(f'{c[0].window:.3g}' for c in tuned)
    return f'{crit.min_decay_rate:.2g} (tuned; windows {wins} s, skip {crit.skip:.2g} s)'


def search_table(search, spec) -> str:
    """Markdown table: every column's theory, environment, found boundary and error."""
    cs = spec.coupled_stability
    rows = ['| series | x | side | env. series | theory | bound | rate Hz | w* rad/s | '
            'environment | decay threshold 1/s | found | error % | +- % | status |',
            '|---|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for c in search.columns:
        th = c.theory
        env = (f'{c.probe.kind} {_g(c.probe.value, 3)} x {list(cs.search.family)}'
               if c.probe else (', '.join(f'{k} {_g(v, 3)}' for k, v in c.environments) or '-'))
        if c.why_environment:
            env += f' ({c.why_environment})'
        rows.append(f'| {_g(c.series_value)} | {_g(c.x)} | {c.side} | {c.label} | {th.model} | '
                    f'{_g(th.bound, 5)} | {c.cfg.loop.rate_hz:g} | {_g(th.onset, 4)} | {env} | '
                    f'{_threshold(c, spec)} | {_g(c.found, 5)} | {_g(c.error_pct, 3)} | {_g(c.resolution_pct, 2)} | '
                    f'{c.status} |')
    why = sorted({f'- {"" if c.series_value is None else f"series {c.series_value:g}, "}'
                  f'{c.x:g} {c.side}: {c.theory.why}'
                  + (f'; criterion: {c.why_criterion}' if c.why_criterion else '')
                  for c in search.columns if c.label == 'designed'})
    return '\n'.join(rows) + '\n\nTheory per column:\n' + '\n'.join(why) + (
        f'\n\nThesis reported experimental error for {spec.thesis}: '
        f'{_g(cs.search.thesis_error_pct, 3)} %. {cs.search.thesis_note}')


def ros_check_lines(checks) -> list[str]:
    return [f'- ROS check x={c["x"]:g} {c["side"]}: {c["y_inside"]:.5g} '
            f'{c["inside"]["verdict"]}, {c["y_outside"]:.5g} {c["outside"]["verdict"]} '
            f'({c["environment"][0]} {c["environment"][1]:.4g}) -> '
            f'{"confirmed" if c["confirmed"] else "NOT confirmed"} ({c["seconds"]:.0f} s)'
            for c in checks]
