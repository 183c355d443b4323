"""Every figure of the report (matplotlib, PNG into DOCS/figures): the paper's Figs. 2 to 7 per
protocol, the survival of the initial bonds, bond event rates, first rupture against height
(bottom first) and the comparison integrator against the main one.
"""
import math
import os

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from .study_files import CRITERIA, common_grid, finite, fnum, on_grid  # noqa: E402
from .statistics import boot_mean, g  # noqa: E402

SNAPSHOT_PHI = 10.0  # Fig. 3 shows the agglomerate of the lowest replica at this phi


def slug(s):
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in s)


class Figures:
    """Draws the figures of a Study and its StudyStatistics into DOCS/figures and keeps what
    reproduction.md says of them: names (drawn, in order), paths, notes (name -> remark) and
    skipped ((name, reason) of the figures not drawn)."""

    def __init__(self, study, statistics, docs):
        self.study, self.stats, self.docs = study, statistics, docs
        self.names = []
        self.paths = []
        self.notes = {}
        self.skipped = []

    def fig_path(self, name):
        d = os.path.join(self.docs, "figures")
        os.makedirs(d, exist_ok=True)
        p = os.path.join(d, name)
        self.paths.append(p)
        self.names.append(name)
        return p

    def colors(self, n):
        return plt.cm.viridis(np.linspace(0.0, 0.9, max(n, 1)))

    def t_label(self):
        return f"t* = t / T (periods; T = {g(self.study.period * 1e3)} ms)"

    def draw_all(self):
        """Every figure, in the order reproduction.md lists them."""
        for protocol in self.study.protocols:
            phis = self.study.phis(protocol)
            if not phis:
                continue
            self.fig2(protocol, phis)
            self.fig_com(protocol, 0.01, "fig4", "Fig. 4")
            self.fig_com(protocol, 5.0, "fig5", "Fig. 5")
            self.fig6(protocol, phis)
            self.fig7(protocol, phis)
            self.fig3(protocol)
            self.fig_survival(protocol, phis)
            self.fig_rates(protocol, phis)
            self.fig_bottom(protocol, phis)
        self.fig_integrators()

    def fig2(self, protocol, phis):
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for phi, c in zip(phis, self.colors(len(phis))):
            runs = self.study.group(protocol, phi)
            grid = common_grid(runs)
            mean, lo, hi = boot_mean(on_grid(runs, "ke", grid), "fig2", protocol, phi)
            ax.plot(grid, mean, color=c, label=f"phi = {g(phi)} ({len(runs)} replicas)")
            ax.fill_between(grid, lo, hi, color=c, alpha=0.2, lw=0)
        ax.axhline(1.0, color="grey", ls=":", lw=0.8)
        ax.set(xlabel=self.t_label(), ylabel="mean KE of agglomerate particles / (4 pi d^2 gamma)",
               title=f"{protocol}: agglomerate kinetic energy (paper Fig. 2); band: 95 % CI", yscale="log")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(self.fig_path(f"fig2_{slug(protocol)}.png"), dpi=110)
        plt.close(fig)

    def fig_com(self, protocol, phi, stem, paper):
        runs = self.study.group(protocol, phi)
        name = f"{stem}_{slug(protocol)}.png"
        if runs is None:
            self.skipped.append((name, f"phi = {g(phi)} was not run for {protocol}"))
            return
        fig, (a, b) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        grid = common_grid(runs)
        mean, lo, hi = boot_mean(on_grid(runs, "com", grid), stem, protocol)
        a.plot(grid, mean, color="k", label=f"replica mean ({len(runs)} replicas)")
        a.fill_between(grid, lo, hi, color="k", alpha=0.2, lw=0, label="95 % CI")
        a.set(ylabel="bed centre of mass z / d", title=f"{protocol}, phi = {g(phi)} (paper {paper})")
        a.legend(fontsize=7)
        for crit, c in zip(CRITERIA, ("C0", "C1")):
            ms = self.study.mseries(protocol, phi, crit)
            if ms is None:
                continue
            b.plot(ms[:, 0], ms[:, 1], color=c, label=f"N/N0 by {crit}")
            b.fill_between(ms[:, 0], ms[:, 2], ms[:, 3], color=c, alpha=0.2, lw=0)
        b.set(xlabel=self.t_label(), ylabel="largest cluster N / N0", ylim=(0, 1.05))
        b.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(self.fig_path(name), dpi=110)
        plt.close(fig)

    def pooled_line(self, protocol, phi, crit, integrator=None):
        k = self.study.kin(protocol, phi, crit, integrator)
        ms = self.study.mseries(protocol, phi, crit, integrator)
        if k is None or ms is None:
            return None
        kd, t0, t1 = fnum(k["pooled_k_d"]), fnum(k["pooled_t_first"]), fnum(k["pooled_t_last"])
        if not (finite(kd) and finite(t0) and finite(t1)):
            return None
        sel = (ms[:, 0] >= t0 - 1e-9) & (ms[:, 0] <= t1 + 1e-9) & (ms[:, 1] > 0)
        if not sel.any():
            return None
        # The least-squares intercept for the fitted slope: mean of ln y + k t over the window.
        c = float(np.mean(np.log(ms[sel, 1]) + kd * ms[sel, 0]))
        ts = np.array([t0, t1])
        return ts, np.exp(c - kd * ts), kd

    def fig6(self, protocol, phis):
        name = f"fig6_{slug(protocol)}.png"
        has17 = self.study.group(protocol, 17.0) is not None
        if not has17:
            self.notes[name] = "phi = 17 not run: only the panel with every phi"
        fig, axes = plt.subplots(1, 2 if has17 else 1, figsize=(13 if has17 else 7, 4.5), squeeze=False)
        axes = axes[0]
        if has17:
            a = axes[0]
            for crit, c in zip(CRITERIA, ("C0", "C1")):
                ms = self.study.mseries(protocol, 17.0, crit)
                if ms is None:
                    continue
                a.plot(ms[:, 0], ms[:, 1], color=c, label=f"N/N0 by {crit}")
                a.fill_between(ms[:, 0], ms[:, 2], ms[:, 3], color=c, alpha=0.2, lw=0)
                line = self.pooled_line(protocol, 17.0, crit)
                if line:
                    a.plot(line[0], line[1], color=c, ls="--", lw=1.5,
                           label=f"first-order fit by {crit}: k_d = {g(line[2])} per period")
            a.axvline(self.study.fit_from, color="grey", ls=":", lw=0.8)
            a.set(xlabel=self.t_label(), ylabel="N / N0", yscale="log",
                  title=f"{protocol}, phi = 17 (paper Fig. 6); band: 95 % CI")
            a.legend(fontsize=7)
        b = axes[-1]
        for phi, c in zip(phis, self.colors(len(phis))):
            for crit, ls in zip(CRITERIA, ("-", "--")):
                ms = self.study.mseries(protocol, phi, crit)
                if ms is None:
                    continue
                b.plot(ms[:, 0], ms[:, 1], color=c, ls=ls, lw=1.0,
                       label=f"phi = {g(phi)}" if crit == "bonds" else None)
            line = self.pooled_line(protocol, phi, "bonds")
            if line:
                b.plot(line[0], line[1], color="k", ls=":", lw=1.0)
        b.axvline(self.study.fit_from, color="grey", ls=":", lw=0.8)
        b.set(xlabel=self.t_label(), ylabel="N / N0", yscale="log",
              title="every phi: by bonds (solid), by contacts (dashed), fits by bonds (dotted)")
        b.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(self.fig_path(name), dpi=110)
        plt.close(fig)

    def fig7(self, protocol, phis):
        fig, ax = plt.subplots(figsize=(7, 4.5))
        zero = {}
        any_positive = False
        for crit, c, m in zip(CRITERIA, ("C0", "C1"), ("o", "s")):
            pts = []
            for phi in phis:
                k = self.study.kin(protocol, phi, crit)
                if k is None:
                    continue
                kd, lo, hi = fnum(k["pooled_k_d"]), fnum(k["pooled_low"]), fnum(k["pooled_high"])
                if finite(kd) and kd > 0:
                    pts.append((phi, kd, lo, hi))
                else:
                    zero.setdefault(crit, []).append(phi)
            if pts:
                any_positive = True
                x = np.array([p[0] for p in pts])
                y = np.array([p[1] for p in pts])
                lo = np.array([p[2] if finite(p[2]) else p[1] for p in pts])
                hi = np.array([p[3] if finite(p[3]) else p[1] for p in pts])
                ax.errorbar(x, y, yerr=[np.maximum(y - lo, 0), np.maximum(hi - y, 0)], color=c, marker=m, ls="none",
                            capsize=3, label=f"pooled k_d by {crit} (95 % CI)")
            fit = self.study.phi_fits.get((protocol, self.study.main, crit))
            if fit is not None and pts and finite(fnum(fit["slope"])):
                xs = np.linspace(min(p[0] for p in pts), max(p[0] for p in pts), 50)
                ax.plot(xs, np.exp(fnum(fit["intercept"]) + fnum(fit["slope"]) * xs), color=c, ls="--",
                        label=f"ln k_d = {g(fnum(fit['intercept']))} + {g(fnum(fit['slope']))} phi "
                              f"(R^2 {g(fnum(fit['r_squared']))})")
        note = "; ".join(f"k_d not positive by {c} at phi = {', '.join(g(p) for p in v)}" for c, v in zero.items())
        if any_positive:
            ax.set_yscale("log")
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no positive k_d: no first-order breakage in the fit window", ha="center",
                    va="center", transform=ax.transAxes)
        if note:
            ax.text(0.01, 0.01, note, transform=ax.transAxes, fontsize=7, va="bottom")
        ax.set(xlabel="phi = (2 pi A f)^2 / (pi d^2 gamma / m)", ylabel="k_d (per period)",
               title=f"{protocol}: rate constant against phi (paper Fig. 7)")
        fig.tight_layout()
        fig.savefig(self.fig_path(f"fig7_{slug(protocol)}.png"), dpi=110)
        plt.close(fig)

    def fig3(self, protocol):
        name = f"fig3_{slug(protocol)}.png"
        runs = self.study.group(protocol, SNAPSHOT_PHI)
        if runs is None:
            self.skipped.append((name, f"phi = {g(SNAPSHOT_PHI)} was not run for {protocol}"))
            return
        run = runs[0]
        frames = run.frames
        ke_all = np.concatenate([f[4] for f in frames])
        pos = ke_all[np.isfinite(ke_all) & (ke_all > 0)]
        vmax = float(pos.max()) if len(pos) else 1.0
        vmin = max(float(pos.min()) if len(pos) else vmax * 1e-6, vmax * 1e-6)
        if vmin >= vmax:
            vmin = vmax / 10
        norm = LogNorm(vmin=vmin, vmax=vmax)
        cmap = plt.get_cmap("jet").copy()
        cmap.set_under("lightgrey")  # below the scale (a particle at rest: KE = 0 is off a log scale)
        fig, axes = plt.subplots(1, len(frames), figsize=(3.0 * len(frames) + 1.5, 3.9), squeeze=False,
                                 layout="constrained")
        axes = axes[0]
        collection = None
        for ax, (t, x, y, z, ke) in zip(axes, frames):
            ok = np.isfinite(x) & np.isfinite(z)
            cx, cz = np.mean(x[ok]), np.mean(z[ok])
            order = np.argsort(y[ok])  # far particles first, near ones drawn over them
            xs, zs, ks = (x[ok] - cx)[order], (z[ok] - cz)[order], ke[ok][order]
            ks = np.where(ks >= vmin, ks, vmin * 1e-3)  # drawn in the "under" colour
            collection = PatchCollection([Circle((a, b), 0.5) for a, b in zip(xs, zs)], cmap=cmap, norm=norm,
                                         edgecolor="k", linewidth=0.3)
            collection.set_array(ks)
            ax.add_collection(collection)
            span = max(2.5, float(np.max(np.abs(np.concatenate([xs, zs])))) + 0.7)
            ax.set(xlim=(-span, span), ylim=(-span, span), aspect="equal", xlabel="(x - x_com) / d",
                   title=f"t* = {g(t)}\ncom z = {g(cz)} d")
        axes[0].set_ylabel("(z - z_com) / d   (wall below)")
        fig.colorbar(collection, ax=list(axes), label="particle KE / (pi d^2 gamma)\n(grey: below the scale)",
                     shrink=0.8, extend="min")
        fig.suptitle(f"{protocol}, phi = {g(SNAPSHOT_PHI)}, replica {run.replica}: the agglomerate in the x-z plane "
                     f"(paper Fig. 3)", fontsize=9)
        fig.savefig(self.fig_path(name), dpi=110)
        plt.close(fig)
        self.notes[name] = (f"replica {run.replica}, t* = " + ", ".join(g(f[0]) for f in frames)
                                   + f"; colour scale {g(vmin)} to {g(vmax)}, grey below it")

    def fig_survival(self, protocol, phis):
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for phi, c in zip(phis, self.colors(len(phis))):
            grid, mean, lo, hi, _ = self.stats.survival[(protocol, self.study.main, phi)]
            ax.step(grid, mean, where="post", color=c, label=f"phi = {g(phi)}")
            ax.fill_between(grid, lo, hi, step="post", color=c, alpha=0.2, lw=0)
        ax.axvline(self.study.fit_from, color="grey", ls=":", lw=0.8)
        ax.set(xlabel=self.t_label() + ", log scale", ylabel="fraction of the initial bonds not yet ruptured",
               title=f"{protocol}: survival of the initial bonds; band: 95 % CI", ylim=(0, 1.05), xscale="log")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(self.fig_path(f"bond_survival_{slug(protocol)}.png"), dpi=110)
        plt.close(fig)

    def fig_rates(self, protocol, phis):
        fig, (a, b) = plt.subplots(1, 2, figsize=(13, 4.5))
        positive = False
        for phi, c in zip(phis, self.colors(len(phis))):
            edges, rup, form, width = self.stats.rates[(protocol, self.study.main, phi)]
            a.stairs(rup, edges, color=c, label=f"phi = {g(phi)} (bins {g(width)})")
            b.stairs(form, edges, color=c, label=f"phi = {g(phi)}")
            positive = positive or (rup > 0).any() or (form > 0).any()
        for ax, what in ((a, "ruptures"), (b, "formations (after t = 0)")):
            ax.set(xlabel=self.t_label(), ylabel=f"{what.split()[0]} per period (replica mean)",
                   title=f"{protocol}: bond {what}")
            if positive:
                ax.set_yscale("symlog", linthresh=1.0)
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(self.fig_path(f"event_rates_{slug(protocol)}.png"), dpi=110)
        plt.close(fig)

    def fig_bottom(self, protocol, phis):
        n = len(phis)
        cols = min(n, 4)
        rows = int(math.ceil(n / cols))
        fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.3 * rows), squeeze=False)
        for k, phi in enumerate(phis):
            ax = axes[k // cols][k % cols]
            runs = self.study.group(protocol, phi)
            h = np.concatenate([r.initial_heights for r in runs])
            t = np.concatenate([r.initial_ruptures for r in runs])
            end = max(r.end for r in runs)
            done = np.isfinite(t)
            ax.scatter(h[done], t[done], s=10, color="C3", alpha=0.6, label="first rupture")
            ax.scatter(h[~done], np.full((~done).sum(), end), s=14, marker="^", facecolors="none",
                       edgecolors="C0", label="never ruptured (drawn at the end)")
            b = self.stats.bottom[(protocol, self.study.main, phi)]
            for med, lbl, side in ((b["lower_median"], "lower median", -1), (b["upper_median"], "upper median", 1)):
                if finite(med):
                    ax.plot([0, 2 * side], [med, med], color="k", lw=1.2)
            ax.axvline(0, color="grey", lw=0.6)
            if done.any():
                ax.set_yscale("log")
            ax.set(title=f"phi = {g(phi)}: p(lower first) = {g(b['p_less'], 2)}", xlabel="bond height at formation / d",
                   ylabel="first rupture t* (periods)")
            ax.legend(fontsize=6)
        for k in range(n, rows * cols):
            axes[k // cols][k % cols].axis("off")
        fig.suptitle(f"{protocol}: first rupture of the initial bonds against their height\nabove the "
                     "agglomerate's centre of mass (wall below; black: median per half)", fontsize=9)
        fig.tight_layout()
        fig.savefig(self.fig_path(f"bottom_first_{slug(protocol)}.png"), dpi=110)
        plt.close(fig)

    def fig_integrators(self):
        name = "fixed_vs_multirate.png"
        main, compare = self.study.main, self.study.compare
        if not self.stats.comparison:
            self.skipped.append((name, "the study ran no comparison integrator" if not compare else
                                 f"no runs of both {main} and {compare} at the same protocol and phi"))
            return
        res = self.stats.comparison[0]
        p, phi = res["protocol"], res["phi"]
        fig, (a, b, c) = plt.subplots(1, 3, figsize=(16, 4.5))
        for integ, color in ((main, "C0"), (compare, "C3")):
            for crit, ls in zip(CRITERIA, ("-", "--")):
                ms = self.study.mseries(p, phi, crit, integ)
                if ms is None:
                    continue
                a.plot(ms[:, 0], ms[:, 1], color=color, ls=ls, label=f"{integ}, by {crit}")
                a.fill_between(ms[:, 0], ms[:, 2], ms[:, 3], color=color, alpha=0.15, lw=0)
            grid, mean, lo, hi, _ = self.stats.survival[(p, integ, phi)]
            b.step(grid, mean, where="post", color=color, label=integ)
            b.fill_between(grid, lo, hi, step="post", color=color, alpha=0.2, lw=0)
        kd = [q for q in res["quantities"] if q["name"].startswith("pooled k_d")]
        for k, q in enumerate(kd):
            for off, integ, v, color in ((-0.1, main, q["main"], "C0"), (0.1, compare, q["compare"], "C3")):
                err = [[max(v[0] - v[1], 0) if finite(v[1]) else 0], [max(v[2] - v[0], 0) if finite(v[2]) else 0]]
                c.errorbar([k + off], [v[0]], yerr=err, color=color, marker="o", capsize=4,
                           label=integ if k == 0 else None)
        c.set_xticks(range(len(kd)), [q["name"].split(" by ")[1].split(" ")[0] for q in kd])
        a.set(xlabel=self.t_label(), ylabel="N / N0", yscale="log", title=f"{p}, phi = {g(phi)}: mean N/N0, 95 % CI")
        b.set(xlabel=self.t_label(), ylabel="fraction of initial bonds not yet ruptured", ylim=(0, 1.05),
              title="survival of the initial bonds")
        c.set(xlabel="criterion", ylabel="pooled k_d (per period)", title="k_d with 95 % CI")
        for ax in (a, b, c):
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(self.fig_path(name), dpi=110)
        plt.close(fig)

